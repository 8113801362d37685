//! Light tracing and bidirectional path tracing against the path tracer on lavapipe:
//! per-pixel z-tests on the Cornell box, and the point-light caustic that only the
//! light-tracing techniques can render.
//!
//! Every render here draws independent samples (`Sampler::Independent`): the per-pixel
//! tolerances of `z_test` were set for them. With the sobol sampler each batch is still
//! independent of the others, but the smooth part of a batch's variance falls and the heavy
//! tails (connections near corners, rare caustic paths) weigh more: at the seeds here lt,
//! bpt, vpl and an unweighted technique each had a worst pixel of 5.0–5.3σ, beyond the 5σ
//! every pixel must stay within. The sobol sampler's unbiasedness is tested against
//! independent samples in tests/render.rs.

use glam::Vec3;
use veach::gpu::SceneBuffers;
use veach::gpu::layout::{GpuFrame, GpuPathSlot};
use veach::scene::procedural::{quad, uv_sphere};
use veach::{
    Camera, LightVertices, Material, Method, PunctualLight, RenderConfig, Renderer, Scene,
};
use veach_tests::{
    batched, cornell, gpu, mean_and_variance, pixels_seeing_more_than_one_plane, pt_reference,
    run_test_kernel, z_test,
};

/// Light tracing against the path tracer: 64 batches of 8 spp against 32 of 128 (24×24, max
/// depth 4).
#[test]
fn light_tracing_converges_to_the_path_tracer_on_the_cornell_box() {
    let scene = cornell();
    let r = Renderer::new(gpu(), &scene).unwrap();
    let (w, h, depth) = (24, 24, 4);
    let (pm, pv) = pt_reference(&r, w, h, depth, 4096);
    let cfg = RenderConfig {
        method: Method::Lt,
        width: w,
        height: h,
        spp: 8,
        max_depth: depth,
        sampler: veach::Sampler::Independent,
        ..Default::default()
    };
    let (lm, lv) = batched(&r, &cfg, 64);
    // The light itself is seen through s = 1, t = 1 (its sampled points connected to the
    // camera), so every pixel is compared.
    let no_skip = vec![false; (w * h) as usize];
    z_test("lt vs pt", &lm, &lv, &pm, &pv, &no_skip);
}

/// bpt with the power and balance heuristics (light vertex cache), and with per-path light
/// vertices, against the path tracer: 64 batches of 8 spp against 32 of 128 (24×24, max
/// depth 5).
#[test]
fn bidirectional_converges_to_the_path_tracer_on_the_cornell_box() {
    let scene = cornell();
    let r = Renderer::new(gpu(), &scene).unwrap();
    let (w, h, depth) = (24, 24, 5);
    let (pm, pv) = pt_reference(&r, w, h, depth, 4096);
    let no_skip = vec![false; (w * h) as usize];
    for (name, balance_heuristic, light_vertices) in [
        ("bpt (power) vs pt", false, LightVertices::Cache),
        ("bpt (balance) vs pt", true, LightVertices::Cache),
        (
            "bpt (power, per-path light vertices) vs pt",
            false,
            LightVertices::PerPath,
        ),
    ] {
        let cfg = RenderConfig {
            method: Method::Bpt,
            width: w,
            height: h,
            spp: 8,
            max_depth: depth,
            balance_heuristic,
            light_vertices,
            sampler: veach::Sampler::Independent,
            ..Default::default()
        };
        let (bm, bv) = batched(&r, &cfg, 64);
        z_test(name, &bm, &bv, &pm, &pv, &no_skip);
    }
}

/// A glass sphere under a point light above a diffuse floor: the focused caustic under the
/// sphere is made of light → specular → specular → diffuse → camera paths, which a path tracer
/// cannot sample at all (its only chance is next-event estimation, blocked by the glass), but
/// light tracing and bidirectional path tracing connect the floor vertex to the camera.
fn caustic_scene() -> Scene {
    let mut s = Scene::new();
    let floor = s.add_material(Material::diffuse(Vec3::splat(0.8)));
    let glass = s.add_material(veach_tests::clear_glass());
    let (p, t) = quad(Vec3::ZERO, Vec3::X * 3.0, -Vec3::Z * 3.0);
    s.add_mesh(&p, &[], &t, floor).unwrap();
    let (p, n, t) = uv_sphere(Vec3::new(0.0, 1.0, 0.0), 0.5, 32, 64);
    s.add_mesh(&p, &n, &t, glass).unwrap();
    s.add_light(PunctualLight::Point {
        position: Vec3::new(0.0, 3.0, 0.0),
        intensity: Vec3::splat(10.0),
    });
    s.camera = Camera::look_at(
        Vec3::new(0.0, 3.5, 3.5),
        Vec3::new(0.0, 0.3, 0.0),
        Vec3::Y,
        0.8,
    );
    s
}

#[test]
fn point_light_caustic_is_rendered_by_lt_and_bpt_but_not_pt() {
    let scene = caustic_scene();
    let r = Renderer::new(gpu(), &scene).unwrap();
    let (w, h) = (48, 48);
    // The caustic: floor points right under the sphere, where the focused light lands.
    let cam = scene.camera;
    let tan = (cam.yfov * 0.5).tan();
    let to_pixel = |p: Vec3| {
        let c = cam.world_from_camera.inverse().transform_point3(p);
        let x = (c.x / (-c.z * tan) + 1.0) * 0.5 * w as f32;
        let y = (1.0 - c.y / (-c.z * tan)) * 0.5 * h as f32;
        (x as u32, y as u32)
    };
    let mut caustic_pixels: Vec<(u32, u32)> = Vec::new();
    for dx in [-0.05f32, 0.0, 0.05] {
        for dz in [-0.05f32, 0.0, 0.05] {
            caustic_pixels.push(to_pixel(Vec3::new(dx, 0.0, dz)));
        }
    }
    caustic_pixels.sort();
    caustic_pixels.dedup();
    let brightness = |m: Method, spp: u32| {
        let out = r
            .render(&RenderConfig {
                method: m,
                width: w,
                height: h,
                spp,
                max_depth: 6,
                seed: 5,
                sampler: veach::Sampler::Independent,
                ..Default::default()
            })
            .unwrap();
        assert_eq!(out.film.mean.non_finite_pixels(), 0, "{m}");
        let v: f64 = caustic_pixels
            .iter()
            .map(|&(x, y)| {
                out.film
                    .mean
                    .get(x, y)
                    .iter()
                    .map(|&c| f64::from(c))
                    .sum::<f64>()
            })
            .sum();
        v / caustic_pixels.len() as f64 / 3.0
    };
    // Without the sphere the point light gives the floor under it E = I / h² = 10/9 and
    // L = ρ/π E ≈ 0.28; the caustic concentrates light well above that.
    let unfocused = 0.8 / std::f64::consts::PI * 10.0 / 9.0;
    let pt = brightness(Method::Pt, 64);
    let lt = brightness(Method::Lt, 64);
    let bpt = brightness(Method::Bpt, 32);
    eprintln!(
        "caustic brightness: pt {pt:.4}, lt {lt:.4}, bpt {bpt:.4} (unfocused floor {unfocused:.3})"
    );
    // pt still sees the dim light that reaches those floor points through diffuse bounces
    // elsewhere (camera → floor → glass → floor → light), not the focused caustic.
    assert!(
        pt < 0.05 * lt.min(bpt),
        "pt cannot sample a point-light caustic, yet found {pt}"
    );
    assert!(lt > unfocused, "lt misses the caustic: {lt}");
    assert!(bpt > unfocused, "bpt misses the caustic: {bpt}");
    assert!(
        (lt - bpt).abs() < 0.5 * lt.max(bpt),
        "lt {lt} and bpt {bpt} disagree on the caustic"
    );
}

/// The MIS weights of all techniques that can sample a path sum to 1 (within 1e-4), through
/// the real WGSL weight code (`test_mis.wgsl`): 2^18 random paths, over 10^4 of every length 1 … 10, an
/// area or a point (delta) light, a quarter of the interior vertices perfect mirrors (delta),
/// for the power and the balance heuristic, with every technique on (bpt) and with only the
/// camera-side ones (pt: the weights are computed from the set that is on), and with vertex
/// merging at every non-delta interior vertex too (vcm; η = π r² N from 21 down to 0.2).
#[test]
fn mis_weights_of_all_techniques_of_a_path_sum_to_one() {
    let mut scene = Scene::new();
    let m = scene.add_material(Material::diffuse(Vec3::ONE));
    let (p, t) = quad(Vec3::ZERO, Vec3::X, Vec3::Y);
    scene.add_mesh(&p, &[], &t, m).unwrap();
    let buffers = SceneBuffers::new(gpu(), &scene).unwrap();
    let n = 1u32 << 18;
    // bpt (all techniques) and pt (s = 0 and s = 1 only), power and balance heuristic; vcm
    // (bpt and merging) with two radii.
    let merge = 512u32;
    for (techniques, merge_radius) in [
        (15u32, 0.0f32),
        (15 | 32, 0.0),
        (3, 0.0),
        (3 | 32, 0.0),
        (15 | merge, 0.005),
        (15 | 32 | merge, 0.005),
        (15 | merge, 0.0005),
    ] {
        let frame = GpuFrame {
            world_from_camera: glam::Mat4::IDENTITY.to_cols_array_2d(),
            camera_from_world: glam::Mat4::IDENTITY.to_cols_array_2d(),
            width: 256,
            height: 256,
            pixel_offset: 0,
            path_count: n,
            pass_index: 0,
            seed: 11,
            max_depth: 10,
            light_count: 0,
            tan_half_fov: 0.4,
            aspect: 1.0,
            light_paths: 65536,
            techniques,
            vpl_clamp: f32::MAX,
            technique_depth: 0,
            light_store: 0,
            aovs: 0,
            fold: 0,
            merge_radius,
            grid_cells: 0,
            queue_parity: 0,
        };
        let out: Vec<GpuPathSlot> =
            run_test_kernel("test_mis", &buffers, &frame, n as usize, (n / 64, 1));
        let mut by_k = [0usize; 11];
        let mut with_delta = 0;
        let mut worst = 0.0f32;
        for (i, r) in out.iter().enumerate() {
            let [sum, count, k, deltas] = r.state.throughput;
            if count == 0.0 {
                continue; // a point light seen directly: no technique samples it
            }
            assert!(sum.is_finite(), "path {i}: weights sum to {sum}");
            worst = worst.max((sum - 1.0).abs());
            assert!(
                (sum - 1.0).abs() <= 1e-4,
                "path {i} (k = {k}, {count} techniques, {deltas} delta vertices): weights sum to {sum}"
            );
            by_k[k as usize] += 1;
            with_delta += usize::from(deltas > 0.0);
        }
        eprintln!(
            "techniques {techniques}: paths per length {by_k:?}, {with_delta} with delta vertices, worst |Σw − 1| = {worst:e}"
        );
        assert!(
            by_k[1..].iter().all(|&c| c >= 10_000) && with_delta > 50_000,
            "{by_k:?}"
        );
    }
}

/// Per-technique images: the MIS-weighted ones sum to the bpt image (per pixel, 1e-4
/// relative), and every unweighted (s, t) technique of path lengths 2 to 4 alone converges to
/// the path tracer's image of that path length, by the per-pixel z-test of [`z_test`] (≥ 99%
/// of the pixels within 3.89σ, none beyond 5σ, image means within 4σ), on the Cornell box at
/// 16×16. Samples per pixel: each technique 64 batches of 128 (8,192), the reference 32
/// batches of 128 (4,096) for each path length. Connections (s ≥ 2, t ≥ 2) skip the pixels
/// that see an edge, where their variance is infinite (see
/// `pixels_seeing_more_than_one_plane`).
#[test]
fn every_unweighted_technique_converges_to_the_path_tracer_per_path_length() {
    // The Cornell box (walls at x = ±0.99, z = −1, open at z = +1; ceiling at y = 0.98) with
    // its light stretched from 0.47 × 0.38 to 1.4 × 1.75 (x in [−0.7, 0.7], z in [−0.8,
    // 0.95]), radiance scaled by the area ratio. The techniques that must hit the light by
    // chance (s = 0) then find it often enough for the z-test's Gaussian assumption, also
    // from the short block's front face (z ≈ 0.77, facing +z), which sees only the light in
    // front of it. The light keeps 0.29 from the side walls and 0.2 from the back wall: a
    // wall point just below a light edge at distance a has G ≤ 1/(4a²), and a smaller gap
    // would give light sampling (s = 1) a heavy tail there.
    let mut scene = cornell();
    let mut light_vertices: Vec<u32> = Vec::new();
    for (t, tri) in scene.triangles.iter().enumerate() {
        if scene.materials[scene.triangle_materials[t] as usize]
            .emission()
            .max_element()
            > 0.0
        {
            light_vertices.extend(tri);
        }
    }
    light_vertices.sort();
    light_vertices.dedup();
    assert_eq!(light_vertices.len(), 4, "the Cornell light is one quad");
    let centre = light_vertices
        .iter()
        .map(|&v| scene.positions[v as usize])
        .sum::<Vec3>()
        / 4.0;
    for &v in &light_vertices {
        let p = &mut scene.positions[v as usize];
        p.x = if p.x < centre.x { -0.7 } else { 0.7 };
        p.z = if p.z < centre.z { -0.8 } else { 0.95 };
    }
    let old_area = 0.465f32 * 0.375;
    for m in &mut scene.materials {
        m.emissive_strength *= old_area / (1.4 * 1.75);
    }
    let r = Renderer::new(gpu(), &scene).unwrap();
    let (w, h, depth) = (16u32, 16u32, 4u32);
    let n = (w * h) as usize;
    // Weighted techniques sum to the image.
    let cfg = RenderConfig {
        method: Method::Bpt,
        width: w,
        height: h,
        spp: 128,
        max_depth: depth,
        technique_depth: depth,
        seed: 3,
        sampler: veach::Sampler::Independent,
        ..Default::default()
    };
    let out = r.render(&cfg).unwrap();
    assert_eq!(out.film.techniques.len(), 14);
    for i in 0..n {
        for c in 0..3 {
            let sum: f64 = out
                .film
                .techniques
                .iter()
                .map(|t| f64::from(t.weighted.pixels[i][c]))
                .sum();
            let img = f64::from(out.film.mean.pixels[i][c]);
            assert!(
                (sum - img).abs() <= 1e-4 * img.abs() + 1e-6,
                "pixel {i}: techniques sum to {sum}, image {img}"
            );
        }
    }
    // The references and the techniques' batches render on two threads at once (the
    // renderer is shared), so that this, the suite's longest test, keeps both cores busy.
    let (pt, (sums, sqs, batches)) = std::thread::scope(|scope| {
        let techniques = scope.spawn(|| {
            // Unweighted techniques from 64 batches.
            let batches = 64u32;
            let mut sums = vec![vec![[0.0f64; 3]; n]; 14];
            let mut sqs = vec![vec![[0.0f64; 3]; n]; 14];
            for b in 0..batches {
                let o = r
                    .render(&RenderConfig {
                        seed: 40_000 + b,
                        ..cfg.clone()
                    })
                    .unwrap();
                for (ti, t) in o.film.techniques.iter().enumerate() {
                    for i in 0..n {
                        for c in 0..3 {
                            let v = f64::from(t.unweighted.pixels[i][c]);
                            sums[ti][i][c] += v;
                            sqs[ti][i][c] += v * v;
                        }
                    }
                }
            }
            (sums, sqs, batches)
        });
        // Per-length path-traced references: pt renders with max depth 1..=4 from the same seed
        // trace the same paths (one random stream per path, consumed in the same order up to the
        // depth cap), so their difference k − (k − 1) is exactly the length-k part of the same
        // samples; its batch variance is the length-k estimator's own. Differencing independent
        // renders instead adds both renders' noise and their outliers to every length.
        let pt_batches = 32u32;
        let mut pt_sums = vec![vec![[0.0f64; 3]; n]; depth as usize];
        let mut pt_sqs = vec![vec![[0.0f64; 3]; n]; depth as usize];
        for b in 0..pt_batches {
            let mut shorter = vec![[0.0f64; 3]; n];
            for k in 1..=depth {
                let o = r
                    .render(&RenderConfig {
                        width: w,
                        height: h,
                        spp: 128,
                        max_depth: k,
                        seed: 20_000 + b,
                        sampler: veach::Sampler::Independent,
                        ..Default::default()
                    })
                    .unwrap();
                for (i, p) in o.film.mean.pixels.iter().enumerate() {
                    for c in 0..3 {
                        let v = f64::from(p[c]);
                        let d = v - shorter[i][c];
                        // The prefix property: a longer cap only adds longer paths.
                        assert!(
                            d >= -1e-5 * v.abs() - 1e-7,
                            "pixel {i}: pt max depth {k} is below max depth {} ({d})",
                            k - 1
                        );
                        pt_sums[k as usize - 1][i][c] += d;
                        pt_sqs[k as usize - 1][i][c] += d * d;
                        shorter[i][c] = v;
                    }
                }
            }
        }
        let pt: Vec<_> = (0..depth as usize)
            .map(|k| mean_and_variance(&pt_sums[k], &pt_sqs[k], pt_batches))
            .collect();
        (pt, techniques.join().unwrap())
    });
    let no_skip = vec![false; n];
    let edges = pixels_seeing_more_than_one_plane(&scene, w, h);
    let mut tested = 0;
    for (ti, t) in out.film.techniques.iter().enumerate() {
        let k = t.s + t.t - 1;
        if k < 2 {
            continue;
        }
        let (mean, var) = mean_and_variance(&sums[ti], &sqs[ti], batches);
        let (refm, refv) = &pt[k as usize - 1];
        // A technique alone is a skewed estimator where its rare paths carry much of the
        // value (the light found by chance, bright routes past the blocks' bases): a pixel
        // that missed them reports both a low mean and a low batch variance, so its z is
        // too large. Each pixel's variance is therefore the larger of its own and the mean of
        // its 3×3 neighbourhood's (pixels the test skips excluded), which is independent of
        // the pixel's own mean and never lowers its own estimate.
        let skip = if t.s >= 2 && t.t >= 2 {
            &edges
        } else {
            &no_skip
        };
        let var = with_neighbourhood_variance(&var, skip, w);
        let refv = with_neighbourhood_variance(refv, skip, w);
        let name = format!("unweighted (s={}, t={}) vs pt length {k}", t.s, t.t);
        z_test(&name, &mean, &var, refm, &refv, skip);
        tested += 1;
    }
    assert_eq!(tested, 12);
}

/// On a room lit only indirectly (the light faces a wall), bidirectional path tracing beats
/// path tracing at equal cost. Cost is counted in rays traced (extension + shadow), the
/// machine-independent part of time: pt gets at least as many rays as bpt's 8 spp. The
/// relative MSE against a bpt reference of 1024 spp (16×16, max depth 6), averaged over 4
/// seeds, must be lower for bpt.
#[test]
fn bidirectional_beats_path_tracing_at_equal_cost_on_an_indirectly_lit_room() {
    let scene = Scene::from_gltf(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../assets/scenes/indirect-room.gltf"
    ))
    .unwrap();
    let r = Renderer::new(gpu(), &scene).unwrap();
    let cfg = |method, spp, seed| RenderConfig {
        method,
        width: 16,
        height: 16,
        spp,
        max_depth: 6,
        seed,
        sampler: veach::Sampler::Independent,
        ..Default::default()
    };
    let reference = r.render(&cfg(Method::Bpt, 1024, 4242)).unwrap().film.mean;
    let rays = |o: &veach::RenderOutput| o.stats.extension_rays + o.stats.shadow_rays;
    let (mut bpt_err, mut pt_err) = (0.0, 0.0);
    let (mut bpt_rays, mut pt_rays) = (0, 0);
    for seed in 0..4 {
        let b = r.render(&cfg(Method::Bpt, 8, seed)).unwrap();
        let probe = r.render(&cfg(Method::Pt, 8, 1000 + seed)).unwrap();
        let spp = (8 * rays(&b)).div_ceil(rays(&probe).max(1)) as u32;
        let p = r.render(&cfg(Method::Pt, spp.max(8), 2000 + seed)).unwrap();
        bpt_err += b.film.mean.relmse(&reference).unwrap();
        pt_err += p.film.mean.relmse(&reference).unwrap();
        bpt_rays += rays(&b);
        pt_rays += rays(&p);
    }
    eprintln!(
        "indirect-room at equal rays (bpt {bpt_rays}, pt {pt_rays}): relMSE bpt {:.4}, pt {:.4}, pt/bpt {:.1}",
        bpt_err / 4.0,
        pt_err / 4.0,
        pt_err / bpt_err
    );
    assert!(pt_rays >= bpt_rays);
    assert!(
        bpt_err < pt_err,
        "bpt relMSE {bpt_err} not below pt {pt_err} at equal cost"
    );
}

/// Per pixel, the larger of `var` and the mean of `var` over the pixel's 3×3 neighbourhood
/// (image of width `w`; pixels marked in `skip` left out of the mean).
fn with_neighbourhood_variance(var: &[[f64; 3]], skip: &[bool], w: u32) -> Vec<[f64; 3]> {
    let (w, h) = (w as i32, (var.len() as u32 / w) as i32);
    (0..var.len())
        .map(|i| {
            let (x, y) = (i as i32 % w, i as i32 / w);
            let mut sum = [0.0f64; 3];
            let mut count = 0.0;
            for (nx, ny) in (-1..=1).flat_map(|dy| (-1..=1).map(move |dx| (x + dx, y + dy))) {
                let j = (ny * w + nx) as usize;
                if nx >= 0 && ny >= 0 && nx < w && ny < h && !skip[j] {
                    for c in 0..3 {
                        sum[c] += var[j][c];
                    }
                    count += 1.0;
                }
            }
            if count == 0.0 {
                return var[i];
            }
            [0, 1, 2].map(|c| var[i][c].max(sum[c] / count))
        })
        .collect()
}

/// Textured materials at light vertices: the Cornell box with every material's base colour
/// textured (a 4 × 4 pattern on a planar projection of the walls, bilinear, REPEAT), so that a
/// connection (bpt) or a virtual point light (vpl) must evaluate the texture at the stored
/// light vertex (from its triangle and barycentrics) to converge to the path tracer. Same
/// statistics as the untextured comparison (at 16 × 16, max depth 5, pt at 4096 spp).
#[test]
fn textured_materials_at_light_vertices_converge_to_the_path_tracer() {
    let mut scene = cornell();
    scene.textures.push(veach::Texture {
        name: "pattern".into(),
        width: 4,
        height: 4,
        texels: (0..16u32)
            .map(|k| {
                [
                    (40 + 13 * k) as u8,
                    (250 - 11 * k) as u8,
                    (90 + 37 * (k % 5)) as u8,
                    255,
                ]
            })
            .collect(),
        format: "RGBA8".into(),
    });
    let (lo, hi) = scene.bounds().unwrap();
    let size = (hi - lo).max_element();
    scene.attributes.uv0 = scene
        .positions
        .iter()
        .map(|p| {
            let q = (*p - lo) / size;
            glam::Vec2::new(2.0 * (q.x + 0.5 * q.z), 2.0 * (q.y + 0.5 * q.z))
        })
        .collect();
    for m in &mut scene.materials {
        m.textures.base_color = Some(veach::TextureRef::new(0));
    }
    let r = Renderer::new(gpu(), &scene).unwrap();
    let (w, h, depth) = (16, 16, 5);
    let (pm, pv) = pt_reference(&r, w, h, depth, 4096);
    let no_skip = vec![false; (w * h) as usize];
    for (name, method, spp) in [
        ("textured bpt vs pt", Method::Bpt, 8),
        ("textured vpl vs pt", Method::Vpl, 4),
    ] {
        let cfg = RenderConfig {
            method,
            width: w,
            height: h,
            spp,
            max_depth: depth,
            vpl: veach::VplOptions {
                count: 256,
                ..Default::default()
            },
            sampler: veach::Sampler::Independent,
            ..Default::default()
        };
        let (bm, bv) = batched(&r, &cfg, 64);
        z_test(name, &bm, &bv, &pm, &pv, &no_skip);
    }
}
