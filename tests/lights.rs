//! Light sampling through the real WGSL code on lavapipe: lights are picked in proportion to
//! their power and points are uniform on each triangle (Pearson chi-square), and the pdf a
//! sample reports equals the pdf that MIS re-evaluates for the same point.

use glam::Vec3;
use veach::gpu::SceneBuffers;
use veach::{Material, PunctualLight, Scene};
use veach_tests::{gpu, pearson, run_test_kernel};

#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
struct LightTestParams {
    point: [f32; 4],
    count: u32,
    seed: u32,
    light_count: u32,
    row_pitch: u32,
}

const BINS: usize = 8;

/// Three emissive triangles of different areas and radiances (one double-sided) facing the
/// shading point, a point light and a spot light.
fn scene() -> Scene {
    let mut s = Scene::new();
    let tris = [
        (
            [
                Vec3::new(-1.0, 2.0, -1.0),
                Vec3::new(1.0, 2.0, -1.0),
                Vec3::new(0.0, 2.0, 1.0),
            ],
            Vec3::new(1.0, 2.0, 3.0),
            false,
        ),
        (
            [
                Vec3::new(2.0, 0.0, 0.0),
                Vec3::new(2.0, 0.5, 0.0),
                Vec3::new(2.0, 0.0, 0.3),
            ],
            Vec3::new(10.0, 10.0, 10.0),
            true,
        ),
        (
            [
                Vec3::new(-3.0, -1.0, 0.0),
                Vec3::new(-3.0, 1.0, 2.0),
                Vec3::new(-3.0, 1.0, -2.0),
            ],
            Vec3::new(0.5, 0.2, 0.1),
            false,
        ),
    ];
    for (v, le, double_sided) in tris {
        let m = s.add_material(Material {
            double_sided,
            ..Material::emissive(Vec3::ZERO, le)
        });
        // Orient each triangle to face the origin (the shading point is near it).
        let n = (v[1] - v[0]).cross(v[2] - v[0]);
        let idx = if n.dot(-v[0]) > 0.0 {
            [0, 1, 2]
        } else {
            [0, 2, 1]
        };
        s.add_mesh(&v, &[], &[idx], m).unwrap();
    }
    s.add_light(PunctualLight::Point {
        position: Vec3::new(0.0, -2.0, 0.0),
        intensity: Vec3::new(1.0, 1.0, 2.0),
    });
    s.add_light(PunctualLight::Spot {
        position: Vec3::new(0.0, 0.0, 3.0),
        direction: Vec3::new(0.0, 0.0, -1.0),
        intensity: Vec3::splat(3.0),
        inner_cone: 0.2,
        outer_cone: 0.5,
    });
    s
}

/// Each light's power computed here independently of the host's light table.
fn powers(s: &Scene) -> Vec<f64> {
    let mean = |v: Vec3| f64::from(v.x + v.y + v.z) / 3.0;
    let mut p: Vec<f64> = (0..s.triangles.len())
        .map(|t| {
            let [a, b, c] = s.triangle_positions(t);
            let m = &s.materials[s.triangle_materials[t] as usize];
            let area = 0.5 * f64::from((b - a).cross(c - a).length());
            mean(m.emission())
                * area
                * std::f64::consts::PI
                * if m.double_sided { 2.0 } else { 1.0 }
        })
        .collect();
    for l in &s.lights {
        p.push(match *l {
            PunctualLight::Point { intensity, .. } => 4.0 * std::f64::consts::PI * mean(intensity),
            PunctualLight::Spot {
                intensity,
                inner_cone,
                outer_cone,
                ..
            } => {
                std::f64::consts::TAU
                    * (1.0 - 0.5 * f64::from(inner_cone.cos() + outer_cone.cos()))
                    * mean(intensity)
            }
            PunctualLight::Directional { .. } => unreachable!(),
        });
    }
    p
}

/// Barycentrics of q in triangle (a, b, c), by least squares in the triangle's plane.
fn barycentrics(q: Vec3, [a, b, c]: [Vec3; 3]) -> (f64, f64) {
    let (e1, e2, d) = ((b - a).as_dvec3(), (c - a).as_dvec3(), (q - a).as_dvec3());
    let (d11, d12, d22) = (e1.dot(e1), e1.dot(e2), e2.dot(e2));
    let (d1, d2) = (d.dot(e1), d.dot(e2));
    let det = d11 * d22 - d12 * d12;
    ((d22 * d1 - d12 * d2) / det, (d11 * d2 - d12 * d1) / det)
}

/// Chi-square over (light, cell) with 8 × 8 cells per triangle in (s, v) = (b1 + b2,
/// b2 / (b1 + b2)), where a uniform point has density 2s · 1 on [0,1]²; α = 0.01 (one test).
/// 2^18 samples: the smallest expected cell count is ~60.
#[test]
fn lights_are_picked_by_power_and_sampled_uniformly_by_area() {
    let s = scene();
    let buffers = SceneBuffers::new(gpu(), &s).unwrap();
    let n = 1usize << 18;
    let params = LightTestParams {
        point: [0.1, 0.2, -0.1, 1.0],
        count: n as u32,
        seed: 9,
        light_count: buffers.light_count,
        row_pitch: (n / 64) as u32 * 64,
    };
    let out: Vec<[f32; 4]> = run_test_kernel(
        "test_lights",
        &buffers,
        &params,
        2 * n,
        ((n / 64) as u32, 1),
    );
    let power = powers(&s);
    let total: f64 = power.iter().sum();
    let ntri = s.triangles.len();
    let cells = ntri * BINS * BINS + s.lights.len();
    let mut observed = vec![0.0; cells];
    let mut expected = vec![0.0; cells];
    for (l, p) in power.iter().enumerate() {
        let pick = p / total * n as f64;
        if l < ntri {
            for i in 0..BINS {
                let (s0, s1) = (i as f64 / BINS as f64, (i + 1) as f64 / BINS as f64);
                for j in 0..BINS {
                    expected[l * BINS * BINS + i * BINS + j] =
                        pick * (s1 * s1 - s0 * s0) / BINS as f64;
                }
            }
        } else {
            expected[ntri * BINS * BINS + (l - ntri)] = pick;
        }
    }
    let mut pdf_mismatch = 0;
    for k in 0..n {
        let [qx, qy, qz, lbits] = out[2 * k];
        let [pdf, pdf_again, li, valid] = out[2 * k + 1];
        let l = lbits.to_bits() as usize;
        assert!(l < power.len(), "light index {l}");
        if l < ntri {
            assert_eq!(valid, 1.0, "triangle samples facing the point are valid");
            let (b1, b2) = barycentrics(Vec3::new(qx, qy, qz), s.triangle_positions(l));
            let ss = (b1 + b2).clamp(0.0, 1.0 - 1e-12);
            let v = (b2 / (b1 + b2).max(1e-30)).clamp(0.0, 1.0 - 1e-12);
            observed[l * BINS * BINS
                + (ss * BINS as f64) as usize * BINS
                + (v * BINS as f64) as usize] += 1.0;
            if (pdf - pdf_again).abs() > 1e-4 * pdf {
                pdf_mismatch += 1;
            }
            let le = s.materials[s.triangle_materials[l] as usize].emission();
            assert!((li - le.x).abs() <= 1e-6 * le.x);
        } else {
            observed[ntri * BINS * BINS + (l - ntri)] += 1.0;
        }
    }
    assert_eq!(pdf_mismatch, 0, "sampled pdf differs from the MIS pdf");
    let (stat, dof, p) = pearson(&observed, &expected).unwrap();
    eprintln!("chi-square {stat:.1} with {dof} dof: p = {p:.4}");
    assert!(
        p > 0.01,
        "light sampling fails chi-square: {stat:.1} with {dof} dof, p = {p:.2e}"
    );
}

/// A sanity check of the chi-square code itself: a deliberately wrong expectation (50% more
/// mass in one cell, 50% less in another) must be rejected, the right one accepted.
#[test]
fn chi_square_rejects_a_wrong_distribution() {
    let observed: Vec<f64> = vec![1000.0; 50];
    let mut expected = observed.clone();
    expected[0] = 1500.0;
    expected[1] = 500.0;
    let (_, _, p) = pearson(&observed, &expected).unwrap();
    assert!(p < 1e-6, "{p}");
    let (_, _, p) = pearson(&observed, &observed).unwrap();
    assert!(p > 0.99, "{p}");
}

#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
struct EnvTestParams {
    count: u32,
    seed: u32,
    row_pitch: u32,
    pad: u32,
}

/// Environment sampling through the real WGSL (`env_sample` by way of `sample_light` and
/// `sample_emission`) on a map with a sharp sun and a smooth sky (`sun_and_sky`, turned by
/// 30°): the directions of light samples, and the reversed directions of light subpaths, are
/// distributed as luminance × solid angle, checked by Pearson chi-square over cells of half a
/// texel (128 × 64 cells, each expected N · L(texel) · Δω(cell) / ∫ L dω, computed here from the
/// map's texels; 2^20 samples: a sky cell near the horizon expects ~50, polar cells are pooled),
/// α = 0.01 each; each sample's radiance is the host's nearest-texel lookup of its direction
/// (mapping and rotation agree), and its pdf equals the pdf `env_lookup` re-evaluates (what
/// MIS uses when a BSDF sample escapes) and luminance / ∫ luminance dω — up to 1e-4 of the
/// samples, those that land on a cell's edge in one computation and beside it in the other.
#[test]
fn the_environment_is_sampled_by_luminance_and_its_pdf_matches() {
    use veach::scene::environment::{cell_solid_angle, luminance};
    let env = veach_tests::sun_and_sky();
    let mut s = Scene::new();
    let m = s.add_material(Material::diffuse(Vec3::splat(0.5)));
    let (p, t) = veach::scene::procedural::quad(Vec3::new(0.0, -10.0, 0.0), Vec3::X, Vec3::Z);
    s.add_mesh(&p, &[], &t, m).unwrap();
    s.environment = Some(env.clone());
    let buffers = SceneBuffers::new(gpu(), &s).unwrap();
    let n = 1usize << 20;
    let params = EnvTestParams {
        count: n as u32,
        seed: 3,
        row_pitch: 1024 * 64,
        pad: 0,
    };
    let out: Vec<[f32; 4]> = run_test_kernel(
        "test_environment",
        &buffers,
        &params,
        3 * n,
        (1024, (n / (1024 * 64)) as u32),
    );
    let (w, h) = (env.width, env.height);
    let integral: f64 = (0..h)
        .map(|j| {
            (0..w)
                .map(|i| f64::from(luminance(env.radiance[(j * w + i) as usize])))
                .sum::<f64>()
                * cell_solid_angle(j, w, h)
        })
        .sum();
    let (bw, bh) = (2 * w, 2 * h);
    let mut expected = vec![0.0; (bw * bh) as usize];
    for j in 0..bh {
        for i in 0..bw {
            let texel = env.radiance[((j / 2) * w + i / 2) as usize];
            expected[(j * bw + i) as usize] =
                n as f64 * f64::from(luminance(texel)) * cell_solid_angle(j, bw, bh) / integral;
        }
    }
    let bin = |d: Vec3| {
        let (u, v) = env.uv(d);
        let i = ((u * bw as f32) as u32).min(bw - 1);
        let j = ((v * bh as f32) as u32).min(bh - 1);
        (j * bw + i) as usize
    };
    let mut light = vec![0.0; expected.len()];
    let mut emitted = vec![0.0; expected.len()];
    let (mut mismatched, mut invalid) = (0usize, 0usize);
    for k in 0..n {
        let [dx, dy, dz, pdf] = out[3 * k];
        let [pdf_back, r, g, b] = out[3 * k + 1];
        let [ex, ey, ez, epdf] = out[3 * k + 2];
        if pdf < 0.0 || epdf < 0.0 {
            invalid += 1;
            continue;
        }
        let d = Vec3::new(dx, dy, dz);
        let e = -Vec3::new(ex, ey, ez);
        assert!((d.length() - 1.0).abs() < 1e-4 && (e.length() - 1.0).abs() < 1e-4);
        light[bin(d)] += 1.0;
        emitted[bin(e)] += 1.0;
        let host = env.radiance_towards(d);
        let host_pdf = f64::from(luminance(host)) / integral;
        let rel = |a: f64, b: f64| (a - b).abs() <= 1e-4 * b.abs().max(1e-12);
        let host_epdf = f64::from(luminance(env.radiance_towards(e))) / integral;
        if !(rel(f64::from(pdf), host_pdf)
            && rel(f64::from(pdf_back), f64::from(pdf))
            && rel(f64::from(r), f64::from(host.x))
            && rel(f64::from(g), f64::from(host.y))
            && rel(f64::from(b), f64::from(host.z))
            && rel(f64::from(epdf), host_epdf))
        {
            mismatched += 1;
        }
    }
    assert_eq!(
        invalid, 0,
        "samples of a map without black texels are valid"
    );
    assert!(
        mismatched as f64 <= 1e-4 * n as f64,
        "{mismatched} of {n} samples disagree with the host's lookup of their direction"
    );
    for (what, observed) in [("light samples", &light), ("light subpaths", &emitted)] {
        let (stat, dof, p) = pearson(observed, &expected).unwrap();
        eprintln!("{what}: chi-square {stat:.1} with {dof} dof: p = {p:.4}");
        assert!(
            p > 0.01,
            "environment {what} fail chi-square: {stat:.1} with {dof} dof, p = {p:.2e}"
        );
    }
}
