//! Virtual point lights (instant radiosity) against the path tracer on lavapipe: unclamped VPL
//! rendering is unbiased, clamping darkens the image by exactly the energy it reports removing,
//! and on a glossy corner VPLs stay finite and converge as passes grow. With independent samples
//! (`vpl_config`), as in tests/bidirectional.rs and for the same reason: the per-pixel
//! tolerances were set for them (with sobol, 7 of 256 pixels of the smooth plastic were beyond
//! 3.89σ at these seeds).

use veach::{Method, RenderConfig, Renderer, Scene, VplOptions};
use veach_tests::{cornell, gpu, luminance, luminance_variance, pt_reference, z_test_with};

fn lum(p: &[f32; 3]) -> f64 {
    luminance(&p.map(f64::from))
}

fn image_lum(pixels: &[[f32; 3]]) -> f64 {
    pixels.iter().map(lum).sum::<f64>() / pixels.len() as f64
}

fn vpl_config(
    w: u32,
    h: u32,
    depth: u32,
    passes: u32,
    count: u32,
    clamp: Option<f32>,
) -> RenderConfig {
    RenderConfig {
        method: Method::Vpl,
        width: w,
        height: h,
        spp: passes,
        max_depth: depth,
        vpl: VplOptions {
            count,
            clamp,
            ..Default::default()
        },
        sampler: veach::Sampler::Independent,
        ..Default::default()
    }
}

/// Unclamped VPL rendering of the Cornell box equals the path tracer's image
/// ([`vpl_against_pt`]).
#[test]
fn unclamped_vpl_converges_to_the_path_tracer_on_the_cornell_box() {
    vpl_against_pt("vpl vs pt", &cornell(), 500, 16, false);
}

/// A layered material, a smooth plastic (glTF dielectric of roughness 0 with its specular
/// layer over the Lambert base), on the Cornell box's white walls, floor and ceiling: at such
/// a vertex vpl gathers for the Lambert lobe and continues the camera path through the mirror
/// lobe, split by the lobe the BSDF sample chooses. When the path stopped there instead (the
/// mirror lobe's light was dropped) this test failed: the vpl image 5.1% darker than pt's
/// (0.1302 against 0.1372), 68 of 256 pixels beyond 3.89σ, the worst 33.7σ off.
/// Same statistics as the test above over 32 renders of 12 passes (the per-pixel variances
/// from 31 degrees of freedom: P(|t| > 5) ≈ 2e-5 per test), and each rgb channel of each pixel
/// is also z-tested on its own (≥ 99% of the 768 within 3.89σ, none beyond 5σ): blue weighs
/// 7% in the luminance, so a bias in it alone would hide there.
#[test]
fn unclamped_vpl_on_a_smooth_plastic_converges_to_the_path_tracer() {
    let mut scene = cornell();
    let white = scene
        .materials
        .iter()
        .position(|m| m.name.as_deref() == Some("white"))
        .expect("the Cornell box has a white material");
    let m = &mut scene.materials[white];
    m.metallic = 0.0;
    m.roughness = 0.0;
    m.specular_factor = 1.0;
    vpl_against_pt("vpl vs pt, smooth plastic", &scene, 700, 32, true);
}

/// Unclamped vpl against the path tracer on `scene`: `renders` independent renders (seeds from
/// `seed`) of 384 / `renders` passes × 64 light subpaths at 16×16, max depth 5.
/// - Image mean: the per-render image means are independent (each pass draws its own VPLs,
///   but all pixels of a pass share them, so the per-pixel variances do not add up to the
///   image mean's); their mean must lie within 3 standard errors (over the 16 renders, plus
///   the reference's) of the path tracer's.
/// - Per pixel: the z-test of the bidirectional tests (≥ 99% of the pixels within 3.89σ, all
///   within 5σ), with the per-pixel variances over the renders; with `per_channel`, the
///   same test on each rgb channel.
fn vpl_against_pt(name: &str, scene: &Scene, seed: u32, renders: u32, per_channel: bool) {
    let r = Renderer::new(gpu(), scene).unwrap();
    let (w, h, depth) = (16, 16, 5);
    let n = (w * h) as usize;
    let (pm, pv) = pt_reference(&r, w, h, depth, 4096);
    let mut sum = vec![[0.0f64; 3]; n];
    let mut sq = vec![[0.0f64; 3]; n];
    let mut means = Vec::new();
    for k in 0..renders {
        let out = r
            .render(&RenderConfig {
                seed: seed + k,
                ..vpl_config(w, h, depth, 384 / renders, 64, None)
            })
            .unwrap();
        assert_eq!(out.film.mean.non_finite_pixels(), 0);
        assert_eq!(out.stats.vpl_clamped_energy, 0.0);
        assert!(out.stats.virtual_point_lights > u64::from(384 / renders) * 64);
        means.push(image_lum(&out.film.mean.pixels));
        for (i, p) in out.film.mean.pixels.iter().enumerate() {
            for c in 0..3 {
                let v = f64::from(p[c]);
                sum[i][c] += v;
                sq[i][c] += v * v;
            }
        }
    }
    let b = f64::from(renders);
    let mean: Vec<[f64; 3]> = sum.iter().map(|s| s.map(|v| v / b)).collect();
    let var: Vec<[f64; 3]> = sq
        .iter()
        .zip(&mean)
        .map(|(q, m)| [0, 1, 2].map(|c| ((q[c] / b - m[c] * m[c]) * b / (b - 1.0)).max(0.0) / b))
        .collect();
    let m = means.iter().sum::<f64>() / b;
    let se2 = means.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (b - 1.0) / b;
    let pt_mean = pm.iter().map(luminance).sum::<f64>() / n as f64;
    let pt_se2 = pv.iter().map(luminance_variance).sum::<f64>() / (n * n) as f64;
    let z = (m - pt_mean) / (se2 + pt_se2).sqrt();
    eprintln!(
        "{name}: image mean {m:.5} ± {:.5}, pt {pt_mean:.5} ± {:.5}: z {z:.2}",
        se2.sqrt(),
        pt_se2.sqrt()
    );
    assert!(z.abs() <= 3.0, "{name}: image means differ by {z:.2}σ");
    // The per-pixel test; its image-mean check is the (too strict) independent-pixel one, so
    // only the per-pixel statistics are asserted here, the image mean above.
    let skip = vec![false; n];
    z_test_with(name, &mean, &var, &pm, &pv, &skip, false);
    per_pixel_agreement(name, &mean, &var, &pm, &pv);
    if per_channel {
        for c in 0..3 {
            let label = format!("{name}, channel {}", ["r", "g", "b"][c]);
            let channel = move |p: &[f64; 3]| p[c];
            agreement_of(&label, &mean, &var, &pm, &pv, channel, channel);
        }
    }
}

/// A gather over tens of thousands of virtual point lights is complete. lavapipe ends every
/// loop of an invocation once its loops together have run 65535 iterations
/// (LP_MAX_TGSI_LOOP_ITERATIONS): one dispatch over all lights, with a traversal loop for
/// each, stopped early and darkened the image silently (by 5% at 7k lights on the Cornell box,
/// by more with more lights), so `vpl_gather` runs in chunks of lights.
/// The clamped estimator (C = 0.1, against the 1/d² spikes) has the same expectation whatever
/// the number of light subpaths per pass. 8 pairs of renders of 8 passes at 8×8, max depth 5:
/// 8192 light subpaths a pass (about 17k lights and connections per pixel) against 64 (about
/// 140 lights, far within the budget), with the same seed, so that both trace the same camera
/// paths (their directly seen light and next-event estimates cancel in the difference). The
/// mean over the pairs of the difference of their image means, over its standard error from
/// the spread of the 8 differences, is Student-t with 7 degrees of freedom if the gather is
/// complete: it must be within 5.41, the two-sided α = 1e-3 quantile (a 4σ bound on 5 degrees
/// of freedom would fail 1% of correct runs). Measured with 6 pairs: 0.00016 ± 0.00034 with the
/// chunked gather, −0.0160 ± 0.0004 (−38σ: the many-light images 11% darker) with one
/// dispatch; with 8: 0.00010 ± 0.00028.
#[test]
fn a_gather_over_tens_of_thousands_of_lights_misses_none() {
    let scene = cornell();
    let r = Renderer::new(gpu(), &scene).unwrap();
    let (w, h, depth, passes) = (8, 8, 5, 8);
    let image_mean = |count: u32, seed: u32| -> f64 {
        let out = r
            .render(&RenderConfig {
                seed,
                ..vpl_config(w, h, depth, passes, count, Some(0.1))
            })
            .unwrap();
        assert_eq!(out.film.mean.non_finite_pixels(), 0);
        if count == 8192 {
            assert!(out.stats.virtual_point_lights > 15_000 * u64::from(passes));
        }
        image_lum(&out.film.mean.pixels)
    };
    let pairs: Vec<(f64, f64)> = (0..8)
        .map(|k| (image_mean(8192, 900 + k), image_mean(64, 900 + k)))
        .collect();
    let d: Vec<f64> = pairs.iter().map(|(a, b)| a - b).collect();
    let n = d.len() as f64;
    let m = d.iter().sum::<f64>() / n;
    let se = (d.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0) / n).sqrt();
    eprintln!(
        "clamped vpl image means (17k lights, 140 lights): {pairs:.5?}; difference {m:.5} ± {se:.5}"
    );
    assert!(
        m.abs() <= 5.41 * se,
        "the image means differ by {:.2}σ",
        m / se
    );
}

/// An image of fewer pixels than the 64 camera paths a gather submission takes at least
/// renders (it once panicked on the bound of that batch).
#[test]
fn an_image_of_fewer_than_64_pixels_renders() {
    let r = Renderer::new(gpu(), &cornell()).unwrap();
    let out = r.render(&vpl_config(5, 3, 5, 2, 64, None)).unwrap();
    assert_eq!(out.film.mean.pixels.len(), 15);
    assert_eq!(out.film.mean.non_finite_pixels(), 0);
    assert!(image_lum(&out.film.mean.pixels) > 0.0);
    assert_eq!(out.stats.paths, 30);
}

/// ≥ 99% of the pixels' luminances within 3.89σ, every one within 5σ.
fn per_pixel_agreement(
    name: &str,
    a: &[[f64; 3]],
    va: &[[f64; 3]],
    b: &[[f64; 3]],
    vb: &[[f64; 3]],
) {
    agreement_of(name, a, va, b, vb, luminance, luminance_variance);
}

/// [`per_pixel_agreement`] of the quantity `f` of each pixel, whose variance is `fv` of the
/// pixel's channel variances.
fn agreement_of(
    name: &str,
    a: &[[f64; 3]],
    va: &[[f64; 3]],
    b: &[[f64; 3]],
    vb: &[[f64; 3]],
    lum3: impl Fn(&[f64; 3]) -> f64,
    lvar: impl Fn(&[f64; 3]) -> f64,
) {
    let mut failed = 0;
    let mut worst: f64 = 0.0;
    let mut zs = vec![0.0; a.len()];
    for i in 0..a.len() {
        let var = lvar(&va[i]) + lvar(&vb[i]);
        let z = (lum3(&a[i]) - lum3(&b[i])) / var.sqrt().max(1e-30);
        zs[i] = z;
        worst = worst.max(z.abs());
        if z.abs() > 3.89 {
            failed += 1;
            if std::env::var("VEACH_DEBUG_Z").is_ok() {
                eprintln!(
                    "  {name}: pixel {i}: {:.5} ± {:.5} vs {:.5} ± {:.5} (z {z:.2})",
                    lum3(&a[i]),
                    lvar(&va[i]).sqrt(),
                    lum3(&b[i]),
                    lvar(&vb[i]).sqrt()
                );
            }
        }
    }
    eprintln!("{name}: {failed} pixels beyond 3.89σ, worst |z| {worst:.2}");
    let saved = if failed * 100 > a.len() || worst > 5.0 {
        veach_tests::save_failure(name, (16, 16), a, b, &zs)
    } else {
        String::new()
    };
    assert!(
        failed * 100 <= a.len(),
        "{name}: {failed} of {} pixels beyond 3.89σ {saved}",
        a.len()
    );
    assert!(worst <= 5.0, "{name}: a pixel is {worst:.2}σ off {saved}");
}

/// Clamping is measured bias. With the same seed the clamped and unclamped renders draw the
/// same VPLs and camera paths, so per pixel `clamped + clamp_loss` must equal the unclamped
/// image (1e-4 relative: f32 sums in another order), and the reported fraction must be the
/// image's darkening (rgb sums); the darkening grows as the clamp C shrinks (three values).
/// The unclamped image itself equals the path tracer's (the test above), so the clamped one is
/// darker than the reference by the reported energy.
#[test]
fn clamped_vpl_is_darker_by_the_energy_it_reports_removing() {
    let scene = cornell();
    let r = Renderer::new(gpu(), &scene).unwrap();
    let (w, h, depth) = (16, 16, 5);
    let cfg = |clamp| RenderConfig {
        seed: 7,
        ..vpl_config(w, h, depth, 32, 64, clamp)
    };
    let unclamped = r.render(&cfg(None)).unwrap();
    let rgb_sum = |p: &[[f32; 3]]| -> f64 { p.iter().flatten().map(|&v| f64::from(v)).sum() };
    let full = rgb_sum(&unclamped.film.mean.pixels);
    let mut last_fraction = 0.0;
    for clamp in [0.5, 0.1, 0.02] {
        let out = r.render(&cfg(Some(clamp))).unwrap();
        assert_eq!(out.film.mean.non_finite_pixels(), 0);
        for (i, ((c, l), u)) in out
            .film
            .mean
            .pixels
            .iter()
            .zip(&out.film.clamp_loss.pixels)
            .zip(&unclamped.film.mean.pixels)
            .enumerate()
        {
            for k in 0..3 {
                let sum = f64::from(c[k]) + f64::from(l[k]);
                let u = f64::from(u[k]);
                assert!(
                    (sum - u).abs() <= 1e-4 * u.abs() + 1e-6,
                    "clamp {clamp}, pixel {i}: clamped {} + loss {} vs unclamped {u}",
                    c[k],
                    l[k]
                );
            }
        }
        let darkening = 1.0 - rgb_sum(&out.film.mean.pixels) / full;
        let f = out.stats.vpl_clamped_energy;
        eprintln!("clamp {clamp}: reported {f:.5}, image darker by {darkening:.5}");
        assert!(
            f > last_fraction,
            "clamp {clamp}: fraction {f} ≤ {last_fraction}"
        );
        assert!(
            (darkening - f).abs() <= 1e-4 * f + 1e-6,
            "clamp {clamp}: darkening {darkening} vs reported {f}"
        );
        last_fraction = f;
    }
    assert!(
        last_fraction > 0.01,
        "the smallest clamp removes almost nothing"
    );
}

/// A glossy floor meeting two walls, with few VPLs (16 light subpaths a pass): no NaN/Inf
/// pixel, and the relative MSE against a path-traced reference falls as the passes grow:
/// at 4× the passes it is below 0.5× (expected 0.25×; the ratio of two MSE estimates of a
/// heavy-tailed estimator, averaged over 5 seeds, is noisy) of the MSE at 1×.
#[test]
fn vpl_on_a_glossy_corner_stays_finite_and_converges() {
    let scene = Scene::from_gltf(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../assets/scenes/glossy-corner.gltf"
    ))
    .unwrap();
    let r = Renderer::new(gpu(), &scene).unwrap();
    let (w, h, depth) = (16, 16, 4);
    let reference = r
        .render(&RenderConfig {
            method: Method::Bpt,
            width: w,
            height: h,
            spp: 1024,
            max_depth: depth,
            seed: 99,
            sampler: veach::Sampler::Independent,
            ..Default::default()
        })
        .unwrap()
        .film
        .mean;
    let (mut short, mut long) = (0.0, 0.0);
    for seed in 0..5 {
        let run = |passes| {
            let out = r
                .render(&RenderConfig {
                    seed: 100 + seed,
                    ..vpl_config(w, h, depth, passes, 16, None)
                })
                .unwrap();
            assert_eq!(out.film.mean.non_finite_pixels(), 0);
            assert_eq!(out.stats.nan_samples_discarded, 0);
            out.film.mean.relmse(&reference).unwrap()
        };
        let (a, b) = (run(16), run(64));
        eprintln!("seed {seed}: relMSE 16 passes {a:.4}, 64 passes {b:.4}");
        short += a;
        long += b;
    }
    eprintln!(
        "glossy corner vpl relMSE summed over seeds: 16 passes {short:.4}, 64 passes {long:.4}"
    );
    assert!(long < 0.5 * short, "relMSE {long} at 4× passes vs {short}");
}

/// The pixels of a `w`×`h` image of `scene` where some of 4×4 primary rays first hit a
/// mirror or glass (roughness 0 metal, or transmissive), and their neighbours (a sliver of a
/// sphere between the 4×4 rays): what they show includes specular–diffuse–specular light,
/// which vpl cannot sample.
fn specular_pixels(scene: &Scene, w: u32, h: u32) -> Vec<bool> {
    use glam::Vec4Swizzles;
    let cam = scene.camera;
    let tan = (cam.yfov * 0.5).tan();
    let aspect = w as f32 / h as f32;
    let specular = |prim: u32| {
        let m = &scene.materials[scene.triangle_materials[prim as usize] as usize];
        m.roughness < 0.03 && (m.metallic > 0.99 || m.transmission > 0.0)
    };
    let seen: Vec<bool> = (0..w * h)
        .map(|i| {
            let (x, y) = (i % w, i / w);
            (0..16).any(|s| {
                let fx = x as f32 + ((s % 4) as f32 + 0.5) / 4.0;
                let fy = y as f32 + ((s / 4) as f32 + 0.5) / 4.0;
                let ndc = (2.0 * fx / w as f32 - 1.0, 1.0 - 2.0 * fy / h as f32);
                let d = glam::Vec4::new(ndc.0 * tan * aspect, ndc.1 * tan, -1.0, 0.0);
                let d = (cam.world_from_camera * d).xyz().normalize();
                veach_tests::brute_force_closest(scene, cam.position(), d, f32::MAX)
                    .is_some_and(|hit| specular(hit.prim))
            })
        })
        .collect();
    (0..seen.len())
        .map(|i| veach_tests::any_neighbour(w, h, i, |j| seen[j]))
        .collect()
}

/// vpl's caustic splats (light subpath vertices reached through a delta bounce, connected to
/// the camera) complete its technique set for L S+ D E. Two scenes, 16×16, max depth 5, vpl
/// 16 renders of 24 passes × 64 light subpaths, on the pixels that do not see a mirror or
/// glass (those show specular–diffuse–specular light, which vpl cannot sample), with the
/// per-pixel test of the tests above on luminance and on each channel:
/// - caustic-point (a point light above a glass sphere: its caustic on the floor is light no
///   other vpl technique reaches) against light tracing (32 batches of 64 passes), and with the
///   splats off the same pixels' mean is far darker (the caustic is missing; measured −16σ);
/// - cornell-specular (a mirror and a glass sphere under an area light) against the path
///   tracer (8192 spp in 32 batches).
#[test]
fn vpl_with_caustic_splats_renders_the_caustics_seen_directly() {
    let scenes = concat!(env!("CARGO_MANIFEST_DIR"), "/../assets/scenes/");
    let (w, h, depth) = (16, 16, 5);
    for (name, reference) in [
        ("caustic-point", Method::Lt),
        ("cornell-specular", Method::Pt),
    ] {
        let scene = Scene::from_gltf(format!("{scenes}{name}.gltf")).unwrap();
        let r = Renderer::new(gpu(), &scene).unwrap();
        let skip = specular_pixels(&scene, w, h);
        let kept: Vec<usize> = (0..skip.len()).filter(|&i| !skip[i]).collect();
        assert!(kept.len() > 120, "{name}: {} pixels left", kept.len());
        let (rm, rv) = if reference == Method::Pt {
            pt_reference(&r, w, h, depth, 8192)
        } else {
            let cfg = RenderConfig {
                method: Method::Lt,
                width: w,
                height: h,
                spp: 64,
                max_depth: depth,
                sampler: veach::Sampler::Independent,
                ..Default::default()
            };
            veach_tests::batched_from(&r, &cfg, 32, 20_000)
        };
        let vpl = |caustics: bool| {
            let mut cfg = vpl_config(w, h, depth, 24, 64, None);
            cfg.vpl.caustics = caustics;
            veach_tests::batched_from(&r, &cfg, 16, 21_000)
        };
        let pick = |v: &[[f64; 3]]| -> Vec<[f64; 3]> { kept.iter().map(|&i| v[i]).collect() };
        let (rm, rv) = (pick(&rm), pick(&rv));
        let image_z = |m: &[[f64; 3]], v: &[[f64; 3]]| {
            let d: f64 = m
                .iter()
                .zip(&rm)
                .map(|(a, b)| luminance(a) - luminance(b))
                .sum();
            let var: f64 = v.iter().chain(&rv).map(luminance_variance).sum();
            d / var.sqrt()
        };
        let (vm, vv) = vpl(true);
        let (vm, vv) = (pick(&vm), pick(&vv));
        let label = format!("{name}: vpl with caustics vs {reference}");
        per_pixel_agreement(&label, &vm, &vv, &rm, &rv);
        for c in 0..3 {
            let label = format!("{label}, channel {}", ["r", "g", "b"][c]);
            let channel = move |p: &[f64; 3]| p[c];
            agreement_of(&label, &vm, &vv, &rm, &rv, channel, channel);
        }
        let with = image_z(&vm, &vv);
        let (nm, nv) = vpl(false);
        let without = image_z(&pick(&nm), &pick(&nv));
        eprintln!("{label}: image mean z {with:.2}; without the splats {without:.2}");
        assert!(
            with.abs() <= 4.0,
            "{label}: image means differ by {with:.2}σ"
        );
        if name == "caustic-point" {
            assert!(
                without < -10.0,
                "{name}: without the splats z is only {without:.2}"
            );
        }
    }
}
