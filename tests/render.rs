//! End-to-end renders on lavapipe with answers known in closed form or from an independent
//! estimator: the furnace, a diffuse plane under a point light, the Cornell box against a CPU
//! path tracer, determinism and one-sided emission.

use glam::{Vec3, Vec4Swizzles};
use rayon::prelude::*;
use veach::scene::procedural::quad;

use veach::{Camera, Material, PunctualLight, RenderConfig, Renderer, Scene};
use veach_tests::{Pcg, gpu, intersect_f64};

fn render(scene: &Scene, cfg: &RenderConfig) -> veach::RenderOutput {
    let r = Renderer::new(gpu(), scene).unwrap();
    let out = r.render(cfg).unwrap();
    assert_eq!(out.stats.nan_samples_discarded, 0);
    assert_eq!(out.film.mean.non_finite_pixels(), 0);
    out
}

/// Mean over pixels of one channel, and its standard error from the per-pixel variances of
/// the mean (pixels are independent).
fn mean_and_se(out: &veach::RenderOutput, c: usize) -> (f64, f64) {
    let n = out.film.mean.pixels.len() as f64;
    let m: f64 = out
        .film
        .mean
        .pixels
        .iter()
        .map(|p| f64::from(p[c]))
        .sum::<f64>()
        / n;
    let v: f64 = out
        .film
        .variance
        .pixels
        .iter()
        .map(|p| f64::from(p[c]))
        .sum::<f64>();
    (m, v.sqrt() / n)
}

#[test]
fn furnace_mean_equals_the_geometric_series_for_each_max_depth() {
    let albedo = Vec3::new(0.5, 0.8, 0.2);
    let le = Vec3::new(1.0, 0.5, 2.0);
    let scene = veach_tests::furnace(albedo, le);
    for max_depth in [1u32, 2, 3, 5, 8] {
        let cfg = RenderConfig {
            width: 32,
            height: 32,
            spp: 16,
            max_depth,
            seed: 7,
            ..Default::default()
        };
        let out = render(&scene, &cfg);
        for c in 0..3 {
            let rho = f64::from(albedo[c]);
            let expected =
                f64::from(le[c]) * (0..max_depth).map(|j| rho.powi(j as i32)).sum::<f64>();
            let (m, se) = mean_and_se(&out, c);
            // 3 standard errors, plus a float floor where the estimate has (nearly) no variance.
            let tol = 3.0 * se + 1e-4 * expected;
            assert!(
                (m - expected).abs() <= tol,
                "max depth {max_depth} channel {c}: mean {m} expected {expected} (tolerance {tol}, SE {se})"
            );
        }
    }
}

/// Russian roulette divides out the 1/η² by which each refraction scales a camera subpath's
/// radiance. The camera sits inside three nested shells of clear glass (ior 1.5, six
/// interfaces) under a sky of radiance 1, so the glass loses nothing and every pixel is 1; a
/// path's throughput is 1/η² = 0.44 inside a shell and 1 between shells. Roulette starts at
/// the fourth vertex (the second shell's outer face), so it decides at the third shell's entry,
/// where a throughput of 0.44 would end 56 % of the paths that carry all they will leave
/// with. With η² divided out each decision keeps 0.95: 0.19 kills per path (three decisions
/// on the way out, more after Fresnel reflections), against 0.60 without (measured on
/// lavapipe). 16 × 16 pixels at 16 spp are 4096 paths, a standard error of 0.006 on the kill
/// rate: the bounds 0.08 and 0.25 are 9σ and more from both. The mean is 1 within 5 standard
/// errors. The max depth is 64 because a path reflected back inwards crosses every interface
/// again: at a max depth of 16 the mean was 0.95, at 32 and 64 1.00.
#[test]
fn russian_roulette_keeps_paths_through_glass_as_often_as_outside_it() {
    use veach::scene::procedural::uv_sphere;
    let mut scene = Scene::new();
    let glass = scene.add_material(veach_tests::clear_glass());
    for (inner, outer) in [(1.0, 1.2), (1.5, 1.7), (2.0, 2.2)] {
        // The outer face's normals point out of the glass, away from the centre; the inner
        // face's (its winding reversed) towards the centre, also out of the glass.
        let (p, n, t) = uv_sphere(Vec3::ZERO, outer, 16, 32);
        scene.add_mesh(&p, &n, &t, glass).unwrap();
        let (p, n, t) = uv_sphere(Vec3::ZERO, inner, 16, 32);
        let n: Vec<Vec3> = n.iter().map(|v| -*v).collect();
        let t: Vec<[u32; 3]> = t.iter().map(|t| [t[0], t[2], t[1]]).collect();
        scene.add_mesh(&p, &n, &t, glass).unwrap();
    }
    scene.environment = Some(veach::Environment::constant(Vec3::ONE));
    scene.camera = Camera::look_at(Vec3::ZERO, Vec3::new(0.3, 0.2, -1.0), Vec3::Y, 1.0);
    let cfg = RenderConfig {
        width: 16,
        height: 16,
        max_depth: 64,
        spp: 16,
        seed: 3,
        // The standard errors below come from the variance AOV, which independent passes make
        // an unbiased estimate.
        sampler: veach::Sampler::Independent,
        ..Default::default()
    };
    let out = render(&scene, &cfg);
    let paths = out.stats.paths as f64;
    let kills = out.stats.russian_roulette_kills as f64 / paths;
    assert!(
        (0.08..0.25).contains(&kills),
        "{kills} Russian roulette kills per path over {paths} paths"
    );
    for c in 0..3 {
        let (m, se) = mean_and_se(&out, c);
        assert!(
            (m - 1.0).abs() <= 5.0 * se + 1e-4,
            "channel {c}: mean {m}, expected 1 (standard error {se})"
        );
    }
}

/// A diffuse plane z = 0 (albedo ρ) lit by a point light of intensity I at height h: the
/// radiance at x is ρ/π · I h / r³ with r the distance to the light. The reference averages
/// the camera's pixel footprint on the CPU (16×16 stratified subpixel samples); the only
/// variance on the GPU comes from the pixel jitter.
#[test]
fn diffuse_plane_under_a_point_light_matches_closed_form_irradiance() {
    let rho = 0.6f32;
    let intensity = Vec3::new(2.0, 1.0, 0.5);
    let light = Vec3::new(0.3, -0.2, 1.0);
    let mut scene = Scene::new();
    let m = scene.add_material(Material::diffuse(Vec3::splat(rho)));
    let (p, t) = quad(Vec3::ZERO, Vec3::X * 10.0, Vec3::Y * 10.0);
    scene.add_mesh(&p, &[], &t, m).unwrap();
    scene.add_light(PunctualLight::Point {
        position: light,
        intensity,
    });
    scene.camera = Camera::look_at(Vec3::new(0.0, -1.5, 2.5), Vec3::ZERO, Vec3::Z, 0.9);
    let (w, h) = (24u32, 24u32);
    let cfg = RenderConfig {
        width: w,
        height: h,
        spp: 32,
        max_depth: 2,
        seed: 1,
        ..Default::default()
    };
    let out = render(&scene, &cfg);
    let cam = scene.camera;
    let tan = (cam.yfov * 0.5).tan();
    let eye = cam.position();
    let mut worst = 0.0f64;
    for y in 0..h {
        for x in 0..w {
            let mut acc = Vec3::ZERO;
            let k = 16;
            for sy in 0..k {
                for sx in 0..k {
                    let fx = x as f32 + (sx as f32 + 0.5) / k as f32;
                    let fy = y as f32 + (sy as f32 + 0.5) / k as f32;
                    let ndc = (2.0 * fx / w as f32 - 1.0, 1.0 - 2.0 * fy / h as f32);
                    let d_cam = glam::Vec4::new(ndc.0 * tan, ndc.1 * tan, -1.0, 0.0);
                    let d = (cam.world_from_camera * d_cam).xyz().normalize();
                    let t = -eye.z / d.z;
                    let q = eye + d * t;
                    if t > 0.0 && q.x.abs() < 10.0 && q.y.abs() < 10.0 {
                        let r = light - q;
                        let r2 = r.length_squared();
                        acc +=
                            intensity * (rho / std::f32::consts::PI) * (light.z / (r2 * r2.sqrt()));
                    }
                }
            }
            let reference = acc / (k * k) as f32;
            let got = out.film.mean.get(x, y);
            let var = out.film.variance.get(x, y);
            for c in 0..3 {
                let err = (f64::from(got[c]) - f64::from(reference[c])).abs();
                let tol = 4.0 * f64::from(var[c]).sqrt() + 2e-3 * f64::from(reference[c]) + 1e-6;
                worst = worst.max(err / tol);
                assert!(
                    err <= tol,
                    "pixel ({x},{y}) channel {c}: {} vs closed form {} (tolerance {tol})",
                    got[c],
                    reference[c]
                );
            }
        }
    }
    eprintln!("worst error / tolerance: {worst:.3}");
}

/// A CPU path tracer written independently of the GPU code: Lambertian BSDF sampling only,
/// emission found by hitting emitters (no light sampling, no MIS), brute-force intersection
/// in f64. Returns per-pixel means over `spp` samples.
fn cpu_path_trace(scene: &Scene, w: u32, h: u32, spp: u32, max_depth: u32) -> Vec<[f64; 3]> {
    let cam = scene.camera;
    let tan = f64::from((cam.yfov * 0.5).tan());
    let eye = cam.position().as_dvec3();
    let m = cam.world_from_camera.as_dmat4();
    (0..w * h)
        .into_par_iter()
        .map(|pixel| {
            let mut rng = Pcg::new(u64::from(pixel) * 7919 + 17);
            let (x, y) = (pixel % w, pixel / w);
            let mut sum = [0.0f64; 3];
            for _ in 0..spp {
                let fx = f64::from(x) + f64::from(rng.f32());
                let fy = f64::from(y) + f64::from(rng.f32());
                let ndc = (2.0 * fx / f64::from(w) - 1.0, 1.0 - 2.0 * fy / f64::from(h));
                let aspect = f64::from(w) / f64::from(h);
                let dc = glam::DVec4::new(ndc.0 * tan * aspect, ndc.1 * tan, -1.0, 0.0);
                let mut d = (m * dc).truncate().normalize();
                let mut o = eye;
                let mut beta = glam::DVec3::ONE;
                for _edge in 0..max_depth {
                    let mut best: Option<(f64, usize)> = None;
                    for t in 0..scene.triangles.len() {
                        if let Some((th, _)) = intersect_f64(o, d, scene.triangle_positions(t))
                            && th > 1e-7
                            && best.is_none_or(|b| th < b.0)
                        {
                            best = Some((th, t));
                        }
                    }
                    let Some((th, t)) = best else { break };
                    let [a, b, c] = scene.triangle_positions(t).map(|v| v.as_dvec3());
                    let mut n = (b - a).cross(c - a).normalize();
                    let mat = &scene.materials[scene.triangle_materials[t] as usize];
                    if n.dot(d) < 0.0 {
                        let le = mat.emission().as_dvec3();
                        for k in 0..3 {
                            sum[k] += beta[k] * le[k];
                        }
                    } else {
                        n = -n;
                    }
                    // Cosine-weighted reflection: the path weight is multiplied by the albedo.
                    let p = o + d * th;
                    let (u1, u2) = (f64::from(rng.f32()), f64::from(rng.f32()));
                    let r = u1.sqrt();
                    let phi = std::f64::consts::TAU * u2;
                    let (t1, t2) = n.any_orthonormal_pair();
                    d = (t1 * (r * phi.cos())
                        + t2 * (r * phi.sin())
                        + n * (1.0 - u1).max(0.0).sqrt())
                    .normalize();
                    o = p + n * 1e-6;
                    beta *= mat.base_color.as_dvec3();
                }
            }
            sum.map(|v| v / f64::from(spp))
        })
        .collect()
}

/// The Cornell box by the GPU path tracer (NEE + MIS) against the CPU path tracer above (BSDF
/// sampling only): the mean over each 8×8 block of pixels agrees within 4 combined standard
/// errors (16 blocks × 3 channels = 48 comparisons; at 4σ a false alarm has probability
/// ~3e-3 in all). Standard errors: the GPU's from its variance image, the CPU's from the
/// spread of its per-pixel estimates within the block's pixels' sample means.
#[test]
#[allow(clippy::needless_range_loop)] // channels index three parallel arrays
fn cornell_box_agrees_with_an_independent_cpu_path_tracer() {
    let scene = Scene::from_gltf(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../assets/scenes/cornell-box.gltf"
    ))
    .unwrap();
    let (w, h, max_depth) = (32u32, 32u32, 6u32);
    let cfg = RenderConfig {
        width: w,
        height: h,
        spp: 256,
        max_depth,
        seed: 3,
        ..Default::default()
    };
    let out = render(&scene, &cfg);
    let cpu_spp = 256;
    let cpu = cpu_path_trace(&scene, w, h, cpu_spp, max_depth);
    let mut worst = 0.0f64;
    for by in 0..h / 8 {
        for bx in 0..w / 8 {
            for c in 0..3 {
                let mut g = 0.0;
                let mut gv = 0.0;
                let mut cs = Vec::new();
                for y in by * 8..by * 8 + 8 {
                    for x in bx * 8..bx * 8 + 8 {
                        g += f64::from(out.film.mean.get(x, y)[c]);
                        gv += f64::from(out.film.variance.get(x, y)[c]);
                        cs.push(cpu[(y * w + x) as usize][c]);
                    }
                }
                let n = 64.0;
                let g = g / n;
                let g_se = gv.sqrt() / n;
                let cm = cs.iter().sum::<f64>() / n;
                // The CPU block mean's standard error is bounded by the spread of its
                // pixels' means (which includes real image variation, so it is conservative).
                let c_var = cs.iter().map(|v| (v - cm).powi(2)).sum::<f64>() / (n - 1.0);
                let c_se = (c_var / n).sqrt();
                let z = (g - cm).abs() / (g_se * g_se + c_se * c_se).sqrt().max(1e-9);
                worst = worst.max(z);
                assert!(
                    z <= 4.0 || (g - cm).abs() < 1e-3 * cm.abs().max(1e-3),
                    "block ({bx},{by}) channel {c}: GPU {g:.5} ± {g_se:.5}, CPU {cm:.5} ± {c_se:.5} (z = {z:.2})"
                );
            }
        }
    }
    eprintln!("worst |z| over 48 block means: {worst:.2}");
}

#[test]
fn same_seed_gives_a_bit_identical_image_and_another_seed_does_not() {
    let scene = Scene::from_gltf(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../assets/scenes/cornell-box.gltf"
    ))
    .unwrap();
    let r = Renderer::new(gpu(), &scene).unwrap();
    let cfg = RenderConfig {
        width: 24,
        height: 16,
        spp: 4,
        seed: 42,
        ..Default::default()
    };
    let a = r.render(&cfg).unwrap();
    let b = r.render(&cfg).unwrap();
    assert!(
        a.film.mean.pixels == b.film.mean.pixels,
        "same seed, different images"
    );
    let c = r
        .render(&RenderConfig {
            seed: 43,
            ..cfg.clone()
        })
        .unwrap();
    assert!(
        a.film.mean.pixels != c.film.mean.pixels,
        "different seeds, same image"
    );
    // Splitting the pass into sub-passes (fewer paths in flight) changes nothing either.
    let d = r
        .render(&RenderConfig {
            max_paths_in_flight: Some(100),
            ..cfg
        })
        .unwrap();
    assert!(
        a.film.mean.pixels == d.film.mean.pixels,
        "sub-passes changed the image"
    );
    assert_eq!(d.film.samples, 4);
}

/// A single-sided emitter is black from behind; a double-sided one is not.
#[test]
fn emission_is_one_sided_unless_the_material_is_double_sided() {
    for double_sided in [false, true] {
        let mut scene = Scene::new();
        let m = scene.add_material(Material {
            double_sided,
            ..Material::emissive(Vec3::ZERO, Vec3::ONE)
        });
        // The quad faces +Z; the camera looks at its back from −Z.
        let (p, t) = quad(Vec3::ZERO, Vec3::X, Vec3::Y);
        scene.add_mesh(&p, &[], &t, m).unwrap();
        scene.camera = Camera::look_at(Vec3::new(0.0, 0.0, -3.0), Vec3::ZERO, Vec3::Y, 0.5);
        let out = render(
            &scene,
            &RenderConfig {
                width: 8,
                height: 8,
                spp: 1,
                max_depth: 3,
                ..Default::default()
            },
        );
        let centre = out.film.mean.get(4, 4);
        if double_sided {
            assert!(
                (centre[0] - 1.0).abs() < 1e-5,
                "double-sided back face: {centre:?}"
            );
        } else {
            assert_eq!(centre, [0.0; 3], "single-sided back face must be black");
        }
    }
}

/// A scene without emitters renders black (no panic, no NaN).
#[test]
fn a_scene_without_emitters_renders_black() {
    let mut scene = Scene::new();
    let m = scene.add_material(Material::diffuse(Vec3::ONE));
    let (p, t) = quad(Vec3::ZERO, Vec3::X, Vec3::Y);
    scene.add_mesh(&p, &[], &t, m).unwrap();
    let out = render(
        &scene,
        &RenderConfig {
            width: 8,
            height: 8,
            spp: 2,
            ..Default::default()
        },
    );
    assert!(out.film.mean.pixels.iter().all(|p| *p == [0.0; 3]));
}

#[test]
fn invalid_configurations_are_typed_errors() {
    let scene = veach_tests::furnace(Vec3::splat(0.5), Vec3::ONE);
    let r = Renderer::new(gpu(), &scene).unwrap();
    for cfg in [
        RenderConfig {
            width: 0,
            ..Default::default()
        },
        RenderConfig {
            height: 0,
            ..Default::default()
        },
        RenderConfig {
            max_depth: 0,
            ..Default::default()
        },
        RenderConfig {
            spp: 0,
            ..Default::default()
        },
        RenderConfig {
            method: veach::Method::Vpl,
            vpl: veach::VplOptions {
                count: 0,
                clamp: None,
                ..Default::default()
            },
            ..Default::default()
        },
        RenderConfig {
            method: veach::Method::Vpl,
            vpl: veach::VplOptions {
                count: 64,
                clamp: Some(f32::NAN),
                ..Default::default()
            },
            ..Default::default()
        },
    ] {
        assert!(matches!(
            r.render(&cfg),
            Err(veach::Error::InvalidConfig(_))
        ));
    }
}

/// Cancelling from the progress callback returns promptly with what was rendered.
#[test]
fn cancelling_from_the_progress_callback_returns_what_was_rendered() {
    let scene = veach_tests::furnace(Vec3::splat(0.5), Vec3::ONE);
    let r = Renderer::new(gpu(), &scene).unwrap();
    let cfg = RenderConfig {
        width: 16,
        height: 16,
        spp: 1000,
        ..Default::default()
    };
    let out = r
        .render_with_progress(&cfg, &mut |p| p.passes_done < 3)
        .unwrap();
    assert!(out.stats.cancelled);
    assert_eq!(out.film.samples, 3);
}

#[test]
fn a_time_budget_stops_the_render() {
    let scene = veach_tests::furnace(Vec3::splat(0.5), Vec3::ONE);
    let r = Renderer::new(gpu(), &scene).unwrap();
    let cfg = RenderConfig {
        width: 16,
        height: 16,
        spp: 0,
        time_budget: Some(std::time::Duration::from_millis(300)),
        ..Default::default()
    };
    let out = r.render(&cfg).unwrap();
    assert!(out.film.samples >= 1);
    assert!(out.stats.wall_s < 5.0, "{}", out.stats.wall_s);
    let _ = Pcg::new(0);
}

/// The image can be written into the caller's buffer and texture on the GPU: both equal the
/// CPU read-back of the same film (1e-6 relative: the same f32 arithmetic), for a path traced
/// film and a light-traced (splatted) one; wrong formats, sizes and usages are typed errors.
#[test]
fn resolve_into_a_caller_buffer_and_texture_equals_the_read_back() {
    let scene = Scene::from_gltf(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../assets/scenes/cornell-box.gltf"
    ))
    .unwrap();
    let ctx = gpu();
    let r = Renderer::new(ctx, &scene).unwrap();
    let (w, h) = (32u32, 20u32);
    let close = |a: f32, b: f32| (a - b).abs() <= 1e-6 * b.abs().max(1e-3);
    for method in [veach::Method::Pt, veach::Method::Lt] {
        let mut p = r
            .progressive(&RenderConfig {
                method,
                width: w,
                height: h,
                ..Default::default()
            })
            .unwrap();
        p.run_pass().unwrap();
        p.run_pass().unwrap();
        let cpu = p.read().unwrap().film.mean;
        let buffer = ctx.device.create_buffer(&wgpu::BufferDescriptor {
            label: None,
            size: u64::from(w * h) * 16,
            usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC,
            mapped_at_creation: false,
        });
        p.resolve_to_buffer(&buffer).unwrap();
        let gpu_pixels: Vec<[f32; 4]> = ctx.read_buffer(&buffer).unwrap();
        let texture = ctx.device.create_texture(&wgpu::TextureDescriptor {
            label: None,
            size: wgpu::Extent3d {
                width: w,
                height: h,
                depth_or_array_layers: 1,
            },
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format: wgpu::TextureFormat::Rgba32Float,
            usage: wgpu::TextureUsages::STORAGE_BINDING | wgpu::TextureUsages::COPY_SRC,
            view_formats: &[],
        });
        p.resolve_to_texture(&texture).unwrap();
        let copy = ctx.device.create_buffer(&wgpu::BufferDescriptor {
            label: None,
            size: u64::from(w * h) * 16,
            usage: wgpu::BufferUsages::COPY_DST | wgpu::BufferUsages::COPY_SRC,
            mapped_at_creation: false,
        });
        let mut enc = ctx.device.create_command_encoder(&Default::default());
        enc.copy_texture_to_buffer(
            texture.as_image_copy(),
            wgpu::TexelCopyBufferInfo {
                buffer: &copy,
                layout: wgpu::TexelCopyBufferLayout {
                    offset: 0,
                    bytes_per_row: Some(w * 16),
                    rows_per_image: Some(h),
                },
            },
            texture.size(),
        );
        ctx.queue.submit([enc.finish()]);
        let tex_pixels: Vec<[f32; 4]> = ctx.read_buffer(&copy).unwrap();
        assert!(cpu.mean() > 0.01);
        for i in 0..(w * h) as usize {
            for c in 0..3 {
                let want = cpu.pixels[i][c];
                assert!(close(gpu_pixels[i][c], want), "{method} buffer pixel {i}");
                assert!(close(tex_pixels[i][c], want), "{method} texture pixel {i}");
            }
            assert_eq!(gpu_pixels[i][3], 1.0);
        }
        // Typed errors for what cannot work.
        let small = ctx.device.create_buffer(&wgpu::BufferDescriptor {
            label: None,
            size: 64,
            usage: wgpu::BufferUsages::STORAGE,
            mapped_at_creation: false,
        });
        assert!(matches!(
            p.resolve_to_buffer(&small),
            Err(veach::Error::IncompatibleResource {
                resource: "the output buffer",
                ..
            })
        ));
        let rgba8 = ctx.device.create_texture(&wgpu::TextureDescriptor {
            label: None,
            size: texture.size(),
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format: wgpu::TextureFormat::Rgba8Unorm,
            usage: wgpu::TextureUsages::STORAGE_BINDING,
            view_formats: &[],
        });
        assert!(matches!(
            p.resolve_to_texture(&rgba8),
            Err(veach::Error::IncompatibleResource {
                resource: "the output texture",
                ..
            })
        ));
    }
}

/// A renderer compiles only the kernels of the plans it runs, and a render allocates only the
/// film its method needs: path tracing compiles its 7 kernels (no light kernel, no
/// connections) and keeps no splat or clamp-loss image (the fixed-point sums, 64 bytes per
/// pixel, and squares, 48, and four 256-byte placeholders); bidirectional then adds its light kernels and the
/// connecting camera_shade variant and the pass-end fold of its splats (10 kernels, 5 of them
/// pt's: 5 more), a splat image of 12 bytes per pixel and the pass's camera samples, 16;
/// clamped virtual point lights add their 3 (the gathering camera_shade variant, the gather
/// and its next-chunk kernel), a clamp-loss image and, for their caustic splats, the splat
/// and pass-sample images; AOVs add 64 bytes per pixel to the squares' buffer and a variant of
/// pt's camera_shade compiled with its AOV code (the others are compiled without it), so the
/// counts after it are 13 and 16.
#[test]
fn a_renderer_compiles_and_allocates_only_what_its_methods_use() {
    let scene = veach_tests::cornell();
    let r = Renderer::new(gpu(), &scene).unwrap();
    let (w, h) = (16u32, 8u32);
    let px = u64::from(w * h);
    let cfg = |method| RenderConfig {
        method,
        width: w,
        height: h,
        spp: 1,
        max_depth: 3,
        vpl: veach::VplOptions {
            count: 16,
            clamp: Some(0.5),
            ..Default::default()
        },
        ..Default::default()
    };
    let pt = r.render(&cfg(veach::Method::Pt)).unwrap().stats;
    assert_eq!(pt.pipelines, 7);
    assert_eq!(pt.film_bytes, 112 * px + 4 * 256);
    let aovs = RenderConfig {
        aovs: true,
        ..cfg(veach::Method::Pt)
    };
    let with_aovs = r.render(&aovs).unwrap().stats;
    assert_eq!(with_aovs.film_bytes, 176 * px + 4 * 256);
    assert_eq!(with_aovs.pipelines, 8);
    let bpt = r.render(&cfg(veach::Method::Bpt)).unwrap().stats;
    assert_eq!(bpt.pipelines, 13);
    assert_eq!(bpt.film_bytes, 112 * px + 12 * px + 16 * px + 2 * 256);
    let vpl = r.render(&cfg(veach::Method::Vpl)).unwrap().stats;
    assert_eq!(vpl.pipelines, 16);
    assert_eq!(vpl.film_bytes, 112 * px + 16 * px + 12 * px + 16 * px + 256);
}

/// Every Khronos sample model renders under a constant sky with pt (32 × 32, 4 spp): finite,
/// not black, with no warning. TextureCoordinateTest's four labelled squares come out where
/// its image says, each in its colour (top left yellow, top right orange-red, bottom left
/// blue, bottom right green: a flipped v or u would swap them), and BoxVertexColors' colours
/// vary across it.
#[test]
fn khronos_sample_models_render_under_a_sky() {
    use veach_tests::{KHRONOS_ASSETS, khronos_asset};
    for name in KHRONOS_ASSETS {
        let mut s = Scene::from_gltf(khronos_asset(name)).unwrap();
        s.environment = Some(veach::Environment::constant(Vec3::ONE));
        let size = if *name == "TextureCoordinateTest" {
            64
        } else {
            32
        };
        let out = render(
            &s,
            &RenderConfig {
                width: size,
                height: size,
                spp: 4,
                max_depth: 4,
                ..Default::default()
            },
        );
        let img = &out.film.mean;
        assert_eq!(img.non_finite_pixels(), 0, "{name}");
        assert!(img.mean() > 0.05, "{name}: mean {}", img.mean());
        if *name == "TextureCoordinateTest" {
            // The squares' centres at about a quarter of the image from each side.
            let avg = |cx: u32, cy: u32| {
                let mut a = [0.0f32; 3];
                for y in cy - 3..cy + 3 {
                    for x in cx - 3..cx + 3 {
                        let p = img.get(x, y);
                        for c in 0..3 {
                            a[c] += p[c] / 36.0;
                        }
                    }
                }
                a
            };
            let [r, g, b] = avg(18, 18);
            assert!(
                r > 2.0 * b && g > 2.0 * b,
                "top left is not yellow: {r} {g} {b}"
            );
            let [r, g, b] = avg(46, 18);
            assert!(
                r > 2.0 * g && r > 2.0 * b,
                "top right is not orange-red: {r} {g} {b}"
            );
            let [r, g, b] = avg(18, 46);
            assert!(b > 2.0 * r && b > g, "bottom left is not blue: {r} {g} {b}");
            let [r, g, b] = avg(46, 46);
            assert!(
                g > 2.0 * r && g > 2.0 * b,
                "bottom right is not green: {r} {g} {b}"
            );
        }
        if *name == "BoxVertexColors" {
            // Vertex colours: the red share of the box's pixels varies across the box (a grey
            // box, colours ignored, would keep it at 1/3 everywhere).
            let shares: Vec<f32> = img
                .pixels
                .iter()
                .filter(|p| p[0] + p[1] + p[2] > 0.3)
                .map(|p| p[0] / (p[0] + p[1] + p[2]))
                .collect();
            let lo = shares.iter().copied().fold(1.0f32, f32::min);
            let hi = shares.iter().copied().fold(0.0f32, f32::max);
            assert!(hi - lo > 0.2, "red share from {lo} to {hi}");
        }
    }
}

/// The film's fixed point (film.wgsl) on the GPU against exact integer arithmetic on the
/// host: fixed_from(v) is v rounded (ties to even) to a multiple of 2^-48 after clamping to
/// [0, 2^79], aov_fixed(v) the same in units of 2^-24 after clamping to [0, 2^39], and
/// fixed_add a 128-bit add with its carry out, for 2^16 floats over 2^-60 … 2^80 (with
/// all-ones limbs a quarter of the time, so carries run through every limb) and the edge
/// cases (ties, the clamps). Exactness is what makes the merge of partial films equal one
/// render; a division by 2^96 instead of a product, which WGSL allows 2.5 ULP, or a lost
/// carry fails this.
#[test]
fn film_fixed_point_on_the_gpu_is_exact() {
    #[repr(C)]
    #[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
    struct Params {
        count: u32,
        seed: u32,
        pad: [u32; 2],
        edges: [f32; 16],
    }
    let p = |e: i32| 2f32.powi(e);
    let edges = [
        0.0,
        p(-49),
        3.0 * p(-49),
        5.0 * p(-49),
        1.0,
        p(79),
        p(80),
        p(-24),
        1.5 * p(-48),
        0.5 * p(-24),
        1.5 * p(-24),
        p(39) + p(16),
        123.456,
        1e-30,
        4294967040.0,
        (1u32 << 24) as f32 - 1.0,
    ];
    let n = 1u32 << 16;
    let buffers = veach::gpu::SceneBuffers::new(gpu(), &veach_tests::cornell()).unwrap();
    let params = Params {
        count: n,
        seed: 0x5eed,
        pad: [0; 2],
        edges,
    };
    let out: Vec<[u32; 4]> =
        veach_tests::run_test_kernel("test_film", &buffers, &params, 4 * n as usize, (n / 64, 1));
    let limbs = |l: [u32; 4]| {
        l.iter()
            .rev()
            .fold(0u128, |a, &x| (a << 32) | u128::from(x))
    };
    let mut carries = 0;
    for i in 0..n as usize {
        let [head, x, a, s] = [out[4 * i], out[4 * i + 1], out[4 * i + 2], out[4 * i + 3]];
        let v = f32::from_bits(head[0]);
        assert!(v >= 0.0 && v.is_finite(), "invocation {i}: v = {v}");
        let fixed = (f64::from(v.min(p(79))) * 2f64.powi(48)).round_ties_even() as u128;
        assert_eq!(limbs(x), fixed, "fixed_from({v:e}) (invocation {i})");
        let aov = (f64::from(v.min(p(39))) * 2f64.powi(24)).round_ties_even() as u64;
        let got = (u64::from(head[2]) << 32) | u64::from(head[1]);
        assert_eq!(got, aov, "aov_fixed({v:e}) (invocation {i})");
        let (sum, overflow) = limbs(a).overflowing_add(fixed);
        assert_eq!(limbs(s), sum, "fixed_add (invocation {i})");
        assert_eq!(
            head[3] == 1,
            overflow,
            "fixed_add's carry out (invocation {i})"
        );
        carries += usize::from(
            a[0] == u32::MAX && (limbs(a) & 0xffff_ffff) + (fixed & 0xffff_ffff) > 0xffff_ffff,
        );
    }
    assert!(
        carries > 1000,
        "only {carries} carries out of the lowest limb were tested"
    );
}

/// A diffuse wall (base colour A) fills the image's left half at distance 2; a mirror at
/// distance 1 fills its right half and shows a diffuse wall (base colour B) behind the
/// camera. The albedo and normal AOVs come from the first non-delta vertex: A and +Z on the
/// left, B and −Z (the back wall's normal, facing the reflected ray) on the right, exactly
/// (the fixed-point sums keep them to 2^-24), although both walls' normals face away from the
/// rays; the depth AOV is the first hit's distance
/// (2|d| on the left, the mirror's |d| on the right), the mean over each pixel's 16 jittered
/// rays, against the mean over a 16 × 16 grid in the pixel within 1% (the depth varies by
/// up to 2.4% across a corner pixel, so 16 uniformly jittered rays average to its mean within
/// 0.2% at 1σ; over 512 pixels the largest deviation is about 3.5σ, so 1% is 5σ). Taking
/// the albedo at the first vertex even when it is a mirror, not facing the normal, or adding
/// the AOVs of later vertices too, fails.
#[test]
fn aovs_are_the_first_non_delta_vertex_seen_through_a_mirror() {
    let a = Vec3::new(0.2, 0.5, 0.8);
    let b = Vec3::new(0.9, 0.3, 0.1);
    let mut s = Scene::new();
    let wall = s.add_material(Material::diffuse(a));
    let back = s.add_material(Material::diffuse(b));
    let mirror = s.add_material(Material {
        base_color: Vec3::ONE,
        metallic: 1.0,
        roughness: 0.0,
        ..Material::default()
    });
    for (center, u, v, m) in [
        // The walls are wound to face away from the rays that see them (normals −Z, +Z).
        (
            Vec3::new(-1.5, 0.0, -2.0),
            Vec3::Y * 1.5,
            Vec3::X * 1.5,
            wall,
        ),
        (Vec3::new(1.0, 0.0, -1.0), Vec3::X, Vec3::Y, mirror),
        (
            Vec3::new(0.0, 0.0, 3.0),
            Vec3::X * 10.0,
            Vec3::Y * 10.0,
            back,
        ),
    ] {
        let (p, t) = quad(center, u, v);
        s.add_mesh(&p, &[], &t, m).unwrap();
    }
    s.camera = Camera::look_at(Vec3::ZERO, Vec3::NEG_Z, Vec3::Y, 1.0);
    let (w, h) = (32u32, 16u32);
    let tan = 0.5f64.tan();
    let r = Renderer::new(gpu(), &s).unwrap();
    for method in [veach::Method::Pt, veach::Method::Bpt, veach::Method::Vpl] {
        let cfg = RenderConfig {
            method,
            width: w,
            height: h,
            spp: 16,
            max_depth: 4,
            aovs: true,
            ..Default::default()
        };
        let out = r.render(&cfg).unwrap();
        let aovs = out.film.aovs.as_ref().expect("AOVs were asked for");
        for y in 0..h {
            for x in 0..w {
                let left = x < w / 2;
                let (albedo, normal, dist) = if left {
                    (a, Vec3::Z, 2.0)
                } else {
                    (b, Vec3::NEG_Z, 1.0)
                };
                let at = format!("{method} pixel ({x}, {y})");
                let got = Vec3::from(aovs.albedo.get(x, y));
                assert!(
                    (got - albedo).abs().max_element() < 1e-6,
                    "{at}: albedo {got}"
                );
                let got = Vec3::from(aovs.normal.get(x, y));
                assert!(
                    (got - normal).abs().max_element() < 1e-6,
                    "{at}: normal {got}"
                );
                let mut expect = 0.0;
                for j in 0..16 {
                    for i in 0..16 {
                        let nx =
                            2.0 * (f64::from(x) + (f64::from(i) + 0.5) / 16.0) / f64::from(w) - 1.0;
                        let ny =
                            1.0 - 2.0 * (f64::from(y) + (f64::from(j) + 0.5) / 16.0) / f64::from(h);
                        let aspect = f64::from(w) / f64::from(h);
                        expect +=
                            dist * (1.0 + (nx * tan * aspect).powi(2) + (ny * tan).powi(2)).sqrt();
                    }
                }
                expect /= 256.0;
                let got = f64::from(aovs.depth.get(x, y)[0]);
                assert!(
                    (got / expect - 1.0).abs() < 1e-2,
                    "{at}: depth {got}, expected {expect}"
                );
                assert_eq!(out.film.pixel_samples[(y * w + x) as usize], 16, "{at}");
            }
        }
    }
    let lt = RenderConfig {
        method: veach::Method::Lt,
        aovs: true,
        ..Default::default()
    };
    assert!(
        matches!(r.render(&lt), Err(veach::Error::InvalidConfig(m)) if m.contains("light tracing"))
    );
}

/// With independent samples, the variance AOV (the variance of each pixel's mean, from the film's sums of squares of
/// per-pass estimates) against the spread of the means of 128 independent renders (seeds) of
/// the Cornell box at 8 spp and path length ≤ 3 (direct light and one bounce: lighter tails
/// than longer paths), for pt and for bpt, whose per-pass estimate includes everything its
/// light subpaths splat onto the pixel: summed over all 16 × 16 pixels and their channels, the
/// variance across renders over the mean predicted variance is 1 within 4 standard errors,
/// the standard error of this ratio estimator from the pixels' spread (a pixel's channels
/// summed: they share paths; about 4%, shrinking slowly with more renders: the pixels'
/// variances are heavy-tailed), which must be below 8% so the test keeps its power; and pixel
/// by pixel, every pixel has a predicted variance and the median of the per-pixel ratios is 1
/// within 0.08 (measured 0.999 for pt, 0.987 for bpt; its standard error over 256 pixels of
/// 127 degrees of freedom is about 0.01, more with the heavy tails). The aggregate alone is dominated by the pixels on the
/// light's edges (the camera ray's jitter, shared by both methods), so leaving bpt's splats
/// out of its squares passes it (1.002) but leaves 252 of 256 pixels with no predicted
/// variance. A variance of the samples rather than of the mean (the ratio would be 1/8), or of
/// the sums (1/64), fails too, and so does leaving out Bessel's correction (a median of 8/7).
#[test]
fn the_variance_aov_matches_the_spread_of_independent_renders() {
    let r = Renderer::new(gpu(), &veach_tests::cornell()).unwrap();
    let (k, n) = (128usize, 16 * 16);
    for method in [veach::Method::Pt, veach::Method::Bpt] {
        // means[seed][pixel]: each render's pixel means.
        let mut means: Vec<Vec<[f64; 3]>> = Vec::new();
        let mut predicted = vec![0f64; n];
        for seed in 0..k as u32 {
            let out = r
                .render(&RenderConfig {
                    method,
                    width: 16,
                    height: 16,
                    spp: 8,
                    max_depth: 3,
                    seed,
                    sampler: veach::Sampler::Independent,
                    ..Default::default()
                })
                .unwrap();
            for (p, v) in predicted.iter_mut().zip(&out.film.variance.pixels) {
                *p += v.iter().map(|&x| f64::from(x)).sum::<f64>() / k as f64;
            }
            means.push(
                out.film
                    .mean
                    .pixels
                    .iter()
                    .map(|m| m.map(f64::from))
                    .collect(),
            );
        }
        let across: Vec<f64> = (0..n)
            .map(|i| {
                (0..3)
                    .map(|c| {
                        let mu = means.iter().map(|m| m[i][c]).sum::<f64>() / k as f64;
                        means.iter().map(|m| (m[i][c] - mu).powi(2)).sum::<f64>() / (k - 1) as f64
                    })
                    .sum::<f64>()
            })
            .collect();
        let (sa, sp) = (across.iter().sum::<f64>(), predicted.iter().sum::<f64>());
        let ratio = sa / sp;
        let se = (across
            .iter()
            .zip(&predicted)
            .map(|(a, p)| (a - ratio * p).powi(2))
            .sum::<f64>())
        .sqrt()
            / sp;
        let mut per_pixel: Vec<f64> = across
            .iter()
            .zip(&predicted)
            .filter(|(_, p)| **p > 0.0)
            .map(|(a, p)| a / p)
            .collect();
        per_pixel.sort_by(f64::total_cmp);
        let median = per_pixel
            .get(per_pixel.len() / 2)
            .copied()
            .unwrap_or(f64::NAN);
        let says = format!(
            "{method}: variance across renders / variance AOV = {ratio:.3} (standard error {se:.3}), per-pixel median {median:.3} over {} pixels, {} of {n} with no predicted variance",
            per_pixel.len(),
            n - per_pixel.len()
        );
        eprintln!("{says}");
        assert!(
            se < 0.08,
            "{says}: the standard error is too large to test it"
        );
        assert!((ratio - 1.0).abs() < 4.0 * se, "{says}");
        // Pixel by pixel, too: the aggregate is dominated by the pixels on the light's edges,
        // whose variance (the camera ray's jitter) both methods share.
        assert!(
            per_pixel.len() == n && (median - 1.0).abs() < 0.08,
            "{says}"
        );
    }
}

/// `a` and `b`, the same passes' images, agree per pixel and channel within 1e-5 relative
/// (+1e-9): what differs is the order in which f32 atomics summed each pass's splats, a few
/// hundred per pixel at most, each adding at most 2^-24 relative.
fn assert_same_to_splat_rounding(a: &veach::Image, b: &veach::Image, what: &str) {
    for (i, (x, y)) in a.pixels.iter().zip(&b.pixels).enumerate() {
        for c in 0..3 {
            let (x, y) = (x[c], y[c]);
            assert!(
                (x - y).abs() <= 1e-5 * y.abs() + 1e-9,
                "{what}, pixel {i}: {x} against {y}"
            );
        }
    }
}

/// A render split into four partial films of passes 0..3, 3..6, 6..9, 9..12, merged in a
/// shuffled order, equals the one render of passes 0..12: bit for bit for pt and vpl (every
/// sum, square, AOV and count: the film's fixed point makes adding them exact), and for bpt
/// exactly in its counts and AOVs, its sums and squares (which hold each pass's splats, f32
/// atomics whose order varies) and image equal to one part in 10^5 (the same samples, splatted
/// in another order). Films of another seed, or with overlapping passes, are refused naming
/// the difference; a damaged file is a typed error.
#[test]
fn partial_films_merge_into_the_one_render_of_their_passes() {
    use veach::partial::PartialFilm;
    let r = Renderer::new(gpu(), &veach_tests::cornell()).unwrap();
    let film = |cfg: &RenderConfig, first: u32, passes: u32| {
        let mut p = r
            .progressive(&RenderConfig {
                first_pass: first,
                ..cfg.clone()
            })
            .unwrap();
        for _ in 0..passes {
            p.run_pass().unwrap();
        }
        p.partial_film().unwrap()
    };
    for method in [veach::Method::Pt, veach::Method::Vpl, veach::Method::Bpt] {
        let cfg = RenderConfig {
            method,
            width: 16,
            height: 16,
            max_depth: 5,
            seed: 7,
            aovs: true,
            vpl: veach::VplOptions {
                count: 64,
                caustics: false,
                ..Default::default()
            },
            ..Default::default()
        };
        let one = film(&cfg, 0, 12);
        let parts = [6, 0, 9, 3].map(|a| film(&cfg, a, 3));
        let merged = PartialFilm::merge(parts.to_vec()).unwrap();
        assert_eq!(merged.ranges, vec![(0, 12)], "{method}");
        assert_eq!(merged.key, one.key, "{method}");
        let (m, o) = (&merged.sums, &one.sums);
        assert_eq!((m.passes, &m.aov), (o.passes, &o.aov), "{method}");
        if method == veach::Method::Bpt {
            let (a, b) = (m.image(), o.image());
            assert_eq!(a.pixel_samples, b.pixel_samples);
            assert_same_to_splat_rounding(&a.mean, &b.mean, &method.to_string());
        } else {
            assert_eq!(merged, one, "{method}");
            assert_eq!(merged.sums.image().mean, one.sums.image().mean, "{method}");
        }
        if method == veach::Method::Pt {
            let other = film(
                &RenderConfig {
                    seed: 8,
                    ..cfg.clone()
                },
                12,
                3,
            );
            let e = PartialFilm::merge(vec![one.clone(), other])
                .unwrap_err()
                .to_string();
            assert!(e.contains("seed: 7 against 8"), "{e}");
            let e = PartialFilm::merge(vec![parts[0].clone(), film(&cfg, 7, 1)])
                .unwrap_err()
                .to_string();
            assert!(e.contains("overlap") && e.contains("7..8"), "{e}");
            let path =
                std::env::temp_dir().join(format!("veach-partial-{}.vfilm", std::process::id()));
            one.save(&path).unwrap();
            assert_eq!(PartialFilm::load(&path).unwrap(), one);
            let bytes = std::fs::read(&path).unwrap();
            std::fs::write(&path, &bytes[..bytes.len() - 100]).unwrap();
            let e = PartialFilm::load(&path).unwrap_err();
            assert!(
                matches!(&e, veach::Error::PartialFilm { message, .. } if message.contains("cut short")),
                "{e}"
            );
            std::fs::write(&path, b"not a film\n\n").unwrap();
            assert!(matches!(
                PartialFilm::load(&path),
                Err(veach::Error::PartialFilm { .. })
            ));
            let _ = std::fs::remove_file(&path);
        }
    }
}

/// The cpu execution plan's renderer of several devices renders the passes one device would:
/// pass k on device k mod 2, the films added. For pt (camera paths only, exact fixed-point
/// sums) the image and its variance equal one device's bit for bit; for the methods that
/// splat, to the rounding of the f32 atomics that sum a pass's splats (1e-5 relative per
/// pixel, as for partial films: a pass sums at most a few hundred splats per pixel, each
/// adding an error of 2^-24 relative at most). Ray counts are the same: the same paths were
/// traced. An odd spp makes the last round run on one device. The progressive API runs a pass
/// per device, stops both devices on a cancellation and refuses GPU-side resolves (the film
/// is spread over the devices).
#[test]
fn a_renderer_of_two_devices_renders_the_image_of_one() {
    let scene = veach_tests::cornell();
    let one = Renderer::new(gpu(), &scene).unwrap();
    let other = veach::GpuContext::new().unwrap();
    let two = Renderer::on_devices(gpu(), std::slice::from_ref(&other), &scene).unwrap();
    assert_eq!((one.devices(), two.devices()), (1, 2));
    for method in veach::Method::ALL {
        let cfg = RenderConfig {
            method,
            width: 16,
            height: 16,
            spp: 5,
            max_depth: 5,
            seed: 3,
            vpl: veach::VplOptions {
                count: 32,
                ..Default::default()
            },
            ..Default::default()
        };
        let (a, b) = (one.render(&cfg).unwrap(), two.render(&cfg).unwrap());
        assert_eq!(a.film.samples, b.film.samples, "{method}");
        let counts = |o: &veach::RenderOutput| {
            let s = &o.stats;
            (
                s.paths,
                s.extension_rays,
                s.shadow_rays,
                s.virtual_point_lights,
            )
        };
        assert_eq!(counts(&a), counts(&b), "{method}");
        assert!(
            b.stats.paths_in_flight > a.stats.paths_in_flight,
            "{method}"
        );
        if method == veach::Method::Pt {
            assert_eq!(a.film.mean, b.film.mean);
            assert_eq!(a.film.variance, b.film.variance);
            continue;
        }
        assert_eq!(a.film.pixel_samples, b.film.pixel_samples, "{method}");
        let what = format!("{method} on one device and on two");
        assert_same_to_splat_rounding(&a.film.mean, &b.film.mean, &what);
    }
    let cfg = RenderConfig {
        width: 8,
        height: 8,
        max_depth: 3,
        ..Default::default()
    };
    let mut p = two.progressive(&cfg).unwrap();
    assert!(p.run_pass().unwrap());
    assert_eq!(p.passes(), 2);
    assert!(p.run_passes(1).unwrap());
    assert_eq!(p.passes(), 3);
    let token = p.cancel_token();
    token.cancel();
    assert!(!p.run_pass().unwrap(), "a cancelled pass reports it");
    assert_eq!(p.passes(), 0, "the accumulation restarts");
    assert!(!token.is_cancelled(), "the cancellation is used up");
    assert!(p.run_pass().unwrap());
    assert_eq!(p.read().unwrap().film.samples, 2);
    let buffer = gpu().device.create_buffer(&wgpu::BufferDescriptor {
        label: None,
        size: 8 * 8 * 16,
        usage: wgpu::BufferUsages::STORAGE,
        mapped_at_creation: false,
    });
    let e = p.resolve_to_buffer(&buffer).unwrap_err();
    assert!(
        matches!(&e, veach::Error::InvalidConfig(m) if m.contains("one device")),
        "{e}"
    );
    // Steered to another method and size, the two devices render what one does.
    let cfg = RenderConfig {
        method: veach::Method::Vcm,
        width: 12,
        height: 8,
        ..cfg
    };
    p.set_config(cfg.clone()).unwrap();
    assert_eq!(p.passes(), 0);
    let mut q = one.progressive(&cfg).unwrap();
    assert!(p.run_pass().unwrap());
    for _ in 0..2 {
        q.run_pass().unwrap();
    }
    let (a, b) = (q.read().unwrap(), p.read().unwrap());
    assert_eq!(
        (a.film.samples, a.stats.paths),
        (b.film.samples, b.stats.paths)
    );
    assert_same_to_splat_rounding(&a.film.mean, &b.film.mean, "vcm after set_config");
    assert_eq!(a.stats.merge_radius, b.stats.merge_radius);
}

/// A scene whose every material is Lambertian is rendered by kernels without the GGX and
/// mirror lobes (`HAS_SPECULAR` absent: those lobes have weight 0 there) to the image of the
/// kernels with them: the Cornell box, and the same box with one more material, metallic and
/// used by no triangle, which turns the feature on, render the same samples of every method
/// (the same ray counts) to the same image, per pixel within the splats' rounding (1e-5
/// relative: `assert_same_to_splat_rounding`; the compiler may also contract the two kernels'
/// arithmetic differently).
#[test]
fn a_diffuse_scene_renders_without_the_specular_lobes_code_to_the_same_image() {
    let lambert = veach_tests::cornell();
    let mut with_metal = lambert.clone();
    let mut metal = Material::diffuse(Vec3::splat(0.5));
    metal.metallic = 1.0;
    with_metal.add_material(metal);
    let features = veach::gpu::SceneFeatures::of;
    assert!(!features(&lambert).specular && features(&with_metal).specular);
    // A dielectric's specular layer (glTF's default factor 1) and glass have GGX lobes.
    for (what, m) in [
        ("a dielectric", {
            let mut m = Material::diffuse(Vec3::splat(0.5));
            m.specular_factor = 1.0;
            m
        }),
        ("glass", {
            let mut m = Material::diffuse(Vec3::splat(0.5));
            m.transmission = 1.0;
            m
        }),
    ] {
        let mut scene = lambert.clone();
        scene.add_material(m);
        assert!(features(&scene).specular, "{what}");
    }
    let (a, b) = (
        Renderer::new(gpu(), &lambert).unwrap(),
        Renderer::new(gpu(), &with_metal).unwrap(),
    );
    for method in veach::Method::ALL {
        let cfg = RenderConfig {
            method,
            width: 16,
            height: 12,
            spp: 2,
            max_depth: 5,
            vpl: veach::VplOptions {
                count: 32,
                ..Default::default()
            },
            ..Default::default()
        };
        let (x, y) = (a.render(&cfg).unwrap(), b.render(&cfg).unwrap());
        assert!(x.film.mean.mean() > 0.0, "{method}");
        let rays = |o: &veach::RenderOutput| (o.stats.extension_rays, o.stats.shadow_rays);
        assert_eq!(rays(&x), rays(&y), "{method}");
        let what = format!("{method} without and with the specular lobes' code");
        assert_same_to_splat_rounding(&x.film.mean, &y.film.mean, &what);
    }
}

/// The sobol sampler against independent samples at 24×24, 64 spp, 12 renders of each (seeds
/// 1000 + k): on the Cornell box (max depth 4) pt, bpt, lt and vpl (64 light subpaths per
/// pass); on glossy-corner (max depth 6: the glossy floor's lobe choice and Russian roulette
/// draw too) pt and bpt. Each sampler's per-pixel mean over
/// the renders and the variance of that mean from their spread (renders of different seeds
/// are independent under either sampler: each seed scrambles anew).
///
/// Unbiased: the image's mean luminance differs by less than 4 standard errors (from the 12
/// renders' image means of each sampler: the pixels of a render are correlated where light
/// subpaths splat or virtual point lights are shared; with sobol's variance the smaller,
/// Welch's t of about 15 degrees of freedom, P(|t| > 4) ≈ 1.2e-3 per case) and no more than
/// 1 % of
/// the pixels differ by over 4 of their own (Student's t with 22 degrees of freedom puts
/// 0.06 % beyond 4). A draw that reused a dimension within a path (the same point for the
/// light pick and the BSDF lobe, say) would bias it.
///
/// Less error: the summed per-pixel variance of the mean under sobol is below 0.4 of
/// independent's for pt, bpt and vpl (measured 0.14 for each on the Cornell box, 0.11 for pt
/// and bpt on glossy-corner; each sum is of 576 pixels' variances of 11 degrees of freedom,
/// some 3 % noise, more with their heavy tails), and below independent's for lt (0.63: a
/// pixel's splats come from the light subpaths of every slot, each stratified on its own, not
/// from one stratified sequence). An index shuffle or a
/// scramble that broke the stratification would lose the gain (random points: 1).
/// Dimensions reused at every bounce instead of set from the path's length fail the first
/// test (−4.8 standard errors for pt).
#[test]
fn the_sobol_sampler_is_unbiased_and_has_less_error_than_independent_samples() {
    let cornell = Renderer::new(gpu(), &veach_tests::cornell()).unwrap();
    let glossy = Renderer::new(
        gpu(),
        &Scene::from_gltf(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../assets/scenes/glossy-corner.gltf"
        ))
        .unwrap(),
    )
    .unwrap();
    let lum = |p: &[f64; 3]| veach_tests::luminance(p);
    let lum_var = veach_tests::luminance_variance;
    for (r, scene, method, depth, most) in [
        (&cornell, "the Cornell box", veach::Method::Pt, 4, 0.4),
        (&cornell, "the Cornell box", veach::Method::Bpt, 4, 0.4),
        (&cornell, "the Cornell box", veach::Method::Lt, 4, 1.0),
        (&cornell, "the Cornell box", veach::Method::Vpl, 4, 0.4),
        (&glossy, "glossy-corner", veach::Method::Pt, 6, 0.4),
        (&glossy, "glossy-corner", veach::Method::Bpt, 6, 0.4),
    ] {
        let run = |sampler| {
            let cfg = RenderConfig {
                method,
                width: 24,
                height: 24,
                spp: 64,
                max_depth: depth,
                sampler,
                vpl: veach::VplOptions {
                    count: 64,
                    ..Default::default()
                },
                ..Default::default()
            };
            // Per pixel: the mean over the renders and its variance; the image: each
            // render's mean luminance.
            let k = 12;
            let mut images = Vec::new();
            let mut sum = vec![[0.0f64; 3]; 576];
            let mut sq = vec![[0.0f64; 3]; 576];
            for seed in 1000..1000 + k {
                let out = r
                    .render(&RenderConfig {
                        seed,
                        ..cfg.clone()
                    })
                    .unwrap();
                let px: Vec<[f64; 3]> = out
                    .film
                    .mean
                    .pixels
                    .iter()
                    .map(|p| p.map(f64::from))
                    .collect();
                images.push(px.iter().map(lum).sum::<f64>() / 576.0);
                for (i, p) in px.iter().enumerate() {
                    for c in 0..3 {
                        sum[i][c] += p[c];
                        sq[i][c] += p[c] * p[c];
                    }
                }
            }
            let (m, v) = veach_tests::mean_and_variance(&sum, &sq, k);
            let im = images.iter().sum::<f64>() / f64::from(k);
            let iv = images.iter().map(|x| (x - im).powi(2)).sum::<f64>() / f64::from((k - 1) * k);
            (m, v, im, iv)
        };
        let (ms, vs, ims, ivs) = run(veach::Sampler::Sobol);
        let (mi, vi, imi, ivi) = run(veach::Sampler::Independent);
        let n = ms.len();
        let (sum_vs, sum_vi) = (
            vs.iter().map(lum_var).sum::<f64>(),
            vi.iter().map(lum_var).sum::<f64>(),
        );
        let z = (ims - imi) / (ivs + ivi).sqrt();
        let far = (0..n)
            .filter(|&i| {
                let v = lum_var(&vs[i]) + lum_var(&vi[i]);
                v > 0.0 && (lum(&ms[i]) - lum(&mi[i])).abs() > 4.0 * v.sqrt()
            })
            .count();
        let ratio = sum_vs / sum_vi;
        let method = format!("{method} on {scene}");
        eprintln!(
            "{method}: sobol − independent = {z:.2} standard errors, {far} of {n} pixels beyond 4, variance ratio {ratio:.3}"
        );
        assert!(
            z.abs() < 4.0,
            "{method}: the samplers' images differ by {z:.2} standard errors"
        );
        assert!(
            far * 100 <= n,
            "{method}: {far} of {n} pixels differ by over 4 standard errors"
        );
        assert!(
            ratio < most,
            "{method}: sobol's variance is {ratio:.3} of independent's (at most {most})"
        );
    }
}
