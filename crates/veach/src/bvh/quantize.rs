//! The compressed form of a 4-wide node that the GPU fetches (after Ylitie, Karras & Laine,
//! "Efficient Incoherent Ray Traversal on GPUs Through Compressed Wide BVHs", HPG 2017): the
//! children's boxes as 8-bit offsets on a grid over the node's own box, so that a node with its
//! child refs is 64 bytes, one cache line and four texels, where the full-precision boxes
//! would be 96 bytes before the refs.
//!
//! Per axis the grid has an origin (the node box's minimum, a full `f32`) and a power-of-two
//! step 2^(e - 127), with e in 8 bits; plane q decodes to `origin + q * step` in `f32`. The
//! product is exact (8 bits times a power of two), so the decoded plane is the sum rounded
//! once, whether the GPU fuses it into an FMA or not, and the encoder computes exactly what
//! the GPU will: it picks the largest minimum and the smallest maximum whose decoded planes
//! still contain the child's true box. Boxes only grow, so no ray misses a child it enters;
//! they grow by at most a step, 1/255 of the node's extent.

use super::nodes::{GpuWideNode, WIDE};
use glam::Vec3;

/// The three texels of boxes of a compressed node (the fourth, the packed child refs, is
/// [`crate::gpu::scene_buffers::bvh_texels`]'s): `[origin x, origin y, origin z, steps]` with
/// the steps' 8-bit exponents in bits 0, 8 and 16; `[lo x, hi x, lo y, hi y]` and
/// `[lo z, hi z, 0, 0]`, each word holding one 8-bit plane per child, child c in bits 8c.
/// Empty slots get planes of 0 (the refs mark them empty).
pub fn quantize(node: &GpuWideNode) -> [[u32; 4]; 3] {
    let slots: Vec<usize> = (0..WIDE).filter(|&c| node.child(c) != (0, 0)).collect();
    let mut lo = Vec3::splat(f32::INFINITY);
    let mut hi = Vec3::splat(f32::NEG_INFINITY);
    for &c in &slots {
        let (l, h) = node.child_bounds(c);
        lo = lo.min(l);
        hi = hi.max(h);
    }
    if slots.is_empty() {
        (lo, hi) = (Vec3::ZERO, Vec3::ZERO);
    }
    let mut texels = [[0u32; 4]; 3];
    let mut exps = 0u32;
    for axis in 0..3 {
        let e = exponent(lo[axis], hi[axis]);
        exps |= e << (8 * axis);
        texels[0][axis] = lo[axis].to_bits();
        for &c in &slots {
            let (l, h) = node.child_bounds(c);
            let (ql, qh) = (
                plane_below(lo[axis], e, l[axis]),
                plane_above(lo[axis], e, h[axis]),
            );
            let (word_lo, word_hi) = (2 * axis, 2 * axis + 1);
            texels[1 + word_lo / 4][word_lo % 4] |= ql << (8 * c);
            texels[1 + word_hi / 4][word_hi % 4] |= qh << (8 * c);
        }
    }
    texels[0][3] = exps;
    texels
}

/// Plane `q` of the grid with origin `origin` and step exponent `e`, as the GPU decodes it.
pub fn decode(origin: f32, e: u32, q: u32) -> f32 {
    origin + q as f32 * f32::from_bits(e << 23)
}

/// The smallest step exponent whose 255th plane reaches `hi` (at least 1, so that steps are
/// normal numbers that no GPU flushes to zero; at most 254).
fn exponent(origin: f32, hi: f32) -> u32 {
    let step = (f64::from(hi) - f64::from(origin)) / 255.0;
    let mut e = if step > 0.0 {
        (step.log2().floor() as i64 + 127).clamp(1, 254) as u32
    } else {
        1
    };
    while e > 1 && decode(origin, e - 1, 255) >= hi {
        e -= 1;
    }
    while e < 254 && decode(origin, e, 255) < hi {
        e += 1;
    }
    e
}

/// The largest plane that decodes to at most `v` (plane 0 is the origin, which is at most v).
fn plane_below(origin: f32, e: u32, v: f32) -> u32 {
    let step = f64::from(f32::from_bits(e << 23));
    let mut q = ((f64::from(v) - f64::from(origin)) / step)
        .floor()
        .clamp(0.0, 255.0) as u32;
    while q > 0 && decode(origin, e, q) > v {
        q -= 1;
    }
    while q < 255 && decode(origin, e, q + 1) <= v {
        q += 1;
    }
    q
}

/// The smallest plane that decodes to at least `v` (the exponent makes plane 255 reach it).
fn plane_above(origin: f32, e: u32, v: f32) -> u32 {
    let step = f64::from(f32::from_bits(e << 23));
    let mut q = ((f64::from(v) - f64::from(origin)) / step)
        .ceil()
        .clamp(0.0, 255.0) as u32;
    while q < 255 && decode(origin, e, q) < v {
        q += 1;
    }
    while q > 0 && decode(origin, e, q - 1) >= v {
        q -= 1;
    }
    q
}

/// The boxes a compressed node decodes to, child by child.
#[cfg(test)]
fn decoded_bounds(texels: &[[u32; 4]; 3], c: usize) -> (Vec3, Vec3) {
    let plane = |axis: usize, hi: bool| {
        let word = 2 * axis + usize::from(hi);
        let q = (texels[1 + word / 4][word % 4] >> (8 * c)) & 0xff;
        let e = (texels[0][3] >> (8 * axis)) & 0xff;
        decode(f32::from_bits(texels[0][axis]), e, q)
    };
    (
        Vec3::new(plane(0, false), plane(1, false), plane(2, false)),
        Vec3::new(plane(0, true), plane(1, true), plane(2, true)),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every decoded child box contains the true one and exceeds it by at most one step per
    /// side, over boxes from 1e-30 to 1e30 in size and far from the origin.
    #[test]
    fn decoded_boxes_contain_the_true_ones_and_are_tight() {
        let mut s = 1u64;
        let mut f = || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (s >> 40) as f32 / (1u64 << 24) as f32
        };
        for i in 0..20_000 {
            let scale = 10f32.powi((i % 61) - 30);
            let offset = Vec3::new(f() - 0.5, f() - 0.5, f() - 0.5) * 1e6 * f().powi(4);
            let mut node = GpuWideNode::empty();
            let kids = 1 + i as usize % WIDE;
            for c in 0..kids {
                let a = offset + Vec3::new(f(), f(), f()) * scale;
                let b = a + Vec3::new(f(), f(), f()) * scale * f();
                node.set_child(c, (a, b), 7, 1);
            }
            let q = quantize(&node);
            let (mut lo, mut hi) = (Vec3::INFINITY, Vec3::NEG_INFINITY);
            for c in 0..kids {
                let (a, b) = node.child_bounds(c);
                lo = lo.min(a);
                hi = hi.max(b);
            }
            for c in 0..kids {
                let (a, b) = node.child_bounds(c);
                let (da, db) = decoded_bounds(&q, c);
                assert!(
                    da.cmple(a).all() && db.cmpge(b).all(),
                    "{a} {b} in {da} {db}"
                );
                // At most a step (under 2/255 of the node's extent, or twice that where rounding
                // bumps the exponent) per side, plus the decode's rounding.
                let slack =
                    (hi - lo) * (4.0 / 255.0) + a.abs().max(b.abs()) * (4.0 * f32::EPSILON) + 1e-37;
                assert!((a - da).cmple(slack).all() && (db - b).cmple(slack).all());
            }
        }
    }
}
