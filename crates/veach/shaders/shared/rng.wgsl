// Random numbers: PCG32 (O'Neill 2014) streams, one per (pixel or path, pass, purpose),
// seeded by hashing so that a render is deterministic for a given seed.

struct Rng {
    state: u32,
}

fn pcg_hash(x: u32) -> u32 {
    let state = x * 747796405u + 2891336453u;
    let word = ((state >> ((state >> 28u) + 4u)) ^ state) * 277803737u;
    return (word >> 22u) ^ word;
}

// A generator for stream (a, b, c), e.g. (path index, pass, seed).
fn rng_new(a: u32, b: u32, c: u32) -> Rng {
    return Rng(pcg_hash(a ^ pcg_hash(b ^ pcg_hash(c))));
}

fn rng_next_u32(rng: ptr<function, Rng>) -> u32 {
    let old = (*rng).state;
    (*rng).state = old * 747796405u + 2891336453u;
    let word = ((old >> ((old >> 28u) + 4u)) ^ old) * 277803737u;
    return (word >> 22u) ^ word;
}

// Uniform in [0, 1): 24 random bits.
fn rng_next_f32(rng: ptr<function, Rng>) -> f32 {
    return f32(rng_next_u32(rng) >> 8u) * (1.0 / 16777216.0);
}

fn rng_next_2d(rng: ptr<function, Rng>) -> vec2<f32> {
    let a = rng_next_f32(rng);
    let b = rng_next_f32(rng);
    return vec2<f32>(a, b);
}
