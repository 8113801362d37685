// Test kernel for the film's fixed point (film.wgsl): each invocation makes a float v from
// its hash (exponents over the whole range a sample can have, and for the first invocations
// the edge values the params give), converts it with fixed_from and aov_fixed, and adds the
// fixed value to random limbs with fixed_add.
// Dispatch: one invocation per test, 1D grid of 64-wide workgroups (x only).
// Writes: out[4i..4i+4] = (v bits, aov limbs, 0), fixed_from(v), the random limbs a,
// fixed_add(a, fixed_from(v)) with the overflow flag in the first record's w.
#import film

struct Params {
    count: u32,
    seed: u32,
    pad0: u32,
    pad1: u32,
    // Edge values for the first 16 invocations.
    edges: array<vec4<f32>, 4>,
}

@group(1) @binding(0) var<uniform> params: Params;
@group(1) @binding(1) var<storage, read_write> out: array<vec4<u32>>;

fn hash(x: u32) -> u32 {
    var h = x * 747796405u + 2891336453u;
    h = ((h >> ((h >> 28u) + 4u)) ^ h) * 277803737u;
    return (h >> 22u) ^ h;
}

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    if i >= params.count {
        return;
    }
    let h0 = hash(i ^ params.seed);
    let h1 = hash(h0);
    let h2 = hash(h1);
    let h3 = hash(h2);
    let h4 = hash(h3);
    // An exponent from 2^-60 to 2^79 and a random mantissa.
    let e = 67u + h0 % 140u;
    var v = bitcast<f32>((e << 23u) | (h1 & 0x7fffffu));
    if i < 16u {
        v = params.edges[i / 4u][i % 4u];
    }
    // Random limbs, with all-ones runs often enough to carry.
    var a = vec4<u32>(h2, h3, h4, hash(h4) >> 1u);
    if (h0 & 3u) == 0u {
        a = vec4<u32>(0xffffffffu, 0xffffffffu, h3, 0xffffffffu);
    }
    let x = fixed_from(v);
    let s = fixed_add(a, x);
    let q = aov_fixed(v);
    out[4u * i] = vec4<u32>(bitcast<u32>(v), q.x, q.y, select(0u, 1u, s.overflow));
    out[4u * i + 1u] = x;
    out[4u * i + 2u] = a;
    out[4u * i + 3u] = s.v;
}
