// The film's sums as exact fixed point: a non-negative value is rounded once, to a multiple of
// 2^-48, and kept as a 128-bit integer in four u32 limbs (least significant first), so that
// adding samples is exact and associative: a render's sums do not depend on the order of its
// passes, and films of disjoint pass ranges merge into exactly the sums of one render of all
// of them (film.rs: PartialFilm). A sample keeps f32's full precision from 2^-24 (6e-8) up;
// a pixel's sum holds up to 2^80 (1.2e24). Per pixel: FILM_SUM_WORDS / 4 vec4<u32> (r, g, b
// limbs, then (sample count, 0, 0, 0)), FILM_SQ_WORDS / 4 of squares (r, g, b limbs): whole
// vectors, since lavapipe stores a lane-dependent index one lane at a time per value.

const FIXED_ONE: f32 = 281474976710656.0; // 2^48
// The largest sample kept (2^79): larger ones are discarded as overflow, like non-finite ones.
const FIXED_MAX: f32 = 604462909807314587353088.0;

// v (finite, 0 ≤ v ≤ FIXED_MAX) rounded to a multiple of 2^-48, as limbs. Every step is exact
// in f32: products with powers of two (correctly rounded, so exact; no division, whose
// precision WGSL leaves at 2.5 ULP), round and floor, and differences that clear the top bits
// of x (each limb is a run of x's 24 significant bits; fused into an FMA they stay exact).
fn fixed_from(v: f32) -> vec4<u32> {
    let x = round(clamp(v, 0.0, FIXED_MAX) * FIXED_ONE);
    let l3 = floor(x * 1.2621774483536189e-29); // 2^-96
    let r3 = x - l3 * 79228162514264337593543950336.0; // 2^96
    let l2 = floor(r3 * 5.421010862427522e-20); // 2^-64
    let r2 = r3 - l2 * 18446744073709551616.0; // 2^64
    let l1 = floor(r2 * 2.3283064365386963e-10); // 2^-32
    let r1 = r2 - l1 * 4294967296.0; // 2^32
    return vec4<u32>(u32(r1), u32(l1), u32(l2), u32(l3));
}

// a + b + carry_in of one limb: (the sum, the carry out).
fn add_limb(a: u32, b: u32, carry_in: u32) -> vec2<u32> {
    let s = a + b;
    let s2 = s + carry_in;
    return vec2<u32>(s2, select(0u, 1u, s < a) + select(0u, 1u, s2 < s));
}

// a + b, and whether it overflowed 128 bits.
struct FixedSum {
    v: vec4<u32>,
    overflow: bool,
}

fn fixed_add(a: vec4<u32>, b: vec4<u32>) -> FixedSum {
    let l0 = add_limb(a.x, b.x, 0u);
    let l1 = add_limb(a.y, b.y, l0.y);
    let l2 = add_limb(a.z, b.z, l1.y);
    let l3 = add_limb(a.w, b.w, l2.y);
    return FixedSum(vec4<u32>(l0.x, l1.x, l2.x, l3.x), l3.y != 0u);
}

// AOV sums (path.wgsl: aov_add) are exact fixed point too, coarser: two limbs in units of
// 2^-24, a sample clamped to [0, 2^39] (normals are stored plus one).
fn aov_fixed(v: f32) -> vec2<u32> {
    let x = round(clamp(v, 0.0, 549755813888.0) * 16777216.0); // 2^39, 2^24
    let hi = floor(x * 2.3283064365386963e-10); // 2^-32
    return vec2<u32>(u32(x - hi * 4294967296.0), u32(hi));
}

// The limbs' value (rounded to f32).
fn fixed_value(a: vec4<u32>) -> f32 {
    return f32(a.w) * 281474976710656.0 + f32(a.z) * 65536.0 + f32(a.y) * 1.52587890625e-5 + f32(a.x) * 3.552713678800501e-15;
}
