//! Light tracing and bidirectional path tracing against the path tracer on lavapipe:
//! per-pixel z-tests on the Cornell box, and the point-light caustic that only the
//! light-tracing techniques can render.

use glam::Vec3;
use veach::gpu::SceneBuffers;
use veach::gpu::layout::{GpuFrame, GpuPathState};
use veach::scene::procedural::{quad, uv_sphere};
use veach::{Camera, Material, Method, PunctualLight, RenderConfig, Renderer, Scene};
use veach_tests::{
    batched, batched_from, cornell, gpu, pt_reference, run_test_kernel, z_test, z_test_with,
};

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
        ..Default::default()
    };
    let (lm, lv) = batched(&r, &cfg, 64);
    // The light itself is seen through s = 1, t = 1 (its sampled points connected to the
    // camera), so every pixel is compared.
    let no_skip = vec![false; (w * h) as usize];
    z_test("lt vs pt", &lm, &lv, &pm, &pv, &no_skip);
}

#[test]
fn bidirectional_converges_to_the_path_tracer_on_the_cornell_box() {
    let scene = cornell();
    let r = Renderer::new(gpu(), &scene).unwrap();
    let (w, h, depth) = (24, 24, 5);
    let (pm, pv) = pt_reference(&r, w, h, depth, 4096);
    let no_skip = vec![false; (w * h) as usize];
    for balance_heuristic in [false, true] {
        let cfg = RenderConfig {
            method: Method::Bpt,
            width: w,
            height: h,
            spp: 8,
            max_depth: depth,
            balance_heuristic,
            ..Default::default()
        };
        let (bm, bv) = batched(&r, &cfg, 64);
        z_test(
            if balance_heuristic {
                "bpt (balance) vs pt"
            } else {
                "bpt (power) vs pt"
            },
            &bm,
            &bv,
            &pm,
            &pv,
            &no_skip,
        );
    }
}

/// A glass sphere under a point light above a diffuse floor: the focused caustic under the
/// sphere is made of light → specular → specular → diffuse → camera paths, which a path tracer
/// cannot sample at all (its only chance is next-event estimation, blocked by the glass), but
/// light tracing and bidirectional path tracing connect the floor vertex to the camera.
fn caustic_scene() -> Scene {
    let mut s = Scene::new();
    let floor = s.add_material(Material::diffuse(Vec3::splat(0.8)));
    let glass = s.add_material(Material {
        base_color: Vec3::ONE,
        metallic: 0.0,
        roughness: 0.0,
        transmission: 1.0,
        ior: 1.5,
        volume: true,
        ..Default::default()
    });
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
/// camera-side ones (pt: the weights are computed from the set that is on).
#[test]
fn mis_weights_of_all_techniques_of_a_path_sum_to_one() {
    let mut scene = Scene::new();
    let m = scene.add_material(Material::diffuse(Vec3::ONE));
    let (p, t) = quad(Vec3::ZERO, Vec3::X, Vec3::Y);
    scene.add_mesh(&p, &[], &t, m).unwrap();
    let buffers = SceneBuffers::new(gpu(), &scene).unwrap();
    let n = 1u32 << 18;
    // bpt (all techniques) and pt (s = 0 and s = 1 only), power and balance heuristic.
    for techniques in [15u32, 15 | 32, 3, 3 | 32] {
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
            pad0: 0,
            pad1: 0,
            pad2: 0,
        };
        let out: Vec<GpuPathState> =
            run_test_kernel("test_mis", &buffers, &frame, n as usize, (n / 64, 1));
        let mut by_k = [0usize; 11];
        let mut with_delta = 0;
        let mut worst = 0.0f32;
        for (i, r) in out.iter().enumerate() {
            let [sum, count, k, deltas] = r.throughput;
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
/// the path tracer's image of that path length (pt with max depth k minus pt with max depth
/// k − 1, independent batches): image means within 4σ, on the Cornell box at 16×16.
#[test]
fn every_unweighted_technique_converges_to_the_path_tracer_per_path_length() {
    // The Cornell box with its light enlarged to most of the ceiling (4× in x, 4.5× in z,
    // radiance / 18): the techniques that must hit the light by chance (s = 0) then see it
    // often enough at these sample counts for the z-test's Gaussian assumption, and no floor
    // point sees only a sliver of it (where a technique that rarely finds the light reports 0
    // with a sample variance of 0).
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
    let centre = light_vertices
        .iter()
        .map(|&v| scene.positions[v as usize])
        .sum::<Vec3>()
        / light_vertices.len() as f32;
    for &v in &light_vertices {
        let p = &mut scene.positions[v as usize];
        *p = centre + (*p - centre) * Vec3::new(4.0, 1.0, 4.5);
    }
    for m in &mut scene.materials {
        m.emissive_strength /= 18.0;
    }
    let r = Renderer::new(gpu(), &scene).unwrap();
    let (w, h, depth) = (16u32, 16u32, 4u32);
    let n = (w * h) as usize;
    // Weighted techniques sum to the image.
    let cfg = RenderConfig {
        method: Method::Bpt,
        width: w,
        height: h,
        spp: 8,
        max_depth: depth,
        technique_depth: depth,
        seed: 3,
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
    // Per-length path-traced references from independent batches.
    let pt_batches = |max_depth: u32, seed: u32| {
        let cfg = RenderConfig {
            width: w,
            height: h,
            spp: 64,
            max_depth,
            ..Default::default()
        };
        batched_from(&r, &cfg, 32, seed)
    };
    let pt: Vec<_> = (1..=depth)
        .map(|k| pt_batches(k, 20_000 + 100 * k))
        .collect();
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
    let bf = f64::from(batches);
    let skip = vec![false; n];
    let mut tested = 0;
    for (ti, t) in out.film.techniques.iter().enumerate() {
        let k = t.s + t.t - 1;
        if k < 2 {
            continue;
        }
        let mean: Vec<[f64; 3]> = sums[ti].iter().map(|s| s.map(|v| v / bf)).collect();
        let var: Vec<[f64; 3]> = sqs[ti]
            .iter()
            .zip(&mean)
            .map(|(q, m)| {
                [0, 1, 2].map(|c| ((q[c] / bf - m[c] * m[c]) * bf / (bf - 1.0)).max(0.0) / bf)
            })
            .collect();
        let (hi, hv) = &pt[k as usize - 1];
        let (lo, lv) = &pt[k as usize - 2];
        let refm: Vec<[f64; 3]> = hi
            .iter()
            .zip(lo)
            .map(|(a, b)| [0, 1, 2].map(|c| a[c] - b[c]))
            .collect();
        let refv: Vec<[f64; 3]> = hv
            .iter()
            .zip(lv)
            .map(|(a, b)| [0, 1, 2].map(|c| a[c] + b[c]))
            .collect();
        // Image means are asserted; the per-pixel test is reported only. A technique alone
        // is a skewed estimator where it rarely samples the light: on the short block's face
        // the light-sampled pt value 0.0012 means BSDF sampling hits the light about once in
        // 500 samples, so a pixel often has no hit at all and a sample variance of 0, and the
        // connections' 1/d² near corners make heavy tails; 1-4% of the pixels of some
        // techniques then lie beyond 3.89σ though the images agree in the mean.
        let name = format!("unweighted (s={}, t={}) vs pt length {k}", t.s, t.t);
        z_test_with(&name, &mean, &var, &refm, &refv, &skip, false);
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
