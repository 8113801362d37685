//! Closed-form scenes rendered by every method (pt, lt, bpt, vpl), per pixel and per channel,
//! against references computed here on the CPU from the scene description alone (the camera,
//! the lights and the Lambertian BRDF written out from the glTF specification, sharing no
//! code with the kernels):
//! - a diffuse plane under a point, a spot (with the specification's smooth cone falloff) and
//!   a directional light, max depth 2;
//! - a double-sided emitter above a diffuse plane, facing it with its front and with its back
//!   (both faces emit; light subpaths must leave either face with the right pdf);
//! - a smooth-shaded tessellated sphere under a directional light (shading normals on a
//!   non-delta surface, light tracing through its shading-normal correction);
//! - the furnace's geometric series for every max depth;
//! - a diffuse plane under an environment with a sharp sun and a smooth sky, turned about +Y
//!   (its irradiance by quadrature over the map's texels), and a flat-shaded sphere under a
//!   constant sky, whose every point sees the whole hemisphere of sky: radiance ρ L. Where the
//!   camera sees the environment itself, the reference is the map's texel (light tracing
//!   cannot sample those paths: its reference leaves them out).
//!
//! Images are 48×32 (not square: a swapped aspect ratio fails), and the light scenes render
//! with 500 paths in flight, so that each pass is 4 sub-passes and the splats of light
//! tracing and bidirectional connections are normalised across them.
//!
//! Statistics: each method renders 16 independent batches (seeds); per pixel and channel
//! z = (mean − reference) / SE, SE from the batch spread (Student's t with 15 degrees of
//! freedom), plus a relative floor of 2e-3 of the reference for the CPU reference's own
//! integration error (8×8 stratified points per pixel against the GPU's jittered samples).
//! At least 99% of the pixel-channels must lie within 3.89 (two-sided p = 1e-4 for a normal,
//! 1.4e-3 for t15: about 7 expected outliers in 4608 tests, 46 allowed), none beyond 8 (a
//! gross error), and each channel's image mean within 4 standard errors (the pixels are
//! independent, so their variances add).

use glam::{Vec3, Vec4Swizzles};
use veach::scene::procedural::{quad, uv_sphere};
use veach::{Camera, Material, Method, PunctualLight, RenderConfig, Renderer, Scene, VplOptions};
use veach_tests::{batched_from, gpu};

const METHODS: [Method; 4] = [Method::Pt, Method::Lt, Method::Bpt, Method::Vpl];
const W: u32 = 48;
const H: u32 = 32;
const PI: f64 = std::f64::consts::PI;

fn config(method: Method, spp: u32, max_depth: u32, in_flight: Option<u32>) -> RenderConfig {
    RenderConfig {
        method,
        width: W,
        height: H,
        spp,
        max_depth,
        max_paths_in_flight: in_flight,
        vpl: VplOptions {
            count: 64,
            clamp: None,
            ..Default::default()
        },
        ..Default::default()
    }
}

/// The primary ray through image point (fx, fy) in pixels (y down) of glTF's pinhole camera:
/// looking down its local −Z, +Y up, vertical field of view `yfov`, aspect width / height.
fn camera_ray(cam: &Camera, fx: f64, fy: f64) -> (Vec3, Vec3) {
    let tan = (f64::from(cam.yfov) * 0.5).tan();
    let aspect = f64::from(W) / f64::from(H);
    let ndc_x = 2.0 * fx / f64::from(W) - 1.0;
    let ndc_y = 1.0 - 2.0 * fy / f64::from(H);
    let d = glam::Vec4::new(
        (ndc_x * tan * aspect) as f32,
        (ndc_y * tan) as f32,
        -1.0,
        0.0,
    );
    let d = (cam.world_from_camera * d).xyz().normalize();
    (cam.position(), d)
}

/// A per-pixel reference; `None` for a pixel near an edge (its points, or those of a
/// neighbouring pixel, do not all see the same surface: a sliver of a bright emitter between
/// the 8×8 points would be missed), where the stratified average and the renderer's jittered
/// one differ by a coverage error that is not the renderer's.
type Reference = Vec<Option<[f64; 3]>>;

/// Per pixel: the mean of `radiance(origin, direction)` (a value and the id of the surface
/// seen) over 8×8 stratified points of the pixel.
fn reference(cam: &Camera, radiance: impl Fn(Vec3, Vec3) -> ([f64; 3], u32)) -> Reference {
    let k = 8;
    let mut out = vec![None; (W * H) as usize];
    // The surface every point of a pixel sees, or u32::MAX where they differ.
    let mut seen = vec![u32::MAX; (W * H) as usize];
    for y in 0..H {
        for x in 0..W {
            let mut acc = [0.0; 3];
            let mut ids = Vec::new();
            for sy in 0..k {
                for sx in 0..k {
                    let fx = f64::from(x) + (f64::from(sx) + 0.5) / f64::from(k);
                    let fy = f64::from(y) + (f64::from(sy) + 0.5) / f64::from(k);
                    let (o, d) = camera_ray(cam, fx, fy);
                    let (l, id) = radiance(o, d);
                    ids.push(id);
                    for c in 0..3 {
                        acc[c] += l[c];
                    }
                }
            }
            if ids.iter().all(|&i| i == ids[0]) {
                seen[(y * W + x) as usize] = ids[0];
                out[(y * W + x) as usize] = Some(acc.map(|v| v / f64::from(k * k)));
            }
        }
    }
    for i in 0..out.len() {
        let me = seen[i];
        if me == u32::MAX || veach_tests::any_neighbour(W, H, i, |j| seen[j] != me) {
            out[i] = None;
        }
    }
    out
}

/// Where the ray (o, d) meets the plane z = 0 inside |x|, |y| < half, if it does.
fn hit_plane(o: Vec3, d: Vec3, half: f32) -> Option<Vec3> {
    if d.z >= 0.0 {
        return None;
    }
    let t = -o.z / d.z;
    let q = o + d * t;
    (q.x.abs() < half && q.y.abs() < half).then_some(q)
}

/// The per-pixel, per-channel test of the module's header.
fn assert_matches(name: &str, mean: &[[f64; 3]], var: &[[f64; 3]], reference: &Reference) {
    let (mut tests, mut outliers, mut worst) = (0usize, 0usize, 0.0f64);
    let (mut sum_d, mut sum_var) = ([0.0f64; 3], [0.0f64; 3]);
    let mut zs = vec![0.0f64; mean.len()];
    let peak = reference
        .iter()
        .flatten()
        .flatten()
        .fold(0.0f64, |a, &b| a.max(b));
    let edges = reference.iter().filter(|r| r.is_none()).count();
    for i in 0..mean.len() {
        let Some(reference) = reference[i] else {
            continue;
        };
        for c in 0..3 {
            let d = mean[i][c] - reference[c];
            // The reference's integration error, and an absolute floor where the image is
            // almost black (a spot's cone edge), far below any error worth finding.
            let floor = 2e-3 * reference[c].abs() + 1e-4 * peak;
            let z = d.abs() / (var[i][c].sqrt() + floor);
            sum_d[c] += d;
            sum_var[c] += var[i][c] + floor * floor;
            zs[i] = zs[i].max(z);
            tests += 1;
            worst = worst.max(z);
            if z > 3.89 {
                outliers += 1;
                if std::env::var("VEACH_DEBUG_Z").is_ok() {
                    eprintln!(
                        "  {name}: pixel ({}, {}) channel {c}: {:.5} ± {:.5} vs {:.5} (z {z:.1})",
                        i as u32 % W,
                        i as u32 / W,
                        mean[i][c],
                        var[i][c].sqrt(),
                        reference[c]
                    );
                }
            }
        }
    }
    let z_mean = [0, 1, 2].map(|c| sum_d[c] / sum_var[c].sqrt());
    eprintln!(
        "{name}: {outliers} of {tests} pixel-channels beyond 3.89σ ({edges} edge pixels \
         skipped), worst {worst:.2}σ, image-mean z {z_mean:.2?}"
    );
    let saved = if outliers * 100 > tests || worst > 8.0 || z_mean.iter().any(|z| z.abs() > 4.0) {
        let reference: Vec<[f64; 3]> = reference.iter().map(|r| r.unwrap_or_default()).collect();
        veach_tests::save_failure(name, (W, H), mean, &reference, &zs)
    } else {
        String::new()
    };
    assert!(
        outliers * 100 <= tests,
        "{name}: {outliers} of {tests} pixel-channels beyond 3.89σ {saved}"
    );
    assert!(
        worst <= 8.0,
        "{name}: a pixel-channel is {worst:.2}σ off {saved}"
    );
    for (c, z) in z_mean.iter().enumerate() {
        assert!(
            z.abs() <= 4.0,
            "{name}: channel {c}'s image mean is {z:.2}σ off {saved}"
        );
    }
}

/// Renders `scene` with every method (16 batches of `spp`; light tracing, whose splats land
/// anywhere, 16 × `spp`, so that every pixel gets hits in every batch) and compares each with
/// `reference`.
fn every_method_matches(
    label: &str,
    scene: &Scene,
    spp: u32,
    max_depth: u32,
    reference: &Reference,
) {
    every_method_matches_with(label, scene, spp, max_depth, reference, reference);
}

/// [`every_method_matches`] for scenes of many small regions (texels, quads, a hole), where up
/// to 60% of the pixels may be edges: at least 600 pixels are still compared.
fn every_method_matches_in_pieces(
    label: &str,
    scene: &Scene,
    spp: u32,
    max_depth: u32,
    reference: &Reference,
) {
    let edges = reference.iter().filter(|r| r.is_none()).count();
    assert!(
        edges * 5 < reference.len() * 3,
        "{label}: {edges} edge pixels"
    );
    check_every_method(label, scene, spp, max_depth, reference, reference);
}

/// [`every_method_matches`] with another reference for light tracing (one that leaves out
/// the pixels where the camera sees the environment, which light tracing cannot sample).
fn every_method_matches_with(
    label: &str,
    scene: &Scene,
    spp: u32,
    max_depth: u32,
    reference: &Reference,
    lt_reference: &Reference,
) {
    let edges = reference.iter().filter(|r| r.is_none()).count();
    assert!(edges * 5 < reference.len(), "{label}: {edges} edge pixels");
    check_every_method(label, scene, spp, max_depth, reference, lt_reference);
}

fn check_every_method(
    label: &str,
    scene: &Scene,
    spp: u32,
    max_depth: u32,
    reference: &Reference,
    lt_reference: &Reference,
) {
    let r = Renderer::new(gpu(), scene).unwrap();
    for (k, method) in METHODS.into_iter().enumerate() {
        let spp = if method == Method::Lt { 16 * spp } else { spp };
        let cfg = config(method, spp, max_depth, Some(500));
        let (mean, var) = batched_from(&r, &cfg, 16, 3000 + 100 * k as u32);
        let reference = if method == Method::Lt {
            lt_reference
        } else {
            reference
        };
        assert_matches(&format!("{label}, {method}"), &mean, &var, reference);
    }
}

const RHO: f32 = 0.6;

/// A 10 × 10 diffuse plane z = 0 of albedo RHO, seen obliquely.
fn plane_scene() -> Scene {
    let mut scene = Scene::new();
    let m = scene.add_material(Material::diffuse(Vec3::splat(RHO)));
    let (p, t) = quad(Vec3::ZERO, Vec3::X * 5.0, Vec3::Y * 5.0);
    scene.add_mesh(&p, &[], &t, m).unwrap();
    scene.camera = Camera::look_at(
        Vec3::new(0.4, -2.0, 1.6),
        Vec3::new(0.0, 0.2, 0.0),
        Vec3::Z,
        0.9,
    );
    scene
}

/// Radiance of the Lambertian plane point q (normal +Z) under irradiance `e` (per channel).
fn lambert(e: [f64; 3]) -> [f64; 3] {
    e.map(|v| v * f64::from(RHO) / PI)
}

#[test]
fn a_plane_under_a_point_light_matches_its_closed_form_for_every_method() {
    let mut scene = plane_scene();
    let (pos, intensity) = (Vec3::new(0.3, -0.2, 1.0), Vec3::new(2.0, 1.0, 0.5));
    scene.add_light(PunctualLight::Point {
        position: pos,
        intensity,
    });
    let reference = reference(&scene.camera, |o, d| {
        let Some(q) = hit_plane(o, d, 5.0) else {
            return ([0.0; 3], 0);
        };
        let r = (pos - q).as_dvec3();
        let r2 = r.length_squared();
        // E = I cos θ / r², cos θ = h / r.
        let e = [0, 1, 2].map(|c| f64::from(intensity[c]) * r.z / (r2 * r2.sqrt()));
        (lambert(e), 1)
    });
    every_method_matches("point light", &scene, 4, 2, &reference);
}

#[test]
fn a_plane_under_a_spot_light_matches_its_closed_form_for_every_method() {
    let mut scene = plane_scene();
    let pos = Vec3::new(0.2, 0.3, 1.2);
    let axis = Vec3::new(0.3, -0.1, -1.0).normalize();
    let intensity = Vec3::new(3.0, 2.0, 1.0);
    let (inner, outer) = (0.3f32, 0.6f32);
    scene.add_light(PunctualLight::Spot {
        position: pos,
        direction: axis,
        intensity,
        inner_cone: inner,
        outer_cone: outer,
    });
    // KHR_lights_punctual's recommended falloff: the square of
    // t = clamp((cos θ − cos outer) / (cos inner − cos outer), 0, 1).
    let falloff = |cos_theta: f64| {
        let (ci, co) = (f64::from(inner.cos()), f64::from(outer.cos()));
        let t = ((cos_theta - co) / (ci - co)).clamp(0.0, 1.0);
        t * t
    };
    let reference = reference(&scene.camera, |o, d| {
        let Some(q) = hit_plane(o, d, 5.0) else {
            return ([0.0; 3], 0);
        };
        let r = (pos - q).as_dvec3();
        let r2 = r.length_squared();
        let dist = r2.sqrt();
        let f = falloff(-r.dot(axis.as_dvec3()) / dist);
        let e = [0, 1, 2].map(|c| f64::from(intensity[c]) * f * r.z / (r2 * dist));
        (lambert(e), 1)
    });
    every_method_matches("spot light", &scene, 4, 2, &reference);
}

#[test]
fn a_plane_under_a_directional_light_matches_its_closed_form_for_every_method() {
    let mut scene = plane_scene();
    let dir = Vec3::new(0.4, 0.3, -1.0).normalize();
    let irradiance = Vec3::new(1.5, 1.0, 0.25);
    scene.add_light(PunctualLight::Directional {
        direction: dir,
        irradiance,
    });
    let reference = reference(&scene.camera, |o, d| {
        let Some(_) = hit_plane(o, d, 5.0) else {
            return ([0.0; 3], 0);
        };
        // E = E⊥ cos θ with cos θ = −dir · n.
        let cos = f64::from(-dir.z);
        (
            lambert([0, 1, 2].map(|c| f64::from(irradiance[c]) * cos)),
            1,
        )
    });
    every_method_matches("directional light", &scene, 4, 2, &reference);
}

/// A double-sided emissive square (radiance LE, side 0.6, at height 0.5) above the diffuse
/// plane, the camera seeing both; the plane's irradiance by 24×24-point quadrature over the
/// square (E = LE ∫ cos θ_x cos θ_e / r² dA), and the square itself LE where seen, from
/// either side.
fn double_sided_scene(front_down: bool) -> (Scene, Reference) {
    let le = Vec3::new(2.0, 1.5, 1.0);
    let (centre, half, height) = (Vec3::new(0.1, 0.2, 0.5), 0.3f32, 0.5f32);
    let mut scene = plane_scene();
    let mut emitter = Material::emissive(Vec3::ZERO, le);
    emitter.double_sided = true;
    let m = scene.add_material(emitter);
    // quad(c, u, v) faces u × v: +Z for (X, Y), −Z for (Y, X).
    let (p, t) = if front_down {
        quad(centre, Vec3::Y * half, Vec3::X * half)
    } else {
        quad(centre, Vec3::X * half, Vec3::Y * half)
    };
    scene.add_mesh(&p, &[], &t, m).unwrap();
    let n = 24;
    let cell = f64::from(2.0 * half) / f64::from(n);
    let irradiance = |q: Vec3| -> f64 {
        let mut e = 0.0;
        for j in 0..n {
            for i in 0..n {
                let s = glam::DVec3::new(
                    f64::from(centre.x - half) + (f64::from(i) + 0.5) * cell,
                    f64::from(centre.y - half) + (f64::from(j) + 0.5) * cell,
                    f64::from(height),
                );
                let r = s - q.as_dvec3();
                let r2 = r.length_squared();
                // cos at the plane (normal +Z) and at the emitter (facing down).
                let cos = r.z / r2.sqrt();
                e += cos * cos / r2 * cell * cell;
            }
        }
        e
    };
    let reference = reference(&scene.camera, |o, d| {
        // The emitter first (it is in front of the plane wherever both are hit).
        if d.z.abs() > 1e-9 {
            let t = (height - o.z) / d.z;
            let q = o + d * t;
            if t > 0.0 && (q.x - centre.x).abs() < half && (q.y - centre.y).abs() < half {
                return ([0, 1, 2].map(|c| f64::from(le[c])), 2);
            }
        }
        let Some(q) = hit_plane(o, d, 5.0) else {
            return ([0.0; 3], 0);
        };
        let e = irradiance(q);
        (lambert([0, 1, 2].map(|c| f64::from(le[c]) * e)), 1)
    });
    (scene, reference)
}

#[test]
fn a_double_sided_emitter_lights_the_plane_from_either_face_for_every_method() {
    for front_down in [true, false] {
        let (scene, reference) = double_sided_scene(front_down);
        let label = if front_down {
            "double-sided emitter, front face down"
        } else {
            "double-sided emitter, back face down"
        };
        every_method_matches(label, &scene, 8, 2, &reference);
    }
}

/// The furnace of tests/render.rs (a closed sphere emitting Le and reflecting with albedo ρ,
/// seen from inside): every path of length j + 1 carries Le ρ^j, so with max depth k every
/// pixel is Le Σ_{j<k} ρ^j, for every method. The image mean of each of 16 batches is one
/// sample; their mean must be within 4 standard errors (of the batch spread, plus 1e-4
/// relative for f32 sums) of the series.
#[test]
fn the_furnace_equals_its_geometric_series_for_every_method() {
    let albedo = Vec3::new(0.5, 0.8, 0.2);
    let le = Vec3::new(1.0, 0.5, 2.0);
    let scene = veach_tests::furnace(albedo, le);
    let r = Renderer::new(gpu(), &scene).unwrap();
    for method in METHODS {
        for max_depth in [2u32, 4] {
            let cfg = config(method, 2, max_depth, None);
            let batches = 16;
            let means: Vec<[f64; 3]> = (0..batches)
                .map(|k| {
                    let out = r
                        .render(&RenderConfig {
                            seed: 7000 + k,
                            ..cfg.clone()
                        })
                        .unwrap();
                    out.film.mean.channel_means()
                })
                .collect();
            for c in 0..3 {
                let rho = f64::from(albedo[c]);
                let expected =
                    f64::from(le[c]) * (0..max_depth).map(|j| rho.powi(j as i32)).sum::<f64>();
                let b = f64::from(batches);
                let m = means.iter().map(|v| v[c]).sum::<f64>() / b;
                let var = means.iter().map(|v| (v[c] - m).powi(2)).sum::<f64>() / (b - 1.0);
                let se = (var / b).sqrt() + 1e-4 * expected;
                eprintln!(
                    "furnace {method} depth {max_depth} channel {c}: {m:.5} vs {expected:.5} (SE {se:.2e})"
                );
                assert!(
                    (m - expected).abs() <= 4.0 * se,
                    "furnace, {method}, max depth {max_depth}, channel {c}: {m} vs {expected} (SE {se})"
                );
            }
        }
    }
}

/// Shading normals on a non-delta surface: a smooth-shaded tessellated sphere (vertex normals
/// interpolated) under a directional light, nothing else in the scene, max depth 2 (direct
/// light only; a convex object lights nothing of itself). The radiance at a hit is
/// ρ/π · E⊥ · |n_s · l| where the light is unblocked by the facets (a shadow ray along l) and
/// where the shading and geometric normals agree on the sides of the directions to the camera
/// and to the light (as the renderer requires of every sample), n_s flipped to the geometric
/// normal's side: the convention every method must share (light tracing through its
/// shading-normal correction of the adjoint BSDF).
#[test]
fn a_smooth_shaded_sphere_matches_its_shading_normal_closed_form_for_every_method() {
    let mut scene = Scene::new();
    let m = scene.add_material(Material::diffuse(Vec3::splat(RHO)));
    let (p, n, t) = uv_sphere(Vec3::ZERO, 1.0, 8, 12);
    scene.add_mesh(&p, &n, &t, m).unwrap();
    let l = Vec3::new(0.5, 0.4, 0.77).normalize();
    let irradiance = Vec3::new(1.2, 1.0, 0.8);
    scene.add_light(PunctualLight::Directional {
        direction: -l,
        irradiance,
    });
    scene.camera = Camera::look_at(Vec3::new(0.6, -3.2, 1.0), Vec3::ZERO, Vec3::Z, 0.75);
    let tris: Vec<[glam::DVec3; 3]> = (0..scene.triangles.len())
        .map(|i| scene.triangle_positions(i).map(|v| v.as_dvec3()))
        .collect();
    let closest = |o: glam::DVec3, d: glam::DVec3| -> Option<(f64, usize, f64, f64)> {
        let mut best: Option<(f64, usize, f64, f64)> = None;
        for (i, [a, b, c]) in tris.iter().enumerate() {
            // Möller–Trumbore, with the barycentrics.
            let (e1, e2) = (*b - *a, *c - *a);
            let pv = d.cross(e2);
            let det = e1.dot(pv);
            if det.abs() < 1e-14 {
                continue;
            }
            let tv = o - *a;
            let u = tv.dot(pv) / det;
            let q = tv.cross(e1);
            let v = d.dot(q) / det;
            let th = e2.dot(q) / det;
            if u >= 0.0 && v >= 0.0 && u + v <= 1.0 && th > 1e-9 && best.is_none_or(|b| th < b.0) {
                best = Some((th, i, u, v));
            }
        }
        best
    };
    let ld = l.as_dvec3();
    let reference = reference(&scene.camera, |o, d| {
        let (o, d) = (o.as_dvec3(), d.as_dvec3());
        let Some((th, i, u, v)) = closest(o, d) else {
            return ([0.0; 3], 0);
        };
        let [a, b, c] = tris[i];
        let ng = (b - a).cross(c - a).normalize();
        let idx = scene.triangles[i];
        let vn = |k: usize| scene.normals[idx[k] as usize].as_dvec3();
        let mut ns = (vn(0) * (1.0 - u - v) + vn(1) * u + vn(2) * v).normalize();
        if ns.dot(ng) < 0.0 {
            ns = -ns;
        }
        let wo = -d;
        let q = o + d * th;
        let agree = (ns.dot(wo) * ns.dot(ld) > 0.0) == (ng.dot(wo) * ng.dot(ld) > 0.0);
        // Lit: the light on wo's side of the shading normal, and nothing along l.
        let lit = agree
            && ns.dot(wo) * ns.dot(ld) > 0.0
            && closest(q + ng * (1e-6 * ng.dot(ld).signum()), ld).is_none();
        let e = if lit { ns.dot(ld).abs() } else { 0.0 };
        (lambert([0, 1, 2].map(|c| f64::from(irradiance[c]) * e)), 1)
    });
    every_method_matches("smooth-shaded sphere", &scene, 4, 2, &reference);
}

/// The irradiance of a surface of normal `n` under `env` with nothing in the way:
/// ∫ L(ω) max(0, n · ω) dω by 8 × 8 points per texel, each the centre of its piece of the
/// texel's cell in (φ, cos θ), weighted by that piece's solid angle.
fn env_irradiance(env: &veach::Environment, n: glam::DVec3) -> [f64; 3] {
    let (w, h, k) = (env.width, env.height, 8u32);
    let mut e = [0.0; 3];
    for j in 0..h * k {
        let (c0, c1) = (
            (PI * f64::from(j) / f64::from(h * k)).cos(),
            (PI * f64::from(j + 1) / f64::from(h * k)).cos(),
        );
        let dw = 2.0 * PI / f64::from(w * k) * (c0 - c1);
        let cos_t = 0.5 * (c0 + c1);
        let sin_t = (1.0 - cos_t * cos_t).sqrt();
        for i in 0..w * k {
            let phi = 2.0 * PI * ((f64::from(i) + 0.5) / f64::from(w * k) - 0.5);
            let m = glam::DVec3::new(sin_t * phi.sin(), cos_t, -sin_t * phi.cos());
            let d = env.to_world(m.as_vec3()).as_dvec3();
            let cos = n.dot(d);
            if cos <= 0.0 {
                continue;
            }
            let l = env.radiance[((j / k) * w + i / k) as usize] * env.strength;
            for c in 0..3 {
                e[c] += f64::from(l[c]) * cos * dw;
            }
        }
    }
    e
}

/// Per pixel the texel the camera sees, where no surface is in the way: its id is the
/// texel's (so a pixel across two texels counts as an edge), offset past the surfaces' ids.
fn sky(env: &veach::Environment, d: Vec3) -> ([f64; 3], u32) {
    let (u, v) = env.uv(d);
    let i = ((u * env.width as f32) as u32).min(env.width - 1);
    let j = ((v * env.height as f32) as u32).min(env.height - 1);
    let l = env.radiance_towards(d);
    ([0, 1, 2].map(|c| f64::from(l[c])), 16 + j * env.width + i)
}

/// `reference` without the pixels whose centre sees no surface (`hits` false): the
/// environment seen directly, which light tracing cannot sample (pixels across a silhouette
/// are edges, already left out).
fn only_surfaces(
    cam: &Camera,
    reference: &Reference,
    hits: impl Fn(Vec3, Vec3) -> bool,
) -> Reference {
    reference
        .iter()
        .enumerate()
        .map(|(i, r)| {
            let (x, y) = (i as u32 % W, i as u32 / W);
            let (o, d) = camera_ray(cam, f64::from(x) + 0.5, f64::from(y) + 0.5);
            r.filter(|_| hits(o, d))
        })
        .collect()
}

#[test]
fn a_plane_under_a_sun_and_sky_environment_matches_its_closed_form_for_every_method() {
    // The plane y = 0, facing +Y (the map's up, as glTF's), seen obliquely; the sun is 34°
    // above it.
    let mut scene = Scene::new();
    let m = scene.add_material(Material::diffuse(Vec3::splat(RHO)));
    let (p, t) = quad(Vec3::ZERO, Vec3::Z * 5.0, Vec3::X * 5.0);
    scene.add_mesh(&p, &[], &t, m).unwrap();
    scene.camera = Camera::look_at(
        Vec3::new(0.4, 1.6, 2.0),
        Vec3::new(0.0, 0.0, -0.2),
        Vec3::Y,
        0.9,
    );
    let env = veach_tests::sun_and_sky();
    let e = env_irradiance(&env, glam::DVec3::Y);
    scene.environment = Some(env.clone());
    let hit = |o: Vec3, d: Vec3| {
        let t = -o.y / d.y;
        let q = o + d * t;
        d.y < 0.0 && q.x.abs() < 5.0 && q.z.abs() < 5.0
    };
    let reference = reference(&scene.camera, |o, d| {
        if hit(o, d) {
            (lambert(e), 1)
        } else {
            sky(&env, d)
        }
    });
    let lt_reference = only_surfaces(&scene.camera, &reference, hit);
    every_method_matches_with("sun and sky", &scene, 4, 2, &reference, &lt_reference);
}

/// A flat-shaded sphere (no vertex normals: a convex polyhedron) of albedo ρ under a constant
/// sky of radiance L: every point of it sees the whole hemisphere of sky, so its radiance is
/// ρ L at every max depth; the sky itself is L.
#[test]
fn a_convex_object_under_a_constant_sky_has_radiance_albedo_times_sky_for_every_method() {
    let albedo = Vec3::new(0.5, 0.8, 0.2);
    let sky_l = Vec3::new(1.0, 0.5, 2.0);
    let mut scene = Scene::new();
    let m = scene.add_material(Material::diffuse(albedo));
    // Every triangle its own vertices, so that the generated vertex normals are the facets'.
    let (p, _, t) = uv_sphere(Vec3::ZERO, 1.0, 8, 12);
    let flat: Vec<Vec3> = t
        .iter()
        .flat_map(|tri| tri.map(|i| p[i as usize]))
        .collect();
    let tris: Vec<[u32; 3]> = (0..t.len() as u32)
        .map(|k| [3 * k, 3 * k + 1, 3 * k + 2])
        .collect();
    scene.add_mesh(&flat, &[], &tris, m).unwrap();
    scene.camera = Camera::look_at(Vec3::new(0.6, -3.2, 1.0), Vec3::ZERO, Vec3::Z, 0.9);
    scene.environment = Some(veach::Environment::constant(sky_l));
    let tris: Vec<[Vec3; 3]> = (0..scene.triangles.len())
        .map(|i| scene.triangle_positions(i))
        .collect();
    let hits = |o: Vec3, d: Vec3| {
        tris.iter()
            .any(|&tri| veach_tests::intersect_f64(o.as_dvec3(), d.as_dvec3(), tri).is_some())
    };
    let value = |on: bool| {
        let l =
            [0, 1, 2].map(|c| f64::from(sky_l[c]) * if on { f64::from(albedo[c]) } else { 1.0 });
        (l, u32::from(on))
    };
    let reference = reference(&scene.camera, |o, d| value(hits(o, d)));
    let lt_reference = only_surfaces(&scene.camera, &reference, hits);
    every_method_matches_with("constant sky", &scene, 4, 3, &reference, &lt_reference);
}

// ---- Textures and alpha: the kernels' texture code against the host's `Texture::sample` (the
// specification's filtering and wrapping, written on the CPU) and analytic geometry.

use veach::scene::texture::{Filter, Wrap, texture_transform};
use veach::{AlphaMode, Texture, TextureRef, VertexAttributes};

/// A 4 × 4 RGBA8 texture of varied values, among them 128 (0.2158 linear once sRGB-decoded)
/// and the extremes 0 and 255, and an alpha channel.
fn test_texture() -> Texture {
    let texels = (0..16u32)
        .map(|k| {
            let v = |s: u32| ((k * s + 37) % 256) as u8;
            match k {
                0 => [128, 128, 128, 255],
                5 => [255, 0, 255, 128],
                10 => [0, 255, 0, 0],
                _ => [v(53), v(97), v(29), v(71)],
            }
        })
        .collect();
    Texture {
        name: "test".into(),
        width: 4,
        height: 4,
        texels,
        format: "RGBA8".into(),
    }
}

/// An axis-aligned quad of the plane z = `z` over [x0, x1] × [y0, y1], facing `up` (+Z or
/// −Z), with texture coordinates affine in position: uv0 = a0 + m0 · (x, y), uv1 likewise,
/// and colours affine too (so the barycentric interpolation of both triangles is exact).
struct FlatQuad {
    x: (f32, f32),
    y: (f32, f32),
    z: f32,
    uv0: ([f32; 2], [[f32; 2]; 2]),
    uv1: ([f32; 2], [[f32; 2]; 2]),
    colors: Option<[glam::Vec4; 4]>,
}

impl FlatQuad {
    fn corners(&self) -> [Vec3; 4] {
        let (x0, x1) = self.x;
        let (y0, y1) = self.y;
        [
            Vec3::new(x0, y0, self.z),
            Vec3::new(x1, y0, self.z),
            Vec3::new(x1, y1, self.z),
            Vec3::new(x0, y1, self.z),
        ]
    }
    fn uv(set: &([f32; 2], [[f32; 2]; 2]), q: Vec3) -> glam::Vec2 {
        let (a, m) = set;
        glam::Vec2::new(
            a[0] + m[0][0] * q.x + m[0][1] * q.y,
            a[1] + m[1][0] * q.x + m[1][1] * q.y,
        )
    }
    fn contains(&self, q: Vec3) -> bool {
        q.x >= self.x.0 && q.x <= self.x.1 && q.y >= self.y.0 && q.y <= self.y.1
    }
    /// The colour at q, bilinear between the corners' (exactly what two triangles'
    /// barycentric interpolation gives where the colours are affine: the tests keep them so).
    fn color(&self, q: Vec3) -> glam::Vec4 {
        let Some(c) = self.colors else {
            return glam::Vec4::ONE;
        };
        let s = (q.x - self.x.0) / (self.x.1 - self.x.0);
        let t = (q.y - self.y.0) / (self.y.1 - self.y.0);
        c[0].lerp(c[1], s).lerp(c[3].lerp(c[2], s), t)
    }
    fn add(&self, scene: &mut Scene, material: u32, tangents: Vec<glam::Vec4>) {
        let p = self.corners();
        let attributes = VertexAttributes {
            uv0: p.iter().map(|&q| Self::uv(&self.uv0, q)).collect(),
            uv1: p.iter().map(|&q| Self::uv(&self.uv1, q)).collect(),
            tangents,
            colors: self.colors.map(|c| c.to_vec()).unwrap_or_default(),
        };
        scene
            .add_mesh_with(
                &p,
                &[Vec3::Z; 4],
                &attributes,
                &[[0, 1, 2], [0, 2, 3]],
                material,
            )
            .unwrap();
    }
}

/// The camera of `plane_scene`, and a directional light from above, for the texture scenes.
fn texture_scene() -> (Scene, Vec3, Vec3) {
    let mut scene = Scene::new();
    scene.camera = Camera::look_at(
        Vec3::new(0.4, -2.0, 1.6),
        Vec3::new(0.0, 0.2, 0.0),
        Vec3::Z,
        0.9,
    );
    let dir = Vec3::new(0.2, 0.3, -1.0).normalize();
    let irradiance = Vec3::new(1.5, 1.2, 1.0);
    scene.add_light(PunctualLight::Directional {
        direction: dir,
        irradiance,
    });
    (scene, dir, irradiance)
}

/// Four quads side by side on the ground, each a Lambert material whose base colour is the
/// texture through another sampler: REPEAT with a KHR_texture_transform (rotation, scale,
/// offset) on TEXCOORD_0; MIRRORED_REPEAT × CLAMP_TO_EDGE, nearest; REPEAT on TEXCOORD_1;
/// CLAMP_TO_EDGE with vertex colours. Texture coordinates run from −0.8 to 1.9, so every wrap
/// mode is exercised beyond [0, 1]. The radiance is base factor × colour × the texture's
/// bilinear (or nearest) value at the pixel's UV (sRGB-decoded before filtering) × E cos θ / π,
/// max depth 2, for every method.
#[test]
fn textured_quads_match_the_bilinear_texture_times_irradiance_for_every_method() {
    let (mut scene, dir, irradiance) = texture_scene();
    scene.textures.push(test_texture());
    let uv_a = ([-0.2, 0.4], [[0.55, 0.1], [-0.1, -0.6]]);
    let uv_b = ([0.3, -0.8], [[-0.7, 0.05], [0.2, 0.9]]);
    let quads = [
        (-2.2, 0.0, -1.2, 0.9),
        (0.0, 2.2, -1.2, 0.9),
        (-2.2, 0.0, 0.9, 3.2),
        (0.0, 2.2, 0.9, 3.2),
    ]
    .map(|(x0, x1, y0, y1)| FlatQuad {
        x: (x0, x1),
        y: (y0, y1),
        z: 0.0,
        uv0: uv_a,
        uv1: uv_b,
        colors: None,
    });
    let mut quads = quads;
    quads[3].colors = Some([
        glam::Vec4::new(1.0, 0.2, 0.5, 1.0),
        glam::Vec4::new(0.3, 1.0, 0.6, 1.0),
        glam::Vec4::new(0.5, 0.6, 1.0, 1.0),
        glam::Vec4::new(0.9, 0.7, 0.2, 1.0),
    ]);
    // Affine colours: corner 2 = corner 1 + corner 3 − corner 0.
    if let Some(c) = &mut quads[3].colors {
        c[2] = c[1] + c[3] - c[0];
    }
    let refs = [
        TextureRef {
            transform: texture_transform([0.1, -0.3], 0.7, [1.3, 0.8]),
            ..TextureRef::new(0)
        },
        TextureRef {
            wrap_s: Wrap::MirroredRepeat,
            wrap_t: Wrap::ClampToEdge,
            filter: Filter::Nearest,
            ..TextureRef::new(0)
        },
        TextureRef {
            tex_coord: 1,
            ..TextureRef::new(0)
        },
        TextureRef {
            wrap_s: Wrap::ClampToEdge,
            wrap_t: Wrap::ClampToEdge,
            ..TextureRef::new(0)
        },
    ];
    let factor = Vec3::new(0.9, 0.8, 0.7);
    for (q, r) in quads.iter().zip(&refs) {
        let mut m = Material::diffuse(factor);
        m.textures.base_color = Some(r.clone());
        let id = scene.add_material(m);
        q.add(&mut scene, id, Vec::new());
    }
    let tex = test_texture();
    let cos = f64::from(-dir.z);
    let reference = reference(&scene.camera, |o, d| {
        let Some(q) = hit_plane(o, d, 10.0) else {
            return ([0.0; 3], 0);
        };
        let Some(k) = quads.iter().position(|quad| quad.contains(q)) else {
            return ([0.0; 3], 0);
        };
        let quad = &quads[k];
        let uv = if refs[k].tex_coord == 1 {
            FlatQuad::uv(&quad.uv1, q)
        } else {
            FlatQuad::uv(&quad.uv0, q)
        };
        let t = tex.sample(&refs[k], refs[k].apply(uv), true);
        let c = quad.color(q);
        let albedo = [0, 1, 2].map(|i| f64::from(factor[i] * c[i] * t[i]));
        (
            [0, 1, 2].map(|i| albedo[i] * f64::from(irradiance[i]) * cos / PI),
            // The texel the point lies in, so that pixels across a texel edge (where the
            // nearest filter jumps) count as edges.
            1 + k as u32 * 1000
                + u32::from(refs[k].filter == Filter::Nearest) * {
                    let s = refs[k].apply(uv);
                    ((s.x * 4.0).floor() as i32 * 37 + (s.y * 4.0).floor() as i32 + 500) as u32
                },
        )
    });
    every_method_matches_in_pieces("textured quads", &scene, 4, 2, &reference);
}

/// A double-sided emitter whose emission is an emissive texture (sRGB) × emissiveFactor, its
/// front face down, above a diffuse plane: the camera sees its back face emit the texture's
/// value at each point (light tracing through its light-point connection, which reads the
/// texture at the sampled point), and the plane's irradiance is ∫ Le(s) cos cos / r² dA over
/// the emitter by 32 × 32-point quadrature with the texture (nearest: constant on each texel's
/// square, 8 × 8 points each) at each point (light sampling and light subpaths read it too).
#[test]
fn an_emissive_texture_shapes_emission_and_the_light_it_casts_for_every_method() {
    let mut scene = plane_scene();
    scene.textures.push(test_texture());
    let factor = Vec3::new(2.0, 1.5, 1.0);
    let r = TextureRef {
        filter: Filter::Nearest,
        ..TextureRef::new(0)
    };
    let mut emitter = Material::emissive(Vec3::ZERO, factor);
    emitter.double_sided = true;
    emitter.textures.emissive = Some(r.clone());
    let m = scene.add_material(emitter);
    let (x0, x1, y0, y1, height) = (-0.2f32, 0.4f32, -0.1f32, 0.5f32, 0.5f32);
    // Front face down: its corners clockwise seen from above. uv: u along x, v along y.
    let p = [
        Vec3::new(x0, y0, height),
        Vec3::new(x0, y1, height),
        Vec3::new(x1, y1, height),
        Vec3::new(x1, y0, height),
    ];
    let uv_of = |q: Vec3| glam::Vec2::new((q.x - x0) / (x1 - x0), (q.y - y0) / (y1 - y0));
    let attributes = VertexAttributes {
        uv0: p.iter().map(|&q| uv_of(q)).collect(),
        ..Default::default()
    };
    scene
        .add_mesh_with(&p, &[], &attributes, &[[0, 1, 2], [0, 2, 3]], m)
        .unwrap();
    let tex = test_texture();
    let le = |q: Vec3| {
        let t = tex.sample(&r, uv_of(q), true);
        [0, 1, 2].map(|c| f64::from(factor[c] * t[c]))
    };
    let n = 32;
    let (cw, ch) = (
        f64::from(x1 - x0) / f64::from(n),
        f64::from(y1 - y0) / f64::from(n),
    );
    let samples: Vec<(glam::DVec3, [f64; 3])> = (0..n * n)
        .map(|k| {
            let s = glam::DVec3::new(
                f64::from(x0) + (f64::from(k % n) + 0.5) * cw,
                f64::from(y0) + (f64::from(k / n) + 0.5) * ch,
                f64::from(height),
            );
            (s, le(s.as_vec3()))
        })
        .collect();
    let reference = reference(&scene.camera, |o, d| {
        if d.z.abs() > 1e-9 {
            let t = (height - o.z) / d.z;
            let q = o + d * t;
            if t > 0.0 && q.x > x0 && q.x < x1 && q.y > y0 && q.y < y1 {
                let u = uv_of(q);
                return (le(q), 2 + (u.x * 4.0) as u32 * 4 + (u.y * 4.0) as u32);
            }
        }
        let Some(q) = hit_plane(o, d, 5.0) else {
            return ([0.0; 3], 0);
        };
        let mut e = [0.0; 3];
        for (s, l) in &samples {
            let r = *s - q.as_dvec3();
            let r2 = r.length_squared();
            let cos = r.z / r2.sqrt();
            for c in 0..3 {
                e[c] += l[c] * cos * cos / r2 * cw * ch;
            }
        }
        (lambert(e), 1)
    });
    every_method_matches("emissive texture", &scene, 8, 2, &reference);
}

/// A normal texture of one texel (a tangent-space normal tilted towards +u and up the image)
/// on three quads of a flat ground: one with TANGENT given (+x, w = 1), one with MikkTSpace
/// tangents, one with its UV layout mirrored in u and MikkTSpace tangents (as the Khronos
/// NormalTangentMirrorTest lays it out). By the specification the world normal is
/// T·x + B·y + N·z, with T along increasing u and B = w · N × T up the image (decreasing v),
/// so the mirrored quad's normal tilts the other way in x: the same bump, mirrored. Each quad's
/// radiance is ρ/π · E⊥ · (n · l), the shading normal's, under a directional light (zero where
/// the shading normal puts the camera or the light on the other side than the geometric
/// normal does, the renderer's rule for every sample); every method.
#[test]
fn normal_textures_bend_the_shading_normal_as_the_specification_says_for_every_method() {
    let (mut scene, dir, irradiance) = texture_scene();
    // Tangent-space normal (0.35, 0.25, 0.9) encoded in 8 bits.
    let n_t = Vec3::new(0.35, 0.25, 0.9).normalize();
    let enc = |x: f32| ((x * 0.5 + 0.5) * 255.0).round() as u8;
    scene.textures.push(Texture {
        name: "normal".into(),
        width: 1,
        height: 1,
        texels: vec![[enc(n_t.x), enc(n_t.y), enc(n_t.z), 255]],
        format: "RGBA8".into(),
    });
    let dec = |b: u8| 2.0 * f32::from(b) / 255.0 - 1.0;
    let n_t = Vec3::new(dec(enc(n_t.x)), dec(enc(n_t.y)), dec(enc(n_t.z)));
    let rho = Vec3::new(0.7, 0.6, 0.5);
    let mut m = Material::diffuse(rho);
    m.textures.normal = Some(TextureRef::new(0));
    let id = scene.add_material(m);
    // u along +x and v along −y (up the image is +y), or mirrored: u along −x.
    let plain = ([0.0, 0.0], [[0.5, 0.0], [0.0, -0.5]]);
    let mirrored = ([0.0, 0.0], [[-0.5, 0.0], [0.0, -0.5]]);
    let quads = [
        (
            FlatQuad {
                x: (-2.2, 0.0),
                y: (-1.2, 0.9),
                z: 0.0,
                uv0: plain,
                uv1: plain,
                colors: None,
            },
            true,
        ),
        (
            FlatQuad {
                x: (0.0, 2.2),
                y: (-1.2, 0.9),
                z: 0.0,
                uv0: plain,
                uv1: plain,
                colors: None,
            },
            false,
        ),
        (
            FlatQuad {
                x: (-2.2, 2.2),
                y: (0.9, 3.2),
                z: 0.0,
                uv0: mirrored,
                uv1: mirrored,
                colors: None,
            },
            false,
        ),
    ];
    for (q, given) in &quads {
        let tangents = if *given {
            vec![glam::Vec4::new(1.0, 0.0, 0.0, 1.0); 4]
        } else {
            // MikkTSpace on the quad's two triangles, corner by corner; the quad's corners
            // share their tangent (the layout is affine), which this checks.
            let p = q.corners();
            let corners = [0usize, 1, 2, 0, 2, 3];
            let cp: Vec<Vec3> = corners.iter().map(|&i| p[i]).collect();
            let uv: Vec<glam::Vec2> = cp.iter().map(|&c| FlatQuad::uv(&q.uv0, c)).collect();
            let t = veach::scene::texture::mikktspace_tangents(&cp, &[Vec3::Z; 6], &uv);
            assert!(t.iter().all(|x| (*x - t[0]).length() < 1e-5), "{t:?}");
            vec![t[0]; 4]
        };
        q.add(&mut scene, id, tangents);
    }
    let l = -dir;
    let reference = reference(&scene.camera, |o, d| {
        let Some(q) = hit_plane(o, d, 10.0) else {
            return ([0.0; 3], 0);
        };
        let Some(k) = quads.iter().position(|(quad, _)| quad.contains(q)) else {
            return ([0.0; 3], 0);
        };
        // T along increasing u, B up the image (+y here), N = +Z.
        let t = if k == 2 { -Vec3::X } else { Vec3::X };
        let n = (t * n_t.x + Vec3::Y * n_t.y + Vec3::Z * n_t.z).normalize();
        // As everywhere in Veach, a sample counts only where the shading and geometric
        // normals agree on the sides of both directions (the far quad is seen grazing).
        let wo = -d;
        let agree = n.dot(wo) > 0.0 && wo.z > 0.0 && n.dot(l) > 0.0 && l.z > 0.0;
        let e = if agree { f64::from(n.dot(l)) } else { 0.0 };
        (
            [0, 1, 2].map(|c| f64::from(rho[c]) / PI * f64::from(irradiance[c]) * e),
            // A pixel across the line where the sides stop agreeing is an edge.
            1 + k as u32 + 10 * u32::from(agree),
        )
    });
    every_method_matches_in_pieces("normal texture", &scene, 4, 2, &reference);
}

/// An occluder square at height 0.6 over the ground with an 8 × 8 alpha texture (nearest)
/// whose four middle texels are transparent, alphaMode MASK: rays pass the hole, in closest
/// and any-hit traversal alike (the camera sees the ground through it, shadow rays and light
/// subpaths pass it), so the ground's shadow has a lit square; the same occluder with the hole
/// cut in its geometry must give the same image. BLEND: a square of alpha 0.4 passes rays with
/// probability 0.6: the ground in its shadow gets 0.6 E, and the camera sees 0.4 of the square
/// and 0.6 of what is behind it. Both against the analytic picture, every method.
#[test]
fn alpha_masks_and_blending_let_light_through_as_cut_geometry_does_for_every_method() {
    let (base, dir, irradiance) = texture_scene();
    let (half, h) = (0.8f32, 0.6f32);
    let centre = Vec3::new(0.0, 0.5, h);
    // The hole: texels 3..5 × 3..5 of 8, i.e. the middle quarter of each side.
    let hole = |x: f32, y: f32| {
        let s = (x - (centre.x - half)) / (2.0 * half) * 8.0;
        let t = (y - (centre.y - half)) / (2.0 * half) * 8.0;
        (3.0..5.0).contains(&s) && (3.0..5.0).contains(&t)
    };
    let inside = |x: f32, y: f32| (x - centre.x).abs() < half && (y - centre.y).abs() < half;
    let rho_o = Vec3::new(0.8, 0.5, 0.3);
    let rho_g = Vec3::new(0.5, 0.6, 0.7);
    let ground = |scene: &mut Scene| {
        let m = scene.add_material(Material::diffuse(rho_g));
        let (p, t) = quad(Vec3::ZERO, Vec3::X * 5.0, Vec3::Y * 5.0);
        scene.add_mesh(&p, &[], &t, m).unwrap();
    };
    // Occluder geometry: the full square with an alpha texture, or the square minus the hole
    // as four rectangles.
    let occluder_uv = |p: &[Vec3]| -> Vec<glam::Vec2> {
        p.iter()
            .map(|q| {
                glam::Vec2::new(
                    (q.x - (centre.x - half)) / (2.0 * half),
                    1.0 - (q.y - (centre.y - half)) / (2.0 * half),
                )
            })
            .collect()
    };
    let mut masked = base.clone();
    ground(&mut masked);
    masked.textures.push(Texture {
        name: "hole".into(),
        width: 8,
        height: 8,
        // Row 0 is the top of the image: v = 0 at y = centre + half.
        texels: (0..64)
            .map(|k: u32| {
                let (i, j) = (k % 8, k / 8);
                let open = (3..5).contains(&i) && (3..5).contains(&(7 - j));
                [200, 200, 200, if open { 0 } else { 255 }]
            })
            .collect(),
        format: "RGBA8".into(),
    });
    let mut m = Material::diffuse(Vec3::ONE);
    // The texture's rgb is 200: a base colour factor that makes the occluder rho_o overall.
    let t200 = veach::scene::texture::srgb_to_linear(200.0 / 255.0);
    m.base_color = rho_o / t200;
    m.alpha_mode = AlphaMode::Mask(0.5);
    m.textures.base_color = Some(TextureRef {
        filter: Filter::Nearest,
        wrap_s: Wrap::ClampToEdge,
        wrap_t: Wrap::ClampToEdge,
        ..TextureRef::new(0)
    });
    let om = masked.add_material(m);
    let (p, t) = quad(centre, Vec3::X * half, Vec3::Y * half);
    let attributes = VertexAttributes {
        uv0: occluder_uv(&p),
        ..Default::default()
    };
    masked.add_mesh_with(&p, &[], &attributes, &t, om).unwrap();

    let mut cut = base.clone();
    ground(&mut cut);
    let om = cut.add_material(Material::diffuse(rho_o));
    let (lo, hi) = (centre - Vec3::splat(half), centre + Vec3::splat(half));
    let (a, b) = (lo.x + 0.75 * half, lo.x + 1.25 * half);
    let (c, d) = (lo.y + 0.75 * half, lo.y + 1.25 * half);
    for (x0, x1, y0, y1) in [
        (lo.x, hi.x, lo.y, c),
        (lo.x, hi.x, d, hi.y),
        (lo.x, a, c, d),
        (b, hi.x, c, d),
    ] {
        let q = FlatQuad {
            x: (x0, x1),
            y: (y0, y1),
            z: h,
            uv0: ([0.0; 2], [[0.0; 2]; 2]),
            uv1: ([0.0; 2], [[0.0; 2]; 2]),
            colors: None,
        };
        q.add(&mut cut, om, Vec::new());
    }

    let mut blended = base.clone();
    ground(&mut blended);
    let mut m = Material::diffuse(rho_o);
    m.alpha = 0.4;
    m.alpha_mode = AlphaMode::Blend;
    let om = blended.add_material(m);
    let (p, t) = quad(centre, Vec3::X * half, Vec3::Y * half);
    blended.add_mesh(&p, &[], &t, om).unwrap();

    let l = -dir;
    let cos = f64::from(l.z);
    let lit =
        |rho: Vec3, vis: f64| [0, 1, 2].map(|c| f64::from(rho[c] * irradiance[c]) * cos / PI * vis);
    // Where the ray from q towards the light crosses the occluder's plane.
    let towards_light = |q: Vec3| {
        let s = (h - q.z) / l.z;
        let x = q + l * s;
        (x.x, x.y)
    };
    for (label, scene, alpha) in [
        ("alpha mask", &masked, None),
        ("cut geometry", &cut, None),
        ("alpha blend", &blended, Some(0.4f64)),
    ] {
        let blocks = |x: f32, y: f32| inside(x, y) && !(alpha.is_none() && hole(x, y));
        let ground_radiance = |q: Vec3| {
            let (x, y) = towards_light(q);
            let vis = match alpha {
                Some(a) if inside(x, y) => 1.0 - a,
                _ if blocks(x, y) => 0.0,
                _ => 1.0,
            };
            lit(rho_g, vis)
        };
        let reference = reference(&scene.camera, |o, d| {
            let s = (h - o.z) / d.z;
            let x = o + d * s;
            let Some(g) = hit_plane(o, d, 5.0) else {
                return ([0.0; 3], 0);
            };
            let (gx, gy) = towards_light(g);
            let shadow_id = if inside(gx, gy) {
                1 + u32::from(hole(gx, gy))
            } else {
                0
            };
            if s > 0.0 && blocks(x.x, x.y) {
                let top = lit(rho_o, 1.0);
                return match alpha {
                    Some(a) => {
                        let behind = ground_radiance(g);
                        (
                            [0, 1, 2].map(|c| a * top[c] + (1.0 - a) * behind[c]),
                            10 + shadow_id,
                        )
                    }
                    None => (top, 3),
                };
            }
            // Pixels across the hole's or the occluder's edge, or the shadow's, are edges.
            (
                ground_radiance(g),
                20 + shadow_id + 4 * u32::from(inside(x.x, x.y)),
            )
        });
        every_method_matches_in_pieces(label, scene, 4, 2, &reference);
    }
}
