// Test kernel for environment sampling: each invocation samples the scene's environment light
// (light sampling, and the start of a light subpath) and looks up the radiance and pdf again
// along the sampled direction, writing what the statistical tests compare.
// Dispatch: one invocation per sample, 2D grid of 64-wide workgroups.
// Reads: scene, params. Writes: out[3i] = (direction to the environment, pdf_w with the pick
// probability), out[3i+1] = (pdf_w of env_lookup along it with the pick probability, li.rgb),
// out[3i+2] = (a light subpath's direction, its emission pdf × π r²).
#import lights
#import rng
#import cast

struct EnvTestParams {
    count: u32,
    seed: u32,
    row_pitch: u32,
    pad: u32,
}

@group(1) @binding(0) var<uniform> params: EnvTestParams;
@group(1) @binding(1) var<storage, read_write> out: array<vec4<f32>>;

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = dispatch_index(gid, params.row_pitch);
    if i >= params.count {
        return;
    }
    var rng = rng_new(i, params.seed, 777u);
    let li = shading_info.environment;
    let l = scene_light(li);
    let s = sample_light(li, vec3<f32>(0.0), rng_next_2d(&rng));
    let back = env_lookup(l, s.wi);
    out[3u * i] = vec4<f32>(s.wi, select(-1.0, s.pdf_w, s.valid));
    out[3u * i + 1u] = vec4<f32>(back.pdf_w * l.pick_pdf, s.li);
    let e = sample_emission(li, rng_next_2d(&rng), rng_next_2d(&rng), 0.5);
    out[3u * i + 2u] = vec4<f32>(e.dir, select(-1.0, e.emission_pdf_w * PI * l.area * l.area, e.valid));
}
