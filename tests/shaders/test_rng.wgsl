// Sampler test kernel (shaders/shared/rng.wgsl): the sobol sampler's draws.
// Dispatch: one invocation per (key, index) pair, 1D grid of 64-wide workgroups (x only):
// invocation i draws point index = params.first_index + i % params.points of stream key =
// params.key + i / params.points.
// Writes: out[i · params.dims + d] = (rng_next_2d, rng_next_f32, 0) at dimension d of that
// point, d < params.dims (each from a generator set to dimension d).
#import rng

struct Params {
    count: u32,
    points: u32,
    first_index: u32,
    key: u32,
    dims: u32,
    pad0: u32,
    pad1: u32,
    pad2: u32,
}

@group(1) @binding(0) var<uniform> params: Params;
@group(1) @binding(1) var<storage, read_write> out: array<vec4<f32>>;

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    if i >= params.count {
        return;
    }
    let index = params.first_index + i % params.points;
    var rng = rng_start(params.key + i / params.points, index, 0x51ab5eedu, 1u);
    for (var d = 0u; d < params.dims; d++) {
        rng_dimension(&rng, d);
        let p = rng_next_2d(&rng);
        rng_dimension(&rng, d);
        let x = rng_next_f32(&rng);
        out[i * params.dims + d] = vec4<f32>(p, x, 0.0);
    }
}
