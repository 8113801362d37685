// BSDF test kernel: samples and evaluates the material BSDF (shaders/shared/bsdf.wgsl) for the
// statistical tests in tests/bsdf.rs.
// Dispatch: one invocation per item, 2D grid of 64-wide workgroups (index = y * row_pitch + x).
// Reads: params (material, n, wo, mode, item count, seed, task), dirs (task 1: the wi to
// evaluate; task 2: (wo, wi) pairs). Writes: out, per task:
//   task 0 (sample, wo = params.wo; rng stream (index, seed, 0)): 3 vec4 per sample:
//     (wi, pdf_w), (weight, bsdf_pdf(wi) re-evaluated),
//     (bsdf_eval(wi) · |n·wi| / pdf_w, bitcast(flags | is_delta << 8 | has_delta << 9)).
//   task 1 (evaluate, wo = params.wo): 1 vec4 per direction: (bsdf_eval(wi), bsdf_pdf(wi)).
//   task 2 (per-item wo = dirs[2i], wi = dirs[2i + 1]): 3 vec4 per item: the sample's (wi,
//     pdf_w), (weight, bitcast(flags)), and (bsdf_eval, bsdf_pdf) at the given wi.
//   task 3 (the warps of shaders/shared/sampling.wgsl, u = rng_next_2d of stream (index, seed,
//     0)): 7 vec4 per item: (uniform sphere, pdf), (uniform hemisphere, pdf), (cosine
//     hemisphere, pdf), (uniform cone of cos θmax = params.wo.w, pdf), (triangle barycentrics,
//     0), and the t and b columns of frame_from_normal(dirs[i]).
#import bsdf
#import rng

struct BsdfTestParams {
    material: Material,
    wo: vec4<f32>,
    n: vec4<f32>,
    mode: u32,
    count: u32,
    seed: u32,
    task: u32,
    row_pitch: u32,
    pad0: u32,
    pad1: u32,
    pad2: u32,
}

@group(0) @binding(0) var<uniform> params: BsdfTestParams;
@group(0) @binding(1) var<storage, read> dirs: array<vec4<f32>>;
@group(0) @binding(2) var<storage, read_write> out: array<vec4<f32>>;

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.y * params.row_pitch + gid.x;
    if i >= params.count {
        return;
    }
    let m = params.material;
    let n = params.n.xyz;
    if params.task == 1u {
        let wi = dirs[i].xyz;
        out[i] = bsdf_eval_pdf(m, n, params.wo.xyz, wi, params.mode);
        return;
    }
    var rng = rng_new(i, params.seed, 0x62736466u);
    if params.task == 3u {
        let u2 = rng_next_2d(&rng);
        let cos_max = params.wo.w;
        let c = sample_cosine_hemisphere(u2);
        out[7u * i] = vec4<f32>(sample_uniform_sphere(u2), uniform_sphere_pdf());
        out[7u * i + 1u] = vec4<f32>(sample_uniform_hemisphere(u2), uniform_hemisphere_pdf());
        out[7u * i + 2u] = vec4<f32>(c, cosine_hemisphere_pdf(c.z));
        out[7u * i + 3u] = vec4<f32>(sample_uniform_cone(u2, cos_max), uniform_cone_pdf(cos_max));
        out[7u * i + 4u] = vec4<f32>(sample_uniform_triangle(u2), 0.0);
        let frame = frame_from_normal(dirs[i].xyz);
        out[7u * i + 5u] = vec4<f32>(frame[0], 0.0);
        out[7u * i + 6u] = vec4<f32>(frame[1], 0.0);
        return;
    }
    let u = vec3<f32>(rng_next_f32(&rng), rng_next_f32(&rng), rng_next_f32(&rng));
    if params.task == 2u {
        let wo = dirs[2u * i].xyz;
        let wi = dirs[2u * i + 1u].xyz;
        let s = bsdf_sample(m, n, wo, u, params.mode);
        out[3u * i] = vec4<f32>(s.wi, s.pdf_w);
        out[3u * i + 1u] = vec4<f32>(s.weight, bitcast<f32>(s.flags));
        out[3u * i + 2u] = bsdf_eval_pdf(m, n, wo, wi, params.mode);
        return;
    }
    let wo = params.wo.xyz;
    let s = bsdf_sample(m, n, wo, u, params.mode);
    var pdf_eval = 0.0;
    var eval_weight = vec3<f32>(0.0);
    if s.pdf_w > 0.0 && (s.flags & BSDF_DELTA) == 0u {
        pdf_eval = bsdf_pdf(m, n, wo, s.wi);
        eval_weight = bsdf_eval(m, n, wo, s.wi, params.mode) * abs(dot(n, s.wi)) / s.pdf_w;
    }
    let flags = s.flags | (select(0u, 1u, bsdf_is_delta(m)) << 8u)
        | (select(0u, 1u, bsdf_has_delta(m)) << 9u);
    out[3u * i] = vec4<f32>(s.wi, s.pdf_w);
    out[3u * i + 1u] = vec4<f32>(s.weight, pdf_eval);
    out[3u * i + 2u] = vec4<f32>(eval_weight, bitcast<f32>(flags));
}
