//! Shared helpers of Veach's integration tests: the GPU context, CPU reference ray casting in
//! f64, and random sampling helpers.

use glam::{DVec3, Vec3};
use veach::gpu::GpuContext;
use veach::{RenderConfig, Renderer, Scene};

/// The GPU context of the calling test: one device per test thread (libtest runs each test
/// on a thread of its own), so that tests running at once do not share one queue. On
/// lavapipe with `LP_NUM_THREADS=0` (scripts/test.sh) a queue executes its work on its own
/// thread, and two tests use two cores instead of waiting for each other. Panics with the
/// fix when there is no adapter (CI installs lavapipe, so a missing adapter is a setup error,
/// not a skip).
pub fn gpu() -> &'static GpuContext {
    thread_local! {
        static CTX: std::cell::OnceCell<&'static GpuContext> = const { std::cell::OnceCell::new() };
    }
    CTX.with(|c| {
        *c.get_or_init(|| match GpuContext::new() {
            // Leaked: the process ends when its tests do (with LP_NUM_THREADS=0 a lavapipe
            // device keeps no thread pool).
            Ok(c) => {
                eprintln!("adapter: {}", c.adapter_summary());
                Box::leak(Box::new(c))
            }
            Err(e) => panic!("GPU tests need a Vulkan adapter: {e}"),
        })
    })
}

/// Whether [`gpu`] is lavapipe (llvmpipe), whose loop budget per shader invocation
/// (`Error::LoopLimit`) the tests of long traversals expect to meet.
pub fn is_lavapipe() -> bool {
    gpu().adapter_info.name.contains("llvmpipe")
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

/// ln Γ(x) for x > 0 (Lanczos, g = 7, n = 9; ~1e-15 relative).
fn ln_gamma(x: f64) -> f64 {
    const G: [f64; 9] = [
        0.999_999_999_999_809_9,
        676.520_368_121_885_1,
        -1_259.139_216_722_402_8,
        771.323_428_777_653_1,
        -176.615_029_162_140_6,
        12.507_343_278_686_905,
        -0.138_571_095_265_720_12,
        9.984_369_578_019_572e-6,
        1.505_632_735_149_311_6e-7,
    ];
    if x < 0.5 {
        let pi = std::f64::consts::PI;
        return (pi / (pi * x).sin()).ln() - ln_gamma(1.0 - x);
    }
    let x = x - 1.0;
    let mut a = G[0];
    let t = x + 7.5;
    for (i, g) in G.iter().enumerate().skip(1) {
        a += g / (x + i as f64);
    }
    0.5 * (2.0 * std::f64::consts::PI).ln() + (x + 0.5) * t.ln() - t + a.ln()
}

/// The regularized upper incomplete gamma function Q(a, x) = Γ(a, x) / Γ(a): by its series
/// for x < a + 1, else by its continued fraction (Numerical Recipes §6.2, modified Lentz).
pub fn gamma_q(a: f64, x: f64) -> f64 {
    if x <= 0.0 {
        return 1.0;
    }
    let ln_pre = a * x.ln() - x - ln_gamma(a);
    if x < a + 1.0 {
        let (mut ap, mut del) = (a, 1.0 / a);
        let mut sum = del;
        for _ in 0..100_000 {
            ap += 1.0;
            del *= x / ap;
            sum += del;
            if del.abs() < sum.abs() * 1e-15 {
                break;
            }
        }
        1.0 - sum * ln_pre.exp()
    } else {
        let tiny = 1e-300;
        let mut b = x + 1.0 - a;
        let mut c = 1.0 / tiny;
        let mut d = 1.0 / b;
        let mut h = d;
        for i in 1..100_000 {
            let an = -(i as f64) * (i as f64 - a);
            b += 2.0;
            d = an * d + b;
            if d.abs() < tiny {
                d = tiny;
            }
            c = b + an / c;
            if c.abs() < tiny {
                c = tiny;
            }
            d = 1.0 / d;
            let del = d * c;
            h *= del;
            if (del - 1.0).abs() < 1e-15 {
                break;
            }
        }
        ln_pre.exp() * h
    }
}

/// Pearson's statistic of `observed` against `expected` counts with the cells whose expected
/// count is below 5 pooled, in increasing order of expected count, until each pool reaches 5
/// (as Mitsuba's `ChiSquareTest` does). Returns (statistic, degrees of freedom, p-value) or an
/// error when samples landed in a cell of expected count 0.
pub fn pearson(observed: &[f64], expected: &[f64]) -> Result<(f64, usize, f64), String> {
    let mut idx: Vec<usize> = (0..observed.len()).collect();
    idx.sort_by(|&a, &b| expected[a].total_cmp(&expected[b]));
    let (mut chi2, mut cells) = (0.0, 0usize);
    let (mut pool_o, mut pool_e) = (0.0, 0.0);
    for &i in &idx {
        let (o, e) = (observed[i], expected[i]);
        if e <= 0.0 {
            if o > 0.0 {
                return Err(format!(
                    "{o} samples in cell {i} whose expected count is {e}"
                ));
            }
            continue;
        }
        pool_o += o;
        pool_e += e;
        if pool_e >= 5.0 {
            chi2 += (pool_o - pool_e) * (pool_o - pool_e) / pool_e;
            cells += 1;
            pool_o = 0.0;
            pool_e = 0.0;
        }
    }
    if pool_e > 0.0 {
        // A remainder below 5 can only be the whole table's: count it as one cell.
        chi2 += (pool_o - pool_e) * (pool_o - pool_e) / pool_e;
        cells += 1;
    }
    if cells < 2 {
        return Ok((chi2, 0, 1.0));
    }
    let dof = cells - 1;
    Ok((chi2, dof, gamma_q(dof as f64 / 2.0, chi2 / 2.0)))
}

/// The tests' own kernels (`tests/shaders/`), each a small entry point over the real WGSL
/// modules of the library: sampling routines and MIS weights, run on the GPU.
pub const TEST_KERNELS: &[(&str, &str)] = &[
    ("test_bsdf", include_str!("shaders/test_bsdf.wgsl")),
    (
        "test_environment",
        include_str!("shaders/test_environment.wgsl"),
    ),
    ("test_lights", include_str!("shaders/test_lights.wgsl")),
    ("test_mis", include_str!("shaders/test_mis.wgsl")),
    ("test_film", include_str!("shaders/test_film.wgsl")),
    ("test_grid", include_str!("shaders/test_grid.wgsl")),
    ("test_rng", include_str!("shaders/test_rng.wgsl")),
];

/// Test kernel `name` of [`TEST_KERNELS`], assembled with the library's shared modules.
pub fn test_kernel_source(name: &str) -> String {
    let (_, src) = TEST_KERNELS
        .iter()
        .find(|(n, _)| *n == name)
        .unwrap_or_else(|| panic!("no test kernel {name}"));
    veach::shader::assemble(name, src, &[("splat", "splat_f32")]).unwrap_or_else(|e| panic!("{e}"))
}

/// A compute-stage buffer binding of a test kernel's layout.
pub fn buffer_entry(binding: u32, ty: wgpu::BufferBindingType) -> wgpu::BindGroupLayoutEntry {
    wgpu::BindGroupLayoutEntry {
        binding,
        visibility: wgpu::ShaderStages::COMPUTE,
        ty: wgpu::BindingType::Buffer {
            ty,
            has_dynamic_offset: false,
            min_binding_size: None,
        },
        count: None,
    }
}

/// Runs a test kernel of [`TEST_KERNELS`] (entry `main`) with the scene bind group as group 0 and, as group 1, a
/// uniform `params` (binding 0) and a read-write storage buffer of `out_len` × `T` (binding 1);
/// returns the output. `groups` = (x, y) workgroup counts.
pub fn run_test_kernel<P: bytemuck::Pod, T: bytemuck::Pod>(
    kernel: &str,
    scene: &veach::gpu::SceneBuffers,
    params: &P,
    out_len: usize,
    groups: (u32, u32),
) -> Vec<T> {
    use wgpu::util::DeviceExt;
    let ctx = gpu();
    let src = test_kernel_source(kernel);
    veach::shader::validate(kernel, &src).unwrap();
    let dev = &ctx.device;
    let module = dev.create_shader_module(wgpu::ShaderModuleDescriptor {
        label: Some(kernel),
        source: wgpu::ShaderSource::Wgsl(src.into()),
    });
    let entry = buffer_entry;
    let layout = dev.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
        label: None,
        entries: &[
            entry(0, wgpu::BufferBindingType::Uniform),
            entry(1, wgpu::BufferBindingType::Storage { read_only: false }),
        ],
    });
    let pl = dev.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
        label: None,
        bind_group_layouts: &[Some(&scene.layout), Some(&layout)],
        immediate_size: 0,
    });
    let pipeline = dev.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
        label: Some(kernel),
        layout: Some(&pl),
        module: &module,
        entry_point: Some("main"),
        compilation_options: Default::default(),
        cache: None,
    });
    let ubuf = dev.create_buffer_init(&wgpu::util::BufferInitDescriptor {
        label: None,
        contents: bytemuck::bytes_of(params),
        usage: wgpu::BufferUsages::UNIFORM,
    });
    let out = dev.create_buffer(&wgpu::BufferDescriptor {
        label: None,
        size: (out_len * std::mem::size_of::<T>()).max(16) as u64,
        usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC,
        mapped_at_creation: false,
    });
    let bg = dev.create_bind_group(&wgpu::BindGroupDescriptor {
        label: None,
        layout: &layout,
        entries: &[
            wgpu::BindGroupEntry {
                binding: 0,
                resource: ubuf.as_entire_binding(),
            },
            wgpu::BindGroupEntry {
                binding: 1,
                resource: out.as_entire_binding(),
            },
        ],
    });
    let mut enc = dev.create_command_encoder(&Default::default());
    {
        let mut pass = enc.begin_compute_pass(&Default::default());
        pass.set_pipeline(&pipeline);
        pass.set_bind_group(0, &scene.bind_group, &[]);
        pass.set_bind_group(1, &bg, &[]);
        pass.dispatch_workgroups(groups.0, groups.1, 1);
    }
    ctx.queue.submit([enc.finish()]);
    let mut v: Vec<T> = ctx.read_buffer(&out).unwrap();
    v.truncate(out_len);
    v
}

// ---- Statistical comparison of renders ----

/// Rec. 709 luminance of an rgb value.
pub fn luminance(p: &[f64; 3]) -> f64 {
    0.2126 * p[0] + 0.7152 * p[1] + 0.0722 * p[2]
}

/// The variance of [`luminance`] of independent channels with variances `v`.
pub fn luminance_variance(v: &[f64; 3]) -> f64 {
    0.2126f64.powi(2) * v[0] + 0.7152f64.powi(2) * v[1] + 0.0722f64.powi(2) * v[2]
}

/// Per-pixel mean and variance of the mean over `batches` independent renders (seeds 1000 +
/// k) of `cfg.spp` samples each: the splatting estimators have no per-pixel variance of their
/// own.
pub fn batched(r: &Renderer, cfg: &RenderConfig, batches: u32) -> (Vec<[f64; 3]>, Vec<[f64; 3]>) {
    batched_from(r, cfg, batches, 1000)
}

/// [`batched`] with the seeds starting at `first_seed`.
pub fn batched_from(
    r: &Renderer,
    cfg: &RenderConfig,
    batches: u32,
    first_seed: u32,
) -> (Vec<[f64; 3]>, Vec<[f64; 3]>) {
    let n = (cfg.width * cfg.height) as usize;
    let mut sum = vec![[0.0f64; 3]; n];
    let mut sq = vec![[0.0f64; 3]; n];
    for k in 0..batches {
        let out = r
            .render(&RenderConfig {
                seed: first_seed + k,
                ..cfg.clone()
            })
            .unwrap();
        assert_eq!(out.film.mean.non_finite_pixels(), 0);
        assert_eq!(out.stats.nan_samples_discarded, 0);
        for (i, p) in out.film.mean.pixels.iter().enumerate() {
            for c in 0..3 {
                let v = f64::from(p[c]);
                sum[i][c] += v;
                sq[i][c] += v * v;
            }
        }
    }
    mean_and_variance(&sum, &sq, batches)
}

/// Per-pixel mean of `batches` batch values from their sums and sums of squares, and the
/// variance of that mean (the unbiased batch variance over the number of batches).
pub fn mean_and_variance(
    sum: &[[f64; 3]],
    sq: &[[f64; 3]],
    batches: u32,
) -> (Vec<[f64; 3]>, Vec<[f64; 3]>) {
    let b = f64::from(batches);
    let mean: Vec<[f64; 3]> = sum.iter().map(|s| s.map(|v| v / b)).collect();
    let var = sq
        .iter()
        .zip(&mean)
        .map(|(q, m)| [0, 1, 2].map(|c| ((q[c] / b - m[c] * m[c]) * b / (b - 1.0)).max(0.0) / b))
        .collect();
    (mean, var)
}

/// Smooth, clear glass of ior 1.5 (a solid: refracting, not thin-walled) that absorbs
/// nothing: white base colour, transmission 1.
pub fn clear_glass() -> veach::Material {
    veach::Material {
        base_color: glam::Vec3::ONE,
        metallic: 0.0,
        roughness: 0.0,
        transmission: 1.0,
        ior: 1.5,
        volume: true,
        ..Default::default()
    }
}

/// The default scene, the Cornell box of `assets/scenes/cornell-box.gltf`.
pub fn cornell() -> Scene {
    Scene::from_gltf(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../assets/scenes/cornell-box.gltf"
    ))
    .unwrap()
}

/// Pixels whose footprint (an 8×8 grid of primary rays, traced on the CPU by
/// `brute_force_closest`) sees more than one plane: where two surfaces meet in a pixel, a connection
/// (s ≥ 2, t = 2) can join points on both arbitrarily close to the edge, and its G = cos·cos/d²
/// has infinite variance over the pixel (∫ G² over the wall near a floor point at distance x
/// from the edge grows as 1/x², and ∫ dx/x² diverges), so no z-test applies there.
pub fn pixels_seeing_more_than_one_plane(scene: &Scene, w: u32, h: u32) -> Vec<bool> {
    let cam = &scene.camera;
    let eye = cam.world_from_camera.transform_point3(Vec3::ZERO);
    let tan = (cam.yfov * 0.5).tan();
    let aspect = w as f32 / h as f32;
    let plane_of = |tri: &[u32; 3]| {
        let [a, b, c] = tri.map(|v| scene.positions[v as usize]);
        let n = (b - a).cross(c - a).normalize();
        (n, n.dot(a))
    };
    let hit = |dir: Vec3| {
        brute_force_closest(scene, eye, dir, f32::MAX)
            .map(|h| plane_of(&scene.triangles[h.prim as usize]))
    };
    let same = |a: (Vec3, f32), b: (Vec3, f32)| a.0.dot(b.0) > 0.999 && (a.1 - b.1).abs() < 1e-3;
    (0..w * h)
        .map(|i| {
            let (px, py) = ((i % w) as f32, (i / w) as f32);
            let mut first = None;
            for j in 0..64 {
                let fx = px + ((j % 8) as f32 + 0.5) / 8.0;
                let fy = py + ((j / 8) as f32 + 0.5) / 8.0;
                let ndc = (2.0 * fx / w as f32 - 1.0, 1.0 - 2.0 * fy / h as f32);
                let d_cam = Vec3::new(ndc.0 * tan * aspect, ndc.1 * tan, -1.0);
                let dir = cam.world_from_camera.transform_vector3(d_cam).normalize();
                let Some(plane) = hit(dir) else { continue };
                match first {
                    None => first = Some(plane),
                    Some(f) if !same(f, plane) => return true,
                    _ => {}
                }
            }
            false
        })
        .collect()
}

/// Per-pixel z-test of luminance (one test per pixel, so a pixel passes or fails once): a pixel
/// passes at |z| ≤ 3.89 (two-sided α = 1e-4); ≥ 99% must pass and every |z| ≤ 5, and the image
/// means must agree within 4σ. Under Gaussian errors with batch variances (Student's t with
/// 31-63 dof) P(|z| > 3.89) ≈ 0.03% and P(|z| > 5) ≈ 5e-6 per pixel; the estimators' heavy
/// tails (connections and NEE near corners, 1/d²) make the batch variances noisy and put
/// about 1% of the pixels beyond 3.29σ in practice, hence the stricter per-pixel α.
pub fn z_test(
    name: &str,
    a: &[[f64; 3]],
    va: &[[f64; 3]],
    b: &[[f64; 3]],
    vb: &[[f64; 3]],
    skip: &[bool],
) {
    z_test_with(name, a, va, b, vb, skip, true)
}

/// [`z_test`]; with `per_pixel` false only the image means are asserted (the per-pixel
/// statistics are printed).
pub fn z_test_with(
    name: &str,
    a: &[[f64; 3]],
    va: &[[f64; 3]],
    b: &[[f64; 3]],
    vb: &[[f64; 3]],
    skip: &[bool],
    per_pixel: bool,
) {
    let lum = luminance;
    let lum_var = luminance_variance;
    let mut compared = 0;
    let mut failed = 0;
    let mut worst: f64 = 0.0;
    let (mut sum_d, mut sum_var) = (0.0, 0.0);
    let mut zs = vec![0.0; a.len()];
    for i in 0..a.len() {
        if skip[i] {
            continue;
        }
        let var = lum_var(&va[i]) + lum_var(&vb[i]);
        let d = lum(&a[i]) - lum(&b[i]);
        sum_d += d;
        sum_var += var;
        if var <= 0.0 {
            assert!(
                d.abs() < 1e-6,
                "{name}: pixel {i} differs ({d}) with zero variance"
            );
            continue;
        }
        let z = d / var.sqrt();
        zs[i] = z;
        compared += 1;
        worst = worst.max(z.abs());
        if z.abs() > 3.89 {
            failed += 1;
            if std::env::var("VEACH_DEBUG_Z").is_ok() {
                eprintln!(
                    "  pixel {i}: z {z:.2}: {:.5} ± {:.5} vs {:.5} ± {:.5}",
                    lum(&a[i]),
                    lum_var(&va[i]).sqrt(),
                    lum(&b[i]),
                    lum_var(&vb[i]).sqrt()
                );
            }
        }
    }
    // The image mean (pixels independent): a systematic bias too small for single pixels shows
    // here.
    let z_mean = sum_d / sum_var.sqrt().max(1e-30);
    eprintln!(
        "{name}: {compared} pixels, {failed} beyond 3.89σ, worst |z| {worst:.2}, image-mean z {z_mean:.2}"
    );
    let fails = z_mean.abs() > 4.0
        || (per_pixel && (compared <= a.len() / 2 || failed * 100 > compared || worst > 5.0));
    let saved = if fails {
        let side = (a.len() as f64).sqrt() as u32;
        save_failure(name, (side, side), a, b, &zs)
    } else {
        String::new()
    };
    assert!(
        z_mean.abs() <= 4.0,
        "{name}: the image means differ by {z_mean:.2}σ {saved}"
    );
    if !per_pixel {
        return;
    }
    assert!(
        compared > a.len() / 2,
        "{name}: only {compared} pixels compared {saved}"
    );
    assert!(
        failed * 100 <= compared,
        "{name}: {failed} of {compared} pixels fail the z-test {saved}"
    );
    assert!(worst <= 5.0, "{name}: a pixel is {worst:.2}σ off {saved}");
}

/// The path-traced reference: 32 batches (seeds apart from the other methods') of spp / 32,
/// with the batch variance, like the methods it is compared with. Independent samples, so
/// that the methods of the default sampler (sobol) are compared with a reference of the
/// other.
pub fn pt_reference(
    r: &Renderer,
    w: u32,
    h: u32,
    max_depth: u32,
    spp: u32,
) -> (Vec<[f64; 3]>, Vec<[f64; 3]>) {
    let cfg = RenderConfig {
        width: w,
        height: h,
        spp: spp / 32,
        max_depth,
        seed: 0,
        sampler: veach::Sampler::Independent,
        ..Default::default()
    };
    batched_from(r, &cfg, 32, 90_000)
}

/// Writes a failing image comparison's images under `target/test-failures/<name>/` (or
/// `$CARGO_TARGET_DIR/test-failures/`), as Mitsuba's render tests do: the test image, the
/// reference and the z-map (|z| per pixel, in standard errors, grey), each as EXR (linear) and
/// PNG, and returns a line naming them for the panic message. `w` × `h` is the image's size;
/// a list of pixels that is not an image (a masked subset) is written as one row.
pub fn save_failure(
    name: &str,
    (w, h): (u32, u32),
    image: &[[f64; 3]],
    reference: &[[f64; 3]],
    z: &[f64],
) -> String {
    let (w, h) = if (w * h) as usize == image.len() {
        (w, h)
    } else {
        (image.len() as u32, 1)
    };
    let target = std::env::var("CARGO_TARGET_DIR")
        .map(std::path::PathBuf::from)
        .unwrap_or_else(|_| std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../target"));
    let slug: String = name
        .chars()
        .map(|c| if c.is_ascii_alphanumeric() { c } else { '-' })
        .collect();
    let dir = target.join("test-failures").join(slug);
    if std::fs::create_dir_all(&dir).is_err() {
        return format!("(could not create {})", dir.display());
    }
    let to_image = |px: &mut dyn Iterator<Item = [f32; 3]>| {
        let mut img = veach::Image::new(w, h);
        for (d, s) in img.pixels.iter_mut().zip(px) {
            *d = s;
        }
        img
    };
    let f32s = |v: &[[f64; 3]]| v.iter().map(|p| p.map(|c| c as f32)).collect::<Vec<_>>();
    let images = [
        ("image", to_image(&mut f32s(image).into_iter())),
        ("reference", to_image(&mut f32s(reference).into_iter())),
        ("z", to_image(&mut z.iter().map(|&v| [v.abs() as f32; 3]))),
    ];
    for (what, img) in &images {
        // PNGs: the images at an exposure that maps the reference's mean to mid-grey, the
        // z-map with 5σ white.
        let mean = reference.iter().flatten().sum::<f64>() / (3 * reference.len().max(1)) as f64;
        let exposure = if *what == "z" {
            0.2
        } else {
            (0.18 / mean.max(1e-12)) as f32
        };
        let _ = img.save(dir.join(format!("{what}.exr")), 1.0);
        let _ = img.save(dir.join(format!("{what}.png")), exposure);
    }
    format!("(image, reference and z-map in {})", dir.display())
}

/// Whether `f` holds for any pixel of the 3×3 neighbourhood (itself included, clipped to the
/// image) of pixel `i` of a `w`×`h` image, `f` taking row-major pixel indices.
pub fn any_neighbour(w: u32, h: u32, i: usize, f: impl Fn(usize) -> bool) -> bool {
    let (x, y) = ((i as u32 % w) as i32, (i as u32 / w) as i32);
    (-1..=1).any(|dy| {
        (-1..=1).any(|dx| {
            let (nx, ny) = (x + dx, y + dy);
            (0..w as i32).contains(&nx)
                && (0..h as i32).contains(&ny)
                && f((ny as u32 * w + nx as u32) as usize)
        })
    })
}

/// A closed sphere whose inside faces emit `le` and reflect diffusely with albedo ρ, seen
/// from its centre. Every path of length j + 1 carries Le ρ^j, so the pixel value with max
/// depth k is Le Σ_{j<k} ρ^j. Flat facets (unshared vertices, generated normals = geometric
/// normals): smooth shading normals would make the BSDF lose energy at the facets and spoil
/// the closed form.
pub fn furnace(albedo: glam::Vec3, le: glam::Vec3) -> Scene {
    use glam::Vec3;
    let mut s = Scene::new();
    let m = s.add_material(veach::Material::emissive(albedo, le));
    let (p, _, t) = veach::scene::procedural::uv_sphere(Vec3::ZERO, 1.0, 12, 24);
    let soup: Vec<Vec3> = t
        .iter()
        .flat_map(|t| [p[t[0] as usize], p[t[2] as usize], p[t[1] as usize]])
        .collect();
    let tris: Vec<[u32; 3]> = (0..t.len() as u32)
        .map(|i| [3 * i, 3 * i + 1, 3 * i + 2])
        .collect();
    s.add_mesh(&soup, &[], &tris, m).unwrap();
    s.camera = veach::Camera::look_at(Vec3::ZERO, Vec3::new(0.3, 0.1, -1.0), Vec3::Y, 1.2);
    s
}

/// An environment of a smooth sky (brighter and bluer towards the zenith, dim below the
/// horizon) and a sharp sun (a 2 × 2 texel block 400 times brighter), 64 × 32 texels, turned
/// by 30° about +Y: what the environment tests sample and render under.
pub fn sun_and_sky() -> veach::Environment {
    let (w, h) = (64u32, 32u32);
    let mut px = Vec::with_capacity((w * h) as usize);
    for j in 0..h {
        for i in 0..w {
            let v = (j as f32 + 0.5) / h as f32;
            let u = (i as f32 + 0.5) / w as f32;
            let sky = if v < 0.5 {
                Vec3::new(0.3, 0.5, 0.9) * (1.2 - v) + Vec3::splat(0.1 * u)
            } else {
                Vec3::splat(0.05)
            };
            let sun = (20..22).contains(&i) && (9..11).contains(&j);
            px.push(if sun {
                Vec3::new(400.0, 380.0, 300.0)
            } else {
                sky
            });
        }
    }
    let mut env = veach::Environment::from_pixels(w, h, px).unwrap();
    env.rotation_degrees = 30.0;
    env
}

/// The Khronos glTF sample models kept in `assets/khronos/` (their `glTF-Embedded` variants,
/// with their licence notes beside them).
pub const KHRONOS_ASSETS: &[&str] = &["BoxVertexColors", "TextureCoordinateTest"];

/// The path of Khronos sample model `name` (one of [`KHRONOS_ASSETS`]).
pub fn khronos_asset(name: &str) -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../assets/khronos")
        .join(name)
        .join(format!("{name}.gltf"))
}
