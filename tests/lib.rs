//! Shared helpers of Veach's integration tests: the GPU context, CPU reference ray casting in
//! f64, and random sampling helpers.

use glam::{DVec3, Vec3};
use std::sync::OnceLock;
use veach::gpu::GpuContext;

/// The GPU context shared by a test binary. Panics with the fix when there is no adapter (CI
/// installs lavapipe, so a missing adapter is a setup error, not a skip).
pub fn gpu() -> &'static GpuContext {
    static CTX: OnceLock<GpuContext> = OnceLock::new();
    CTX.get_or_init(|| match GpuContext::new() {
        Ok(c) => {
            eprintln!("adapter: {}", c.adapter_summary());
            c
        }
        Err(e) => panic!("GPU tests need a Vulkan adapter: {e}"),
    })
}

/// A small, seedable PCG32 for test data (deterministic across platforms).
pub struct Pcg(u64);

impl Pcg {
    /// A generator for `seed`.
    pub fn new(seed: u64) -> Self {
        let mut p = Pcg(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ 0xDA3E_39CB_94B9_5BDB);
        p.next_u32();
        p
    }
    /// The next 32 random bits.
    pub fn next_u32(&mut self) -> u32 {
        let old = self.0;
        self.0 = old
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        let xorshifted = (((old >> 18) ^ old) >> 27) as u32;
        let rot = (old >> 59) as u32;
        xorshifted.rotate_right(rot)
    }
    /// Uniform in [0, 1).
    pub fn f32(&mut self) -> f32 {
        (self.next_u32() >> 8) as f32 * (1.0 / 16_777_216.0)
    }
    /// Uniform in [lo, hi).
    pub fn range(&mut self, lo: f32, hi: f32) -> f32 {
        lo + (hi - lo) * self.f32()
    }
    /// Uniform index below `n`.
    pub fn below(&mut self, n: usize) -> usize {
        ((self.next_u32() as u64 * n as u64) >> 32) as usize
    }
    /// Uniform on the unit sphere.
    pub fn sphere(&mut self) -> Vec3 {
        let z = self.range(-1.0, 1.0);
        let phi = self.range(0.0, std::f32::consts::TAU);
        let r = (1.0 - z * z).max(0.0).sqrt();
        Vec3::new(r * phi.cos(), r * phi.sin(), z)
    }
    /// Uniform in the box [lo, hi].
    pub fn in_box(&mut self, lo: Vec3, hi: Vec3) -> Vec3 {
        Vec3::new(
            self.range(lo.x, hi.x),
            self.range(lo.y, hi.y),
            self.range(lo.z, hi.z),
        )
    }
}

/// A CPU ray/triangle hit in f64.
#[derive(Clone, Copy, Debug)]
pub struct CpuHit {
    /// Ray parameter.
    pub t: f64,
    /// Triangle index.
    pub prim: u32,
    /// Smallest barycentric coordinate (how close to an edge the hit is).
    pub margin: f64,
}

/// Möller–Trumbore in f64 (an independent reference for the GPU's watertight f32 test).
pub fn intersect_f64(o: DVec3, d: DVec3, tri: [Vec3; 3]) -> Option<(f64, f64)> {
    let [a, b, c] = tri.map(|v| v.as_dvec3());
    let e1 = b - a;
    let e2 = c - a;
    let p = d.cross(e2);
    let det = e1.dot(p);
    if det == 0.0 {
        return None;
    }
    let inv = 1.0 / det;
    let s = o - a;
    let u = s.dot(p) * inv;
    let q = s.cross(e1);
    let v = d.dot(q) * inv;
    let w = 1.0 - u - v;
    let t = e2.dot(q) * inv;
    if u < 0.0 || v < 0.0 || w < 0.0 || t <= 0.0 {
        return None;
    }
    Some((t, u.min(v).min(w)))
}

/// The closest hit of a ray among all triangles, by brute force.
pub fn brute_force_closest(scene: &veach::Scene, o: Vec3, d: Vec3, tmax: f32) -> Option<CpuHit> {
    let (o, d) = (o.as_dvec3(), d.as_dvec3());
    let mut best: Option<CpuHit> = None;
    for t in 0..scene.triangles.len() {
        if let Some((th, margin)) = intersect_f64(o, d, scene.triangle_positions(t))
            && th < f64::from(tmax)
            && best.is_none_or(|b| th < b.t)
        {
            best = Some(CpuHit {
                t: th,
                prim: t as u32,
                margin,
            });
        }
    }
    best
}
