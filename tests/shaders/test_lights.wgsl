// Test kernel for light sampling: from a fixed shading point, each invocation picks a light
// by power and samples it (pick_light_rescaled and sample_light, as the renderer does),
// writing what the statistical tests compare.
// Dispatch: one invocation per sample, 2D grid of 64-wide workgroups.
// Reads: scene, lights, params. Writes: out[2i] = (point on the light, light index bits),
// out[2i+1] = (pdf_w, light_pdf_w re-evaluated at that point (triangles), li.x, valid).
#import lights
#import rng
#import cast

struct LightTestParams {
    point: vec4<f32>,
    count: u32,
    seed: u32,
    light_count: u32,
    row_pitch: u32,
}

@group(1) @binding(0) var<uniform> params: LightTestParams;
@group(1) @binding(1) var<storage, read_write> out: array<vec4<f32>>;

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = dispatch_index(gid, params.row_pitch);
    if i >= params.count {
        return;
    }
    var rng = rng_new(i, params.seed, 12345u);
    let p = params.point.xyz;
    // As the sobol sampler does (draw_light): one 2-D draw picks the light and places the
    // point on it.
    let pick = draw_light(&rng, true, params.light_count);
    let li = pick.index;
    let s = sample_light(li, p, pick.u);
    var pdf_again = s.pdf_w;
    if !s.is_delta {
        let v = triangle_positions(scene_light(li).triangle);
        let ng = normalize(cross(v.p1 - v.p0, v.p2 - v.p0));
        pdf_again = light_pdf_w(li, p, s.point, ng);
    }
    out[2u * i] = vec4<f32>(s.point, bitcast<f32>(li));
    out[2u * i + 1u] = vec4<f32>(s.pdf_w, pdf_again, s.li.x, select(0.0, 1.0, s.valid));
}
