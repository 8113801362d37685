// Random numbers, from one of two samplers (`Rng.sobol`):
// - independent: PCG32 (O'Neill 2014) streams, one per (pixel or path, pass, purpose), seeded
//   by hashing so that a render is deterministic for a given seed;
// - sobol: a randomised quasi-Monte Carlo sequence per pixel (or light subpath slot): the
//   sample pass is the point's index in an Owen-scrambled Sobol (0, 2)-sequence, one per
//   dimension (pair) of the path, each with its own scramble and index shuffle (Burley 2020,
//   "Practical Hash-based Owen Scrambling"), so that the first 2^k passes of a pixel
//   stratify every one of its draws and every 2-D draw over all 2^k elementary intervals.
//   `state` is then the next dimension: the shading kernels set it at each bounce from the
//   path's length (rng_dimension), so that a dimension samples the same decision in every
//   pass. Each pass's point is still uniform in every dimension and independent across
//   dimensions (each has its own random scramble), so every estimate stays unbiased; the
//   passes of one pixel are no longer independent of one another.

struct Rng {
    // PCG: the generator's state; sobol: the next dimension.
    state: u32,
    // sobol: the stream's key (pixel or slot, seed, purpose) and the point's index (pass).
    key: u32,
    index: u32,
    // 1 for the sobol sampler, 0 for PCG.
    sobol: u32,
}

fn pcg_hash(x: u32) -> u32 {
    let state = x * 747796405u + 2891336453u;
    let word = ((state >> ((state >> 28u) + 4u)) ^ state) * 277803737u;
    return (word >> 22u) ^ word;
}

// A PCG generator for stream (a, b, c), e.g. (path index, pass, seed).
fn rng_new(a: u32, b: u32, c: u32) -> Rng {
    return Rng(pcg_hash(a ^ pcg_hash(b ^ pcg_hash(c))), 0u, 0u, 0u);
}

// The generator of point `index` (the pass) of stream (a, c) with the given sampler (1:
// sobol, 0: PCG, then stream (a, index, c) as rng_new), at its first dimension.
fn rng_start(a: u32, index: u32, c: u32, sobol: u32) -> Rng {
    if sobol != 0u {
        return rng_resume(0u, a, index, c, 1u);
    }
    return rng_new(a, index, c);
}

// The generator of rng_start(a, index, c, sobol) with `state` saved from it (PCG: the state
// is the whole generator).
fn rng_resume(state: u32, a: u32, index: u32, c: u32, sobol: u32) -> Rng {
    if sobol != 0u {
        return Rng(state, pcg_hash(pcg_hash(a) ^ pcg_hash(c)), index, 1u);
    }
    return Rng(state, 0u, 0u, 0u);
}

// Sobol: the next draws come from dimension `d` on (PCG: no effect).
fn rng_dimension(rng: ptr<function, Rng>, d: u32) {
    if (*rng).sobol != 0u {
        (*rng).state = d;
    }
}

// An Owen scramble of x written in reversed bit order (bit 0 the most significant digit):
// each bit is flipped by a hash of the bits below it, so every elementary interval maps to
// one of the same size (Laine and Karras 2011; the constants are Burley's).
fn owen_reversed(x: u32, seed: u32) -> u32 {
    var v = x + seed;
    v ^= v * 0x6c50b47cu;
    v ^= v * 0xb82f1e52u;
    v ^= v * 0xc7afe638u;
    v ^= v * 0x8d22f6e6u;
    return v;
}

// The second Sobol dimension of point i in reversed bit order: bit j is the XOR of the bits
// k of i whose positions contain j's (C(k, j) odd, by Lucas' theorem: the Pascal matrix mod 2),
// a superset sum over the 5 bits of a position.
fn sobol_second_reversed(i: u32) -> u32 {
    var r = i;
    r ^= (r >> 1u) & 0x55555555u;
    r ^= (r >> 2u) & 0x33333333u;
    r ^= (r >> 4u) & 0x0f0f0f0fu;
    r ^= (r >> 8u) & 0x00ff00ffu;
    r ^= (r >> 16u) & 0x0000ffffu;
    return r;
}

// Point `index` of dimension (pair) `dim` of stream `key`: (x, y) as 32-bit fractions. The
// index is shuffled by a nested uniform scramble (the first 2^k indices go to an aligned block
// of 2^k, which the Sobol points stratify as well), then both coordinates are scrambled.
fn sobol_point(key: u32, index: u32, dim: u32) -> vec2<u32> {
    let s = pcg_hash(key ^ pcg_hash(dim));
    let i = reverseBits(owen_reversed(reverseBits(index), s));
    let x = reverseBits(owen_reversed(i, pcg_hash(s ^ 0x5851f42du)));
    let y = reverseBits(owen_reversed(sobol_second_reversed(i), pcg_hash(s ^ 0x14057b7eu)));
    return vec2<u32>(x, y);
}

fn u32_to_unit(x: u32) -> f32 {
    return f32(x >> 8u) * (1.0 / 16777216.0);
}

fn pcg_next(rng: ptr<function, Rng>) -> u32 {
    let old = (*rng).state;
    (*rng).state = old * 747796405u + 2891336453u;
    let word = ((old >> ((old >> 28u) + 4u)) ^ old) * 277803737u;
    return (word >> 22u) ^ word;
}

// 32 random bits. Sobol: a hash of the point and the dimension (for discrete picks, which
// need no stratification), one dimension used.
fn rng_next_u32(rng: ptr<function, Rng>) -> u32 {
    if (*rng).sobol != 0u {
        let d = (*rng).state;
        (*rng).state = d + 1u;
        return pcg_hash((*rng).key ^ pcg_hash((*rng).index ^ pcg_hash(d ^ 0xa511e9b3u)));
    }
    return pcg_next(rng);
}

// Uniform in [0, 1): 24 random bits (sobol: one dimension).
fn rng_next_f32(rng: ptr<function, Rng>) -> f32 {
    if (*rng).sobol != 0u {
        let d = (*rng).state;
        (*rng).state = d + 1u;
        return u32_to_unit(sobol_point((*rng).key, (*rng).index, d).x);
    }
    return u32_to_unit(pcg_next(rng));
}

// Uniform in [0, 1)² (sobol: one dimension, a 2-D point).
fn rng_next_2d(rng: ptr<function, Rng>) -> vec2<f32> {
    if (*rng).sobol != 0u {
        let d = (*rng).state;
        (*rng).state = d + 1u;
        let p = sobol_point((*rng).key, (*rng).index, d);
        return vec2<f32>(u32_to_unit(p.x), u32_to_unit(p.y));
    }
    let a = rng_next_f32(rng);
    let b = rng_next_f32(rng);
    return vec2<f32>(a, b);
}

// A BSDF sample's (direction, direction, lobe) (sobol: two dimensions, the direction a 2-D
// point).
fn rng_next_3d(rng: ptr<function, Rng>) -> vec3<f32> {
    let a = rng_next_2d(rng);
    let b = rng_next_f32(rng);
    return vec3<f32>(a, b);
}
