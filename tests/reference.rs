//! Every method against a CPU path tracer that shares no code with the kernels: a small,
//! slow, f64 tracer written here from the glTF 2.0 specification's BRDF (Appendix B, with
//! KHR_materials_specular, _ior and _transmission) and the choices `bsdf.wgsl` documents
//! where the specification leaves room (smooth glass transmission, thin-walled slabs, the
//! rough glass reflection's min of the two Fresnel terms), on one scene with every material
//! kind (Lambert, rough GGX metal, smooth and rough layered plastic, smooth and rough
//! thin-walled glass) and every light kind (an area light, a point, a spot and a directional
//! light).
//!
//! The tracer's sampling is its own: at each vertex one event uniformly among the delta
//! reflection, the delta transmission and a cosine-distributed non-delta direction (whichever
//! the material has), light sampling of every light at each non-delta vertex, and emission
//! counted only where the path arrives through a delta event or from the camera: unbiased
//! for every path family except those from a delta light through a delta bounce (L_δ S …),
//! which none of the camera-side techniques samples. The scene keeps the delta lights away
//! from the smooth surfaces (a wall shadows them), so that family carries no light and every
//! method's answer is the same. Light tracing and virtual point lights cannot sample what is
//! seen in a mirror or through glass (… S E, … S D S E): for them the pixels whose primary
//! rays meet a smooth surface are left out.
//!
//! 24×16 (not square), max depth 4. The CPU reference: 4096 samples per pixel, its variance
//! from the samples. Each method: 16 batches, the variance from their spread. Per pixel and
//! channel z = (GPU − CPU) / √(var_gpu + var_cpu): at least 99% within 3.89, none beyond 8,
//! each channel's image mean within 4 standard errors.

use glam::{DVec3, Vec3, Vec4Swizzles};
use rayon::prelude::*;
use veach::scene::procedural::quad;
use veach::{Camera, Material, Method, PunctualLight, RenderConfig, Renderer, Scene, VplOptions};
use veach_tests::{Pcg, batched_from, gpu, intersect_f64};

const W: u32 = 24;
const H: u32 = 16;
const MAX_DEPTH: u32 = 4;
const PI: f64 = std::f64::consts::PI;

fn dielectric(base: Vec3, roughness: f32) -> Material {
    Material {
        base_color: base,
        metallic: 0.0,
        roughness,
        specular_factor: 1.0,
        ..Default::default()
    }
}

fn thin_glass(roughness: f32) -> Material {
    Material {
        base_color: Vec3::new(0.9, 0.95, 1.0),
        metallic: 0.0,
        roughness,
        transmission: 1.0,
        ior: 1.5,
        volume: false,
        ..Default::default()
    }
}

/// The scene: a floor, a wall at x = 0 that keeps the point, spot and directional lights (on
/// its +x side) off the smooth surfaces (on its −x side), lit there by an area light.
fn scene() -> Scene {
    let mut s = Scene::new();
    let add = |s: &mut Scene, m: Material, c: Vec3, u: Vec3, v: Vec3| {
        let id = s.add_material(m);
        let (p, t) = quad(c, u, v);
        s.add_mesh(&p, &[], &t, id).unwrap();
    };
    add(
        &mut s,
        Material::diffuse(Vec3::new(0.6, 0.6, 0.55)),
        Vec3::ZERO,
        Vec3::X * 3.0,
        Vec3::Y * 3.0,
    );
    // The wall: both faces diffuse.
    add(
        &mut s,
        Material::diffuse(Vec3::new(0.5, 0.3, 0.3)),
        Vec3::new(0.0, 0.5, 1.5),
        Vec3::Y * 2.5,
        Vec3::Z * 1.5,
    );
    // −x side: smooth and rough plastic, smooth and rough thin glass, all standing.
    let stand = |y: f32| (Vec3::new(-1.4, y, 0.35), Vec3::Y * 0.3, Vec3::Z * 0.3);
    let (c, u, v) = stand(-1.2);
    add(&mut s, dielectric(Vec3::new(0.2, 0.4, 0.8), 0.0), c, u, v);
    let (c, u, v) = stand(-0.5);
    add(&mut s, dielectric(Vec3::new(0.8, 0.3, 0.2), 0.5), c, u, v);
    let (c, u, v) = stand(0.2);
    add(&mut s, thin_glass(0.0), c, u, v);
    let (c, u, v) = stand(0.9);
    add(&mut s, thin_glass(0.4), c, u, v);
    // +x side: a rough metal plate lying on the floor's +x side, tilted.
    add(
        &mut s,
        Material {
            base_color: Vec3::new(0.9, 0.7, 0.4),
            metallic: 1.0,
            roughness: 0.4,
            ..Default::default()
        },
        Vec3::new(1.3, -0.6, 0.3),
        Vec3::new(0.0, 0.4, 0.0),
        Vec3::new(0.25, 0.0, 0.25),
    );
    // The area light over the −x side, facing down (quad(c, Y, X) faces −Z).
    add(
        &mut s,
        Material::emissive(Vec3::ZERO, Vec3::new(6.0, 5.0, 4.0)),
        Vec3::new(-1.2, 0.0, 1.6),
        Vec3::Y * 0.4,
        Vec3::X * 0.3,
    );
    s.add_light(PunctualLight::Point {
        position: Vec3::new(1.0, 0.8, 0.8),
        intensity: Vec3::new(1.5, 1.2, 1.0),
    });
    s.add_light(PunctualLight::Spot {
        position: Vec3::new(1.6, -1.0, 1.5),
        direction: Vec3::new(-0.2, 0.3, -1.0).normalize(),
        intensity: Vec3::new(2.0, 1.0, 3.0),
        inner_cone: 0.3,
        outer_cone: 0.6,
    });
    // Travels towards −x, down at 50°: the wall (3 high) shadows the smooth surfaces.
    s.add_light(PunctualLight::Directional {
        direction: Vec3::new(-0.64, 0.0, -0.77).normalize(),
        irradiance: Vec3::new(0.5, 0.6, 0.7),
    });
    s.camera = Camera::look_at(
        Vec3::new(0.3, -4.0, 2.6),
        Vec3::new(-0.2, 0.0, 0.4),
        Vec3::Z,
        0.75,
    );
    s
}

// ---- The glTF BRDF in f64 ----

fn schlick(f0: DVec3, f90: f64, c: f64) -> DVec3 {
    let m = (1.0 - c).clamp(0.0, 1.0);
    f0 + (DVec3::splat(f90) - f0) * m.powi(5)
}

/// Unpolarised Fresnel reflectance of a dielectric, cos_i on the incident side, eta = η_t/η_i.
fn fresnel(cos_i: f64, eta: f64) -> f64 {
    let c = cos_i.clamp(0.0, 1.0);
    let sin2_t = (1.0 - c * c) / (eta * eta);
    if sin2_t >= 1.0 {
        return 1.0;
    }
    let cos_t = (1.0 - sin2_t).sqrt();
    let rp = (eta * c - cos_t) / (eta * c + cos_t);
    let rs = (c - eta * cos_t) / (c + eta * cos_t);
    0.5 * (rp * rp + rs * rs)
}

/// A thin-walled slab's reflectance: two interfaces, incoherent inter-reflection.
fn thin_reflectance(m: &Material, cos: f64) -> f64 {
    let r = fresnel(cos, f64::from(m.ior));
    2.0 * r / (1.0 + r)
}

fn ggx_d(cos_h: f64, alpha: f64) -> f64 {
    let a2 = alpha * alpha;
    let t = cos_h * cos_h * (a2 - 1.0) + 1.0;
    a2 / (PI * t * t)
}

fn smith_g1(cos: f64, alpha: f64) -> f64 {
    let a2 = alpha * alpha;
    2.0 * cos / (cos + (a2 + (1.0 - a2) * cos * cos).sqrt())
}

struct Lobes {
    metal: f64,
    opaque: f64,
    glass: f64,
    alpha: f64,
    smooth: bool,
    f0: DVec3,
    f90: f64,
}

fn lobes(m: &Material) -> Lobes {
    let metallic = f64::from(m.metallic);
    let t = f64::from(m.transmission);
    let alpha = f64::from(m.roughness).powi(2);
    let r = (f64::from(m.ior) - 1.0) / (f64::from(m.ior) + 1.0);
    let sf = f64::from(m.specular_factor);
    Lobes {
        metal: metallic,
        opaque: (1.0 - metallic) * (1.0 - t),
        glass: (1.0 - metallic) * t,
        alpha,
        smooth: alpha < 1e-3,
        f0: (DVec3::splat(r * r) * m.specular_color.as_dvec3()).min(DVec3::ONE) * sf,
        f90: sf,
    }
}

/// The non-delta part of the BRDF (no cosine), n the geometric normal, wo and wi unit,
/// reflection on wo's side only (no non-delta lobe transmits).
fn brdf(m: &Material, n: DVec3, wo: DVec3, wi: DVec3) -> DVec3 {
    let l = lobes(m);
    let nf = if n.dot(wo) >= 0.0 { n } else { -n };
    let (co, ci) = (nf.dot(wo), nf.dot(wi));
    if co < 1e-6 || ci <= 0.0 {
        return DVec3::ZERO;
    }
    let h = (wo + wi).normalize();
    let vh = wo.dot(h).clamp(0.0, 1.0);
    let base = m.base_color.as_dvec3();
    let mut f = DVec3::ZERO;
    if !l.smooth {
        let s = ggx_d(nf.dot(h), l.alpha) * smith_g1(co, l.alpha) * smith_g1(ci, l.alpha)
            / (4.0 * co * ci);
        f += l.metal * schlick(base, 1.0, vh) * s;
        if l.f90 > 0.0 {
            f += l.opaque * schlick(l.f0, l.f90, vh) * s;
        }
        let fr = thin_reflectance(m, co).min(thin_reflectance(m, ci));
        f += DVec3::splat(l.glass * fr * s);
    }
    let fd = schlick(l.f0, l.f90, vh).max_element();
    f + l.opaque * (1.0 - fd) * base / PI
}

fn has_non_delta(l: &Lobes) -> bool {
    l.opaque > 0.0 || (!l.smooth && (l.metal > 0.0 || l.glass > 0.0))
}

// ---- The tracer ----

struct Tracer {
    scene: Scene,
    /// Per triangle: its geometric normal (counter-clockwise front) and the area light's
    /// index if it emits.
    normals: Vec<DVec3>,
}

impl Tracer {
    fn closest(&self, o: DVec3, d: DVec3, tmax: f64) -> Option<(f64, usize)> {
        let mut best: Option<(f64, usize)> = None;
        for t in 0..self.scene.triangles.len() {
            if let Some((th, _)) = intersect_f64(o, d, self.scene.triangle_positions(t))
                && th > 1e-7
                && th < tmax
                && best.is_none_or(|b| th < b.0)
            {
                best = Some((th, t));
            }
        }
        best
    }

    fn visible(&self, p: DVec3, q: DVec3) -> bool {
        let d = q - p;
        let dist = d.length();
        self.closest(p, d / dist, dist * (1.0 - 1e-6)).is_none()
    }

    /// Light sampling at p (normal n, direction back wo) of every light: the sum of their
    /// direct contributions f · Li · cos / pdf.
    fn direct(&self, m: &Material, p: DVec3, n: DVec3, wo: DVec3, rng: &mut Pcg) -> DVec3 {
        let nf = if n.dot(wo) >= 0.0 { n } else { -n };
        let o = p + nf * 1e-6;
        let mut sum = DVec3::ZERO;
        for light in &self.scene.lights {
            let (wi, dist, li) = match *light {
                PunctualLight::Point {
                    position,
                    intensity,
                } => {
                    let d = position.as_dvec3() - p;
                    let r = d.length();
                    (d / r, r, intensity.as_dvec3() / (r * r))
                }
                PunctualLight::Spot {
                    position,
                    direction,
                    intensity,
                    inner_cone,
                    outer_cone,
                } => {
                    let d = position.as_dvec3() - p;
                    let r = d.length();
                    let cos = -(d / r).dot(direction.as_dvec3());
                    let (ci, co) = (f64::from(inner_cone.cos()), f64::from(outer_cone.cos()));
                    let t = ((cos - co) / (ci - co)).clamp(0.0, 1.0);
                    (d / r, r, intensity.as_dvec3() * (t * t / (r * r)))
                }
                PunctualLight::Directional {
                    direction,
                    irradiance,
                } => (-direction.as_dvec3(), 1e6, irradiance.as_dvec3()),
            };
            if nf.dot(wi) <= 0.0 || !self.visible(o, o + wi * dist) {
                continue;
            }
            sum += brdf(m, n, wo, wi) * li * nf.dot(wi);
        }
        // The area lights: a uniform point on each emissive triangle.
        for t in 0..self.scene.triangles.len() {
            let lm = &self.scene.materials[self.scene.triangle_materials[t] as usize];
            let le = lm.emission().as_dvec3();
            if le.max_element() <= 0.0 {
                continue;
            }
            let [a, b, c] = self.scene.triangle_positions(t).map(|v| v.as_dvec3());
            let area = 0.5 * (b - a).cross(c - a).length();
            let (mut u, mut v) = (f64::from(rng.f32()), f64::from(rng.f32()));
            if u + v > 1.0 {
                (u, v) = (1.0 - u, 1.0 - v);
            }
            let q = a + (b - a) * u + (c - a) * v;
            let d = q - p;
            let r2 = d.length_squared();
            let wi = d / r2.sqrt();
            let cos_l = -self.normals[t].dot(wi);
            if cos_l <= 0.0 || nf.dot(wi) <= 0.0 || !self.visible(o, q) {
                continue;
            }
            sum += brdf(m, n, wo, wi) * le * (nf.dot(wi) * cos_l * area / r2);
        }
        sum
    }

    /// One path's estimate from the camera ray (o, d).
    fn radiance(&self, mut o: DVec3, mut d: DVec3, rng: &mut Pcg) -> DVec3 {
        let mut beta = DVec3::ONE;
        let mut sum = DVec3::ZERO;
        let mut count_emission = true;
        for edges in 1..=MAX_DEPTH {
            let Some((th, t)) = self.closest(o, d, f64::INFINITY) else {
                break;
            };
            let p = o + d * th;
            let n = self.normals[t];
            let wo = -d;
            let m = &self.scene.materials[self.scene.triangle_materials[t] as usize];
            if count_emission && n.dot(wo) > 0.0 {
                sum += beta * m.emission().as_dvec3();
            }
            let l = lobes(m);
            let nf = if n.dot(wo) >= 0.0 { n } else { -n };
            let co = nf.dot(wo);
            if co < 1e-6 {
                break;
            }
            if has_non_delta(&l) && edges < MAX_DEPTH {
                sum += beta * self.direct(m, p, n, wo, rng);
            }
            if edges == MAX_DEPTH {
                break;
            }
            // One event, uniformly among those the material has.
            let reflect =
                l.smooth && (l.metal > 0.0 || l.f90 > 0.0 && l.opaque > 0.0 || l.glass > 0.0);
            let transmit = l.glass > 0.0;
            let events: Vec<u8> = [(reflect, 0u8), (transmit, 1), (has_non_delta(&l), 2)]
                .into_iter()
                .filter(|e| e.0)
                .map(|e| e.1)
                .collect();
            let k = events.len() as f64;
            let pick = events[((f64::from(rng.f32()) * k) as usize).min(events.len() - 1)];
            let base = m.base_color.as_dvec3();
            let r_glass = thin_reflectance(m, co);
            match pick {
                0 => {
                    let f = l.metal * schlick(base, 1.0, co)
                        + l.opaque * schlick(l.f0, l.f90, co)
                        + DVec3::splat(l.glass * r_glass);
                    beta *= f * k;
                    d = 2.0 * co * nf - wo;
                    o = p + nf * 1e-6;
                    count_emission = true;
                }
                1 => {
                    // Thin-walled: straight through, no 1/η² (two interfaces).
                    beta *= l.glass * (1.0 - r_glass) * base * k;
                    d = -wo;
                    o = p - nf * 1e-6;
                    count_emission = true;
                }
                _ => {
                    let (u1, u2) = (f64::from(rng.f32()), f64::from(rng.f32()));
                    let r = u1.sqrt();
                    let phi = std::f64::consts::TAU * u2;
                    let (t1, t2) = nf.any_orthonormal_pair();
                    let wi = (t1 * (r * phi.cos())
                        + t2 * (r * phi.sin())
                        + nf * (1.0 - u1).max(0.0).sqrt())
                    .normalize();
                    let cos = nf.dot(wi);
                    if cos <= 0.0 {
                        break;
                    }
                    // f cos / (cos / π) times the event's 1/k.
                    beta *= brdf(m, n, wo, wi) * PI * k;
                    d = wi;
                    o = p + nf * 1e-6;
                    count_emission = false;
                }
            }
            if beta.max_element() <= 0.0 {
                break;
            }
        }
        sum
    }
}

/// The camera ray through image point (fx, fy) of glTF's pinhole.
fn camera_ray(cam: &Camera, fx: f64, fy: f64) -> (DVec3, DVec3) {
    let tan = (f64::from(cam.yfov) * 0.5).tan();
    let aspect = f64::from(W) / f64::from(H);
    let ndc = (2.0 * fx / f64::from(W) - 1.0, 1.0 - 2.0 * fy / f64::from(H));
    let d = glam::DVec4::new(ndc.0 * tan * aspect, ndc.1 * tan, -1.0, 0.0);
    let d = (cam.world_from_camera.as_dmat4() * d).xyz().normalize();
    (cam.position().as_dvec3(), d)
}

/// Per pixel: the CPU estimate's mean and the variance of that mean, over `spp` samples.
fn cpu_reference(tracer: &Tracer, spp: u32) -> (Vec<[f64; 3]>, Vec<[f64; 3]>) {
    let cam = tracer.scene.camera;
    let per_pixel: Vec<([f64; 3], [f64; 3])> = (0..W * H)
        .into_par_iter()
        .map(|i| {
            let mut rng = Pcg::new(u64::from(i) * 7_919 + 5);
            let (x, y) = (i % W, i / W);
            let (mut s, mut q) = ([0.0f64; 3], [0.0f64; 3]);
            for _ in 0..spp {
                let fx = f64::from(x) + f64::from(rng.f32());
                let fy = f64::from(y) + f64::from(rng.f32());
                let (o, d) = camera_ray(&cam, fx, fy);
                let l = tracer.radiance(o, d, &mut rng);
                for c in 0..3 {
                    s[c] += l[c];
                    q[c] += l[c] * l[c];
                }
            }
            let n = f64::from(spp);
            let mean = s.map(|v| v / n);
            let var = [0, 1, 2].map(|c| ((q[c] / n - mean[c] * mean[c]) / (n - 1.0)).max(0.0));
            (mean, var)
        })
        .collect();
    per_pixel.into_iter().unzip()
}

/// Pixels whose primary rays (4×4 per pixel) meet a smooth (delta) surface, and their
/// neighbours.
fn sees_smooth(tracer: &Tracer) -> Vec<bool> {
    let cam = tracer.scene.camera;
    let seen: Vec<bool> = (0..W * H)
        .map(|i| {
            (0..16).any(|s| {
                let fx = f64::from(i % W) + (f64::from(s % 4) + 0.5) / 4.0;
                let fy = f64::from(i / W) + (f64::from(s / 4) + 0.5) / 4.0;
                let (o, d) = camera_ray(&cam, fx, fy);
                tracer.closest(o, d, f64::INFINITY).is_some_and(|(_, t)| {
                    let m = &tracer.scene.materials[tracer.scene.triangle_materials[t] as usize];
                    let l = lobes(m);
                    l.smooth && (l.opaque > 0.0 || l.glass > 0.0 || l.metal > 0.0) || l.glass > 0.0
                })
            })
        })
        .collect();
    (0..seen.len())
        .map(|i| veach_tests::any_neighbour(W, H, i, |j| seen[j]))
        .collect()
}

#[test]
fn every_method_agrees_with_an_independent_cpu_path_tracer_on_every_material_and_light() {
    let scene = scene();
    let normals = (0..scene.triangles.len())
        .map(|t| {
            let [a, b, c] = scene.triangle_positions(t).map(|v| v.as_dvec3());
            (b - a).cross(c - a).normalize()
        })
        .collect();
    let tracer = Tracer {
        scene: scene.clone(),
        normals,
    };
    let (cm, cv) = cpu_reference(&tracer, 4096);
    let smooth = sees_smooth(&tracer);
    if std::env::var("VEACH_SAVE_IMAGES").is_ok() {
        let z = vec![0.0; cm.len()];
        eprintln!(
            "{}",
            veach_tests::save_failure("cpu reference", (W, H), &cm, &cm, &z)
        );
    }
    let r = Renderer::new(gpu(), &scene).unwrap();
    for (k, method) in [Method::Pt, Method::Bpt, Method::Lt, Method::Vpl]
        .into_iter()
        .enumerate()
    {
        let cfg = RenderConfig {
            method,
            width: W,
            height: H,
            spp: if method == Method::Lt { 256 } else { 32 },
            max_depth: MAX_DEPTH,
            vpl: VplOptions {
                count: 128,
                ..Default::default()
            },
            ..Default::default()
        };
        let (gm, gv) = batched_from(&r, &cfg, 16, 40_000 + 100 * k as u32);
        let skip_smooth = matches!(method, Method::Lt | Method::Vpl);
        let (mut tests, mut outliers, mut worst) = (0, 0, 0.0f64);
        let (mut sum_d, mut sum_var) = ([0.0; 3], [0.0; 3]);
        let mut zs = vec![0.0; gm.len()];
        for i in 0..gm.len() {
            if skip_smooth && smooth[i] {
                continue;
            }
            for c in 0..3 {
                let d = gm[i][c] - cm[i][c];
                let var = gv[i][c] + cv[i][c];
                let z = d.abs() / (var.sqrt() + 1e-6);
                zs[i] = f64::max(zs[i], z);
                sum_d[c] += d;
                sum_var[c] += var;
                tests += 1;
                worst = worst.max(z);
                if z > 3.89 {
                    outliers += 1;
                }
            }
        }
        let z_mean = [0, 1, 2].map(|c| sum_d[c] / sum_var[c].sqrt());
        let name = format!("{method} vs the CPU path tracer");
        eprintln!(
            "{name}: {outliers} of {tests} pixel-channels beyond 3.89σ, worst {worst:.2}σ, image-mean z {z_mean:.2?}"
        );
        let fails = outliers * 100 > tests || worst > 8.0 || z_mean.iter().any(|z| z.abs() > 4.0);
        let saved = if fails {
            veach_tests::save_failure(&name, (W, H), &gm, &cm, &zs)
        } else {
            String::new()
        };
        assert!(!fails, "{name} disagrees {saved}");
    }
}
