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
