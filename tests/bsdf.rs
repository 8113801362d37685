//! The material BSDF (`shaders/shared/bsdf.wgsl`) tested through the real WGSL code on lavapipe,
//! via the test kernel `shaders/kernels/test_bsdf.wgsl`: the distribution of `bsdf_sample`
//! against `bsdf_pdf` (Pearson chi-square), the consistency of the sampled pdf and weight with
//! `bsdf_pdf` and `bsdf_eval`, the pdf's total mass, `bsdf_eval` against the glTF formulas in
//! f64, energy (white furnace), the delta lobes (mirror, exact Fresnel, Snell, thin-walled,
//! total internal reflection), the delta classification, finiteness on corner cases,
//! chi-square tests of the warps of `shaders/shared/sampling.wgsl`, and the sobol sampler of
//! `shaders/shared/rng.wgsl` (its nets, and chi-square tests of its randomisation, through
//! `tests/shaders/test_rng.wgsl`).
//!
//! Statistical tolerances: every chi-square test of a lobe, warp or the chi-square code is run
//! at a family-wise significance of 1 %,
//! split over the configurations by Šidák's correction; every mean is compared within 3
//! standard errors (a 0.27 % two-sided false-alarm rate per comparison under the central limit
//! theorem); the sobol sampler's chi-square tables are each run at p > 1e-4 (six tables). The
//! random streams are fixed (seeded), so a test that passes keeps passing: the significance
//! levels are what a changed implementation that is still correct risks.

use bytemuck::{Pod, Zeroable};
use glam::{DVec3, Vec3};
use std::sync::OnceLock;
use veach::Material;
use veach::gpu::layout::GpuMaterial;
use veach_tests::{Pcg, gamma_q, gpu, pearson};
use wgpu::util::DeviceExt;

const WORKGROUP: u32 = 64;
const TASK_SAMPLE: u32 = 0;
const TASK_EVAL: u32 = 1;
const TASK_PAIRS: u32 = 2;
const TASK_WARPS: u32 = 3;
const RADIANCE: u32 = 0;
const IMPORTANCE: u32 = 1;
const DELTA: u32 = 1;
const TRANSMISSION: u32 = 2;
const IS_DELTA: u32 = 1 << 8;
const HAS_DELTA: u32 = 1 << 9;

/// The kernel's uniform (WGSL `BsdfTestParams` in `test_bsdf.wgsl`; checked against naga's
/// reflection by `kernel_params_match_wgsl_layout`).
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable)]
struct BsdfTestParams {
    material: GpuMaterial,
    wo: [f32; 4],
    n: [f32; 4],
    mode: u32,
    count: u32,
    seed: u32,
    task: u32,
    row_pitch: u32,
    pad0: u32,
    pad1: u32,
    pad2: u32,
}

/// The BSDF kernel, compiled once per test binary on the device of the test that first needs
/// it; every dispatch goes to that device (`gpu()` is one device per test thread).
struct Harness {
    ctx: &'static veach::gpu::GpuContext,
    layout: wgpu::BindGroupLayout,
    pipeline: wgpu::ComputePipeline,
}

fn entry(binding: u32, ty: wgpu::BufferBindingType) -> wgpu::BindGroupLayoutEntry {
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

fn harness() -> &'static Harness {
    static H: OnceLock<Harness> = OnceLock::new();
    H.get_or_init(|| {
        let ctx = gpu();
        let src = veach_tests::test_kernel_source("test_bsdf");
        if let Err(e) = veach::shader::validate("test_bsdf", &src) {
            panic!("{e}");
        }
        let dev = &ctx.device;
        let module = dev.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("test_bsdf"),
            source: wgpu::ShaderSource::Wgsl(src.into()),
        });
        let layout = dev.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("test_bsdf"),
            entries: &[
                entry(0, wgpu::BufferBindingType::Uniform),
                entry(1, wgpu::BufferBindingType::Storage { read_only: true }),
                entry(2, wgpu::BufferBindingType::Storage { read_only: false }),
            ],
        });
        let pl = dev.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("test_bsdf"),
            bind_group_layouts: &[Some(&layout)],
            immediate_size: 0,
        });
        let pipeline = dev.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
            label: Some("test_bsdf"),
            layout: Some(&pl),
            module: &module,
            entry_point: Some("main"),
            compilation_options: Default::default(),
            cache: None,
        });
        ctx.check().unwrap();
        Harness {
            ctx,
            layout,
            pipeline,
        }
    })
}

/// One BSDF query: a material at a shading normal, seen from wo.
#[derive(Clone, Debug)]
struct Setup {
    name: String,
    material: Material,
    n: Vec3,
    wo: Vec3,
    mode: u32,
}

impl Setup {
    /// wo at cos θ = `cos` from n (negative: on the back) and azimuth `phi` in n's frame.
    fn new(name: &str, material: Material, n: Vec3, cos: f32, phi: f32) -> Self {
        let n = n.normalize();
        let (t, b) = n.any_orthonormal_pair();
        let s = (1.0 - cos * cos).max(0.0).sqrt();
        let wo = (t * (s * phi.cos()) + b * (s * phi.sin()) + n * cos).normalize();
        Setup {
            name: name.into(),
            material,
            n,
            wo,
            mode: RADIANCE,
        }
    }

    fn mode(mut self, mode: u32) -> Self {
        self.mode = mode;
        self
    }
}

/// Runs the kernel: `count` items, `per_item` vec4 outputs each.
fn dispatch(
    setup: &Setup,
    task: u32,
    count: usize,
    seed: u32,
    dirs: &[[f32; 4]],
    per_item: usize,
) -> Vec<[f32; 4]> {
    dispatch_aux(setup, task, count, seed, dirs, per_item, 0.0)
}

/// [`dispatch`] with `aux` in `params.wo.w` (the cone's cos θmax of task 3).
fn dispatch_aux(
    setup: &Setup,
    task: u32,
    count: usize,
    seed: u32,
    dirs: &[[f32; 4]],
    per_item: usize,
    aux: f32,
) -> Vec<[f32; 4]> {
    let h = harness();
    let ctx = h.ctx;
    let count32 = u32::try_from(count).unwrap();
    let groups = count32.div_ceil(WORKGROUP).max(1);
    let max_x = ctx.limits.max_compute_workgroups_per_dimension.max(1);
    let gx = groups.min(max_x);
    let gy = groups.div_ceil(gx);
    let params = BsdfTestParams {
        material: GpuMaterial::from(&setup.material),
        wo: [setup.wo.x, setup.wo.y, setup.wo.z, aux],
        n: [setup.n.x, setup.n.y, setup.n.z, 0.0],
        mode: setup.mode,
        count: count32,
        seed,
        task,
        row_pitch: gx * WORKGROUP,
        pad0: 0,
        pad1: 0,
        pad2: 0,
    };
    let dev = &ctx.device;
    let params_buf = dev.create_buffer_init(&wgpu::util::BufferInitDescriptor {
        label: Some("bsdf params"),
        contents: bytemuck::bytes_of(&params),
        usage: wgpu::BufferUsages::UNIFORM,
    });
    let dummy = [[0.0f32; 4]];
    let dirs = if dirs.is_empty() { &dummy[..] } else { dirs };
    let dirs_buf = dev.create_buffer_init(&wgpu::util::BufferInitDescriptor {
        label: Some("bsdf dirs"),
        contents: bytemuck::cast_slice(dirs),
        usage: wgpu::BufferUsages::STORAGE,
    });
    let out = dev.create_buffer(&wgpu::BufferDescriptor {
        label: Some("bsdf out"),
        size: (count.max(1) * per_item * 16) as u64,
        usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC,
        mapped_at_creation: false,
    });
    let bind_group = dev.create_bind_group(&wgpu::BindGroupDescriptor {
        label: Some("test_bsdf"),
        layout: &h.layout,
        entries: &[
            wgpu::BindGroupEntry {
                binding: 0,
                resource: params_buf.as_entire_binding(),
            },
            wgpu::BindGroupEntry {
                binding: 1,
                resource: dirs_buf.as_entire_binding(),
            },
            wgpu::BindGroupEntry {
                binding: 2,
                resource: out.as_entire_binding(),
            },
        ],
    });
    let mut enc = dev.create_command_encoder(&Default::default());
    {
        let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
            label: Some("test_bsdf"),
            timestamp_writes: None,
        });
        pass.set_pipeline(&h.pipeline);
        pass.set_bind_group(0, &bind_group, &[]);
        pass.dispatch_workgroups(gx, gy, 1);
    }
    ctx.queue.submit([enc.finish()]);
    let mut v: Vec<[f32; 4]> = ctx.read_buffer(&out).unwrap();
    v.truncate(count * per_item);
    v
}

/// One output of `bsdf_sample` (task 0).
#[derive(Clone, Copy, Debug)]
struct Sample {
    wi: Vec3,
    pdf: f32,
    weight: Vec3,
    /// `bsdf_pdf(wi)` re-evaluated (0 for delta and failed samples).
    pdf_eval: f32,
    /// `bsdf_eval(wi) · |n·wi| / pdf` (0 for delta and failed samples).
    eval_weight: Vec3,
    flags: u32,
}

impl Sample {
    fn ok(&self) -> bool {
        self.pdf > 0.0
    }
    fn delta(&self) -> bool {
        self.flags & DELTA != 0
    }
    fn non_delta(&self) -> bool {
        self.ok() && !self.delta()
    }
}

fn v3(a: [f32; 4]) -> Vec3 {
    Vec3::new(a[0], a[1], a[2])
}

/// `count` samples of `bsdf_sample` for `setup`, in dispatches of at most 2^19 whose rng
/// streams are (index, seed · 4099 + dispatch).
fn sample(setup: &Setup, count: usize, seed: u32) -> Vec<Sample> {
    let chunk = 1 << 19;
    let mut out = Vec::with_capacity(count);
    for (k, start) in (0..count).step_by(chunk).enumerate() {
        let len = chunk.min(count - start);
        let stream = seed.wrapping_mul(4099).wrapping_add(k as u32);
        out.extend(
            dispatch(setup, TASK_SAMPLE, len, stream, &[], 3)
                .chunks_exact(3)
                .map(|c| Sample {
                    wi: v3(c[0]),
                    pdf: c[0][3],
                    weight: v3(c[1]),
                    pdf_eval: c[1][3],
                    eval_weight: v3(c[2]),
                    flags: c[2][3].to_bits(),
                }),
        );
    }
    out
}

/// (`bsdf_eval(wi)`, `bsdf_pdf(wi)`) for each wi, in chunks of at most 2^20 directions.
fn evaluate(setup: &Setup, dirs: &[Vec3]) -> Vec<(Vec3, f32)> {
    let mut out = Vec::with_capacity(dirs.len());
    for chunk in dirs.chunks(1 << 20) {
        let d: Vec<[f32; 4]> = chunk.iter().map(|w| [w.x, w.y, w.z, 0.0]).collect();
        out.extend(
            dispatch(setup, TASK_EVAL, chunk.len(), 0, &d, 1)
                .into_iter()
                .map(|r| (v3(r), r[3])),
        );
    }
    out
}

// ---- materials ----

fn lambert(base: Vec3) -> Material {
    Material::diffuse(base)
}

fn dielectric(base: Vec3, roughness: f32) -> Material {
    Material {
        base_color: base,
        metallic: 0.0,
        roughness,
        ..Default::default()
    }
}

fn metal(base: Vec3, roughness: f32) -> Material {
    Material {
        base_color: base,
        metallic: 1.0,
        roughness,
        ..Default::default()
    }
}

fn glass(ior: f32, roughness: f32, thin: bool) -> Material {
    Material {
        base_color: Vec3::ONE,
        metallic: 0.0,
        roughness,
        ior,
        transmission: 1.0,
        volume: !thin,
        ..Default::default()
    }
}

// ---- CPU references (f64) ----

fn schlick(f0: DVec3, c: f64) -> DVec3 {
    f0 + (DVec3::ONE - f0) * (1.0 - c).clamp(0.0, 1.0).powi(5)
}

/// Exact unpolarised Fresnel reflectance (Born & Wolf), cos_i ≥ 0 on the incident side,
/// eta = η_t / η_i.
fn fresnel_exact(cos_i: f64, eta: f64) -> f64 {
    let sin2_t = (1.0 - cos_i * cos_i).max(0.0) / (eta * eta);
    if sin2_t >= 1.0 {
        return 1.0;
    }
    let cos_t = (1.0 - sin2_t).sqrt();
    let rs = (cos_i - eta * cos_t) / (cos_i + eta * cos_t);
    let rp = (eta * cos_i - cos_t) / (eta * cos_i + cos_t);
    0.5 * (rs * rs + rp * rp)
}

fn reflect(wo: DVec3, n: DVec3) -> DVec3 {
    2.0 * wo.dot(n) * n - wo
}

const THETA_BINS: usize = 16;
const PHI_BINS: usize = 32;

/// The (θ, φ) bin of w in the spherical coordinates of n's frame (θ from n).
fn bin_of(w: Vec3, n: Vec3) -> usize {
    let (t, b) = n.any_orthonormal_pair();
    let (w, t, b, n) = (w.as_dvec3(), t.as_dvec3(), b.as_dvec3(), n.as_dvec3());
    let theta = w.dot(n).clamp(-1.0, 1.0).acos();
    let phi = w.dot(b).atan2(w.dot(t)).rem_euclid(std::f64::consts::TAU);
    let it = ((theta / std::f64::consts::PI * THETA_BINS as f64) as usize).min(THETA_BINS - 1);
    let ip = ((phi / std::f64::consts::TAU * PHI_BINS as f64) as usize).min(PHI_BINS - 1);
    it * PHI_BINS + ip
}

/// A rectangle in (z = cos θ, φ), where dω = dz dφ.
#[derive(Clone, Copy, Debug)]
struct Cell {
    z: [f64; 2],
    phi: [f64; 2],
    bin: usize,
    depth: u32,
    coarse: f64,
}

impl Cell {
    fn split(&self) -> [Cell; 4] {
        let zm = 0.5 * (self.z[0] + self.z[1]);
        let pm = 0.5 * (self.phi[0] + self.phi[1]);
        let c = |z: [f64; 2], phi: [f64; 2]| Cell {
            z,
            phi,
            depth: self.depth + 1,
            coarse: 0.0,
            ..*self
        };
        [
            c([self.z[0], zm], [self.phi[0], pm]),
            c([zm, self.z[1]], [self.phi[0], pm]),
            c([self.z[0], zm], [pm, self.phi[1]]),
            c([zm, self.z[1]], [pm, self.phi[1]]),
        ]
    }
}

/// 3-point Gauss–Legendre nodes and weights on [-1, 1] (exact for degree 5).
const GL3: [(f64, f64); 3] = [
    (-0.774_596_669_241_483_4, 5.0 / 9.0),
    (0.0, 8.0 / 9.0),
    (0.774_596_669_241_483_4, 5.0 / 9.0),
];

/// The 3×3 Gauss–Legendre estimates of ∫ pdf dω over each cell, on the GPU.
fn cell_integrals(setup: &Setup, cells: &[Cell]) -> Vec<f64> {
    let (t, b) = setup.n.any_orthonormal_pair();
    let (t, b, n) = (t.as_dvec3(), b.as_dvec3(), setup.n.as_dvec3());
    let mut dirs = Vec::with_capacity(cells.len() * 9);
    for c in cells {
        let (zc, zh) = (0.5 * (c.z[0] + c.z[1]), 0.5 * (c.z[1] - c.z[0]));
        let (pc, ph) = (0.5 * (c.phi[0] + c.phi[1]), 0.5 * (c.phi[1] - c.phi[0]));
        for (xz, _) in GL3 {
            for (xp, _) in GL3 {
                let z = zc + zh * xz;
                let phi = pc + ph * xp;
                let r = (1.0 - z * z).max(0.0).sqrt();
                let d = t * (r * phi.cos()) + b * (r * phi.sin()) + n * z;
                dirs.push(d.as_vec3());
            }
        }
    }
    let vals = evaluate(setup, &dirs);
    cells
        .iter()
        .enumerate()
        .map(|(i, c)| {
            let area = 0.25 * (c.z[1] - c.z[0]) * (c.phi[1] - c.phi[0]);
            let mut s = 0.0;
            for (a, (_, wz)) in GL3.iter().enumerate() {
                for (k, (_, wp)) in GL3.iter().enumerate() {
                    s += wz * wp * f64::from(vals[i * 9 + a * 3 + k].1);
                }
            }
            area * s
        })
        .collect()
}

/// ∫ bsdf_pdf dω over every (θ, φ) bin of the full sphere, by adaptive cubature: a cell's 3×3
/// Gauss–Legendre estimate is compared with the sum over its four quarters; cells that differ
/// by more than 1e-4 relative (+1e-9 absolute) are split, down to 2^-12 of a bin. The expected
/// counts' integration error is then far below their Poisson noise (1e-4 relative of a bin's
/// count n is below √n / 30 for n < 10^5).
fn integrate_bins(setup: &Setup) -> Vec<f64> {
    let dt = std::f64::consts::PI / THETA_BINS as f64;
    let dp = std::f64::consts::TAU / PHI_BINS as f64;
    let mut cells: Vec<Cell> = (0..THETA_BINS * PHI_BINS)
        .map(|bin| {
            let (it, ip) = (bin / PHI_BINS, bin % PHI_BINS);
            Cell {
                z: [((it + 1) as f64 * dt).cos(), (it as f64 * dt).cos()],
                phi: [ip as f64 * dp, (ip + 1) as f64 * dp],
                bin,
                depth: 0,
                coarse: 0.0,
            }
        })
        .collect();
    let coarse = cell_integrals(setup, &cells);
    for (c, v) in cells.iter_mut().zip(coarse) {
        c.coarse = v;
    }
    let mut bins = vec![0.0; THETA_BINS * PHI_BINS];
    while !cells.is_empty() {
        let children: Vec<Cell> = cells.iter().flat_map(|c| c.split()).collect();
        let vals = cell_integrals(setup, &children);
        let mut next = Vec::new();
        for (i, c) in cells.iter().enumerate() {
            let fine: f64 = vals[4 * i..4 * i + 4].iter().sum();
            if (fine - c.coarse).abs() <= 1e-4 * fine.abs() + 1e-9 || c.depth >= 12 {
                bins[c.bin] += fine;
            } else {
                for (k, mut ch) in c.split().into_iter().enumerate() {
                    ch.coarse = vals[4 * i + k];
                    next.push(ch);
                }
            }
        }
        assert!(
            next.len() < 1 << 18,
            "{}: adaptive integration does not converge",
            setup.name
        );
        cells = next;
    }
    bins
}

// ---- the chi-square configurations, sampled and integrated once per test binary ----

/// Samples per chi-square configuration.
const CHI2_SAMPLES: usize = 1 << 20;

/// What the chi-square, consistency and mass tests need of one configuration's samples (the
/// samples themselves are not kept: 30 × 2^20 of them would not fit comfortably in memory).
struct Chi2Run {
    setup: Setup,
    /// Samples per (θ, φ) bin, then the delta and failed samples.
    observed: Vec<f64>,
    /// ∫ bsdf_pdf dω per (θ, φ) bin.
    bins: Vec<f64>,
    /// Violations of `sampled_pdf_and_weight_match_evaluation`'s conditions (the first few).
    inconsistent: Vec<String>,
    inconsistent_count: usize,
}

/// Non-delta configurations (some with delta lobes beside: their samples count in the extra
/// cell), each at cos θo = 0.9, 0.5 and 0.1, at a tilted normal so that the frame is exercised.
fn chi2_setups() -> Vec<Setup> {
    let n = Vec3::new(0.3, -0.5, 0.8);
    let mix = Material {
        base_color: Vec3::new(0.7, 0.5, 0.3),
        metallic: 0.5,
        roughness: 0.3,
        ior: 1.33,
        specular_color: Vec3::new(0.9, 0.8, 1.0),
        specular_factor: 0.8,
        ..Default::default()
    };
    let mix_glass = Material {
        base_color: Vec3::new(0.9, 0.8, 0.7),
        metallic: 0.5,
        roughness: 0.5,
        transmission: 0.5,
        volume: true,
        ..Default::default()
    };
    let grey = Vec3::new(0.6, 0.5, 0.4);
    let gold = Vec3::new(0.95, 0.64, 0.54);
    // (name, material, side: 1 = wo in front of n, -1 = behind)
    let materials: Vec<(&str, Material, f32)> = vec![
        ("Lambert", lambert(Vec3::new(0.8, 0.6, 0.4)), 1.0),
        ("dielectric r=0.1", dielectric(grey, 0.1), 1.0),
        ("dielectric r=0.5", dielectric(grey, 0.5), 1.0),
        ("dielectric r=1", dielectric(grey, 1.0), 1.0),
        ("dielectric r=0 (delta layer)", dielectric(grey, 0.0), 1.0),
        ("metal r=0.2", metal(gold, 0.2), 1.0),
        ("metal r=0.7", metal(gold, 0.7), 1.0),
        ("metallic 0.5 r=0.3", mix, 1.0),
        ("metallic 0.5 transmission 0.5 r=0.5", mix_glass, 1.0),
        (
            "rough glass r=0.3 from inside",
            glass(1.5, 0.3, false),
            -1.0,
        ),
    ];
    let mut out = Vec::new();
    for (k, (name, m, side)) in materials.into_iter().enumerate() {
        for c in [0.9f32, 0.5, 0.1] {
            out.push(Setup::new(
                &format!("{name}, cos θo = {c}"),
                m.clone(),
                n,
                side * c,
                0.7 + k as f32,
            ));
        }
    }
    out
}

/// The first violation of sampled-vs-evaluated consistency by sample `s`, if any: a failed
/// sample must have weight 0; a delta sample 0 < pdf ≤ 1; a non-delta sample pdf within 1e-3
/// relative of `bsdf_pdf(wi)` and weight within 1e-3 (of its largest channel) + 1e-6 of
/// `bsdf_eval(wi)·|n·wi| / pdf_w`.
fn inconsistency(s: &Sample) -> Option<String> {
    if !s.ok() {
        return (s.weight != Vec3::ZERO).then(|| format!("failed sample with weight: {s:?}"));
    }
    if s.delta() {
        return (s.pdf > 1.0 + 1e-6).then(|| format!("delta sample with pdf > 1: {s:?}"));
    }
    if (s.pdf - s.pdf_eval).abs() > 1e-3 * s.pdf {
        return Some(format!("pdf {} vs bsdf_pdf {}: {s:?}", s.pdf, s.pdf_eval));
    }
    let tol = 1e-3 * s.weight.max_element() + 1e-6;
    if (s.weight - s.eval_weight).abs().max_element() > tol {
        return Some(format!(
            "weight {} vs bsdf_eval·cos/pdf {}: {s:?}",
            s.weight, s.eval_weight
        ));
    }
    None
}

fn chi2_runs() -> &'static [Chi2Run] {
    static RUNS: OnceLock<Vec<Chi2Run>> = OnceLock::new();
    RUNS.get_or_init(|| {
        let start = std::time::Instant::now();
        let runs: Vec<Chi2Run> = chi2_setups()
            .into_iter()
            .enumerate()
            .map(|(i, setup)| {
                let samples = sample(&setup, CHI2_SAMPLES, 1000 + i as u32);
                let mut observed = vec![0.0; THETA_BINS * PHI_BINS + 1];
                let mut inconsistent = Vec::new();
                let mut inconsistent_count = 0;
                for s in &samples {
                    if s.non_delta() {
                        observed[bin_of(s.wi, setup.n)] += 1.0;
                    } else {
                        observed[THETA_BINS * PHI_BINS] += 1.0;
                    }
                    if let Some(e) = inconsistency(s) {
                        inconsistent_count += 1;
                        if inconsistent.len() < 5 {
                            inconsistent.push(e);
                        }
                    }
                }
                Chi2Run {
                    observed,
                    bins: integrate_bins(&setup),
                    inconsistent,
                    inconsistent_count,
                    setup,
                }
            })
            .collect();
        eprintln!(
            "chi-square runs: {} configurations × {CHI2_SAMPLES} samples in {:.1} s",
            runs.len(),
            start.elapsed().as_secs_f64()
        );
        runs
    })
}

/// Writes observed and expected counts per (θ, φ) bin to the target's temporary directory
/// (rows θ, columns φ) for inspection after a failure; returns the path.
fn write_table(name: &str, obs: &[f64], exp: &[f64]) -> String {
    let file: String = name
        .chars()
        .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
        .collect();
    let path = format!("{}/bsdf_chi2_{file}.txt", env!("CARGO_TARGET_TMPDIR"));
    let mut s = String::from("# observed / expected per bin; rows θ, columns φ\n");
    for it in 0..THETA_BINS {
        for ip in 0..PHI_BINS {
            let i = it * PHI_BINS + ip;
            s += &format!("{:.0}/{:.1} ", obs[i], exp[i]);
        }
        s += "\n";
    }
    s += &format!(
        "# delta or failed samples: {:.0} / {:.1}\n",
        obs[obs.len() - 1],
        exp[exp.len() - 1]
    );
    let _ = std::fs::write(&path, s);
    path
}

/// Pearson chi-square of `bsdf_sample`'s directions against `bsdf_pdf` integrated over 16 θ ×
/// 32 φ bins of the full sphere (plus one cell for delta and failed samples, expected count
/// N·(1 − ∫pdf)), with 2^20 samples per configuration and cells of expected count < 5 pooled.
/// Each of the K configurations must reach p ≥ 1 − 0.99^(1/K) (Šidák: a 1 % chance that a
/// correct implementation fails any of them).
#[test]
fn sampled_directions_follow_bsdf_pdf_chi_square() {
    let runs = chi2_runs();
    let alpha = 1.0 - 0.99f64.powf(1.0 / runs.len() as f64);
    let mut failures = Vec::new();
    for r in runs {
        let n: f64 = r.observed.iter().sum();
        let mass: f64 = r.bins.iter().sum();
        let mut exp: Vec<f64> = r.bins.iter().map(|p| p * n).collect();
        exp.push(((1.0 - mass) * n).max(0.0));
        match pearson(&r.observed, &exp) {
            Ok((chi2, dof, p)) => {
                eprintln!(
                    "{}: chi2 = {chi2:.1}, dof = {dof}, p = {p:.4}",
                    r.setup.name
                );
                if p < alpha {
                    let path = write_table(&r.setup.name, &r.observed, &exp);
                    failures.push(format!(
                        "{}: chi2 = {chi2:.1} with {dof} dof, p = {p:.2e} < {alpha:.2e} ({path})",
                        r.setup.name
                    ));
                }
            }
            Err(e) => {
                let path = write_table(&r.setup.name, &r.observed, &exp);
                failures.push(format!("{}: {e} ({path})", r.setup.name));
            }
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// For every sample of the chi-square configurations, the pdf `bsdf_sample` reports equals
/// `bsdf_pdf(wi)` within 1e-3 relative, and its weight equals `bsdf_eval(wi)·|n·wi| / pdf_w`
/// within 1e-3 relative (non-delta samples); delta samples have 0 < pdf ≤ 1 and failed ones
/// weight 0 (see `inconsistency`). Both sides evaluate the same formulas on the same f32 wi,
/// so any difference beyond rounding is a bookkeeping error.
#[test]
fn sampled_pdf_and_weight_match_evaluation() {
    let bad: Vec<String> = chi2_runs()
        .iter()
        .filter(|r| r.inconsistent_count > 0)
        .map(|r| {
            format!(
                "{}: {} samples, e.g. {}",
                r.setup.name,
                r.inconsistent_count,
                r.inconsistent.join("; ")
            )
        })
        .collect();
    assert!(bad.is_empty(), "{}", bad.join("\n"));
}

/// ∫ bsdf_pdf dω over the sphere is at most 1 (+2e-4 for the cubature), and equals the
/// fraction of samples that are neither delta nor failed (VNDF reflections below the horizon)
/// within 3 binomial standard errors + 2e-4; for pure Lambert it is 1 within 1e-4.
#[test]
fn pdf_integrates_to_the_non_delta_mass() {
    for r in chi2_runs() {
        let mass: f64 = r.bins.iter().sum();
        let n: f64 = r.observed.iter().sum();
        let q = 1.0 - r.observed[THETA_BINS * PHI_BINS] / n;
        let se = (q * (1.0 - q) / n).sqrt();
        eprintln!(
            "{}: ∫pdf = {mass:.5}, non-delta sample fraction {q:.5}",
            r.setup.name
        );
        assert!(mass <= 1.0 + 2e-4, "{}: ∫pdf = {mass}", r.setup.name);
        assert!(
            (mass - q).abs() <= 3.0 * se + 2e-4,
            "{}: ∫pdf = {mass} but {q} of the samples are non-delta",
            r.setup.name
        );
        if r.setup.name.starts_with("Lambert") {
            assert!((mass - 1.0).abs() < 1e-4, "Lambert: ∫pdf = {mass}");
        }
    }
}

// ---- energy ----

/// Mean weight per channel and its standard error over `count` samples (failed samples count
/// as weight 0).
fn mean_weight(setup: &Setup, count: usize, seed: u32) -> (DVec3, DVec3) {
    let s = sample(setup, count, seed);
    let n = s.len() as f64;
    let mean = s.iter().map(|x| x.weight.as_dvec3()).sum::<DVec3>() / n;
    let var = s
        .iter()
        .map(|x| (x.weight.as_dvec3() - mean).powf(2.0))
        .sum::<DVec3>()
        / (n - 1.0);
    (mean, (var / n).powf(0.5))
}

const ENERGY_SAMPLES: usize = 1 << 17;

/// White furnace: Lambert with base colour 1 and specularFactor 0 reflects everything: every
/// sample's weight is 1 (to f32 rounding, 1e-6) and f = 1/π exactly Lambert, at any wo
/// including grazing.
#[test]
fn white_lambert_reflects_everything() {
    let n = Vec3::new(-0.2, 0.9, 0.1);
    for (k, c) in [1.0f32, 0.5, 0.1, 1e-3].into_iter().enumerate() {
        let setup = Setup::new("white Lambert", lambert(Vec3::ONE), n, c, 0.3);
        let s = sample(&setup, ENERGY_SAMPLES, 50 + k as u32);
        let (mean, se) = mean_weight(&setup, ENERGY_SAMPLES, 50 + k as u32);
        assert!(
            ((mean - DVec3::ONE).abs() - 3.0 * se).max_element() <= 1e-6,
            "cos θo = {c}: mean weight {mean} ± {se}"
        );
        let bad = s
            .iter()
            .filter(|x| !x.ok() || (x.weight - Vec3::ONE).abs().max_element() > 1e-6)
            .count();
        assert!(
            bad <= s.len() / 100_000,
            "cos θo = {c}: {bad} samples with weight ≠ 1"
        );
        let dirs: Vec<Vec3> = s.iter().take(1000).map(|x| x.wi).collect();
        for (f, pdf) in evaluate(&setup, &dirs) {
            if pdf > 0.0 {
                assert!(
                    (f * std::f32::consts::PI - Vec3::ONE).abs().max_element() <= 1e-6,
                    "f = {f} is not 1/π"
                );
            }
        }
    }
}

/// No material reflects or transmits more than it receives: the mean weight (importance
/// transport, where refraction does not scale) is at most 1 + 3 standard errors + 1e-5, for
/// white (base colour 1) metals, glass (smooth and rough, both sides, thin-walled) and Lambert
/// at cos θo = 0.9, 0.5, 0.1, and for white dielectrics at cos θo = 0.9. (The glTF dielectric
/// as printed gains energy towards grazing wo: see
/// `gltf_dielectric_gains_energy_towards_grazing_incidence`.)
#[test]
fn no_material_reflects_more_than_it_receives() {
    let n = Vec3::new(0.5, 0.5, -0.7);
    let white = Vec3::ONE;
    let mut cases: Vec<(String, Material, f32)> = Vec::new();
    for c in [0.9f32, 0.5, 0.1] {
        for r in [0.0f32, 0.2, 0.5, 1.0] {
            cases.push((format!("metal r={r}"), metal(white, r), c));
        }
        for r in [0.0f32, 0.3, 1.0] {
            cases.push((format!("glass r={r}"), glass(1.5, r, false), c));
            cases.push((format!("glass r={r} inside"), glass(1.5, r, false), -c));
            cases.push((format!("thin glass r={r}"), glass(1.5, r, true), c));
        }
        cases.push(("glass ior 2.4".into(), glass(2.4, 0.0, false), c));
        cases.push(("Lambert".into(), lambert(white), c));
    }
    for r in [0.0f32, 0.1, 0.5, 1.0] {
        cases.push((format!("dielectric r={r}"), dielectric(white, r), 0.9));
    }
    for (k, (name, m, c)) in cases.into_iter().enumerate() {
        let setup = Setup::new(&name, m, n, c, 1.1).mode(IMPORTANCE);
        let (mean, se) = mean_weight(&setup, ENERGY_SAMPLES, 100 + k as u32);
        eprintln!("{name}, cos θo = {c}: mean weight {mean:.4} ± {se:.4}");
        assert!(
            (mean - 3.0 * se).max_element() <= 1.0 + 1e-5,
            "{name}, cos θo = {c}: mean weight {mean} ± {se} gains energy"
        );
    }
}

/// The glTF dielectric as printed (Lambert weighted by 1 − max F(v·h) under a specular layer
/// weighted by F(v·h)) is not energy conserving towards grazing incidence: the layer reflects
/// about F(n·wo) while the Lambert term gives up only the smaller average of F(v·h). This
/// measures the gain so that it is known and bounded rather than hidden (bias
/// that is meant is measured). Measured with 2^17 samples: a white smooth dielectric returns
/// 1.025 at cos θo = 0.5 and 1.55 at 0.1; roughness 0.5 gives 1.10 at 0.1, roughness 1 0.98. A
/// value beyond 1.6 would be a bug.
#[test]
fn gltf_dielectric_gains_energy_towards_grazing_incidence() {
    let n = Vec3::Z;
    for (k, r) in [0.0f32, 0.1, 0.5, 1.0].into_iter().enumerate() {
        for c in [0.5f32, 0.1] {
            let setup = Setup::new("dielectric", dielectric(Vec3::ONE, r), n, c, 0.0);
            let (mean, se) = mean_weight(&setup, ENERGY_SAMPLES, 200 + k as u32);
            eprintln!("white dielectric r={r}, cos θo = {c}: mean weight {mean:.4} ± {se:.4}");
            assert!(
                mean.max_element() <= 1.6,
                "r={r}, cos θo = {c}: mean weight {mean} ± {se}"
            );
        }
    }
}

/// Single-scattering GGX loses the energy of multiple bounces: a white metal with roughness 1
/// (α = 1, where D = 1/π and G1(v)/cos θv = 2/(1 + cos θv), and F = 1 for base colour 1) has
/// the closed-form albedo E(θo) = 2(1 − ln 2)/(1 + cos θo) (0.32 at cos θo = 0.9, 0.56 at 0.1):
/// the mean weight must match it within 3 standard errors, and stay below 0.95 at every angle.
#[test]
fn rough_metal_loses_energy() {
    let n = Vec3::new(0.0, 0.6, 0.8);
    for (k, c) in [0.9f32, 0.5, 0.1].into_iter().enumerate() {
        let setup = Setup::new("metal r=1", metal(Vec3::ONE, 1.0), n, c, 0.0);
        let cos_o = setup.n.as_dvec3().dot(setup.wo.as_dvec3());
        let albedo = 2.0 * (1.0 - std::f64::consts::LN_2) / (1.0 + cos_o);
        let (mean, se) = mean_weight(&setup, ENERGY_SAMPLES, 300 + k as u32);
        eprintln!(
            "white metal r=1, cos θo = {c}: mean weight {mean:.4} ± {se:.4}, closed form {albedo:.4}"
        );
        assert!(
            ((mean - DVec3::splat(albedo)).abs() - 3.0 * se).max_element() <= 1e-5,
            "cos θo = {c}: mean weight {mean} ± {se}, closed form {albedo}"
        );
        assert!(mean.max_element() < 0.95);
    }
}

// ---- the formulas ----

/// f of the non-delta lobes for (wo, wi), written independently from the header of
/// `bsdf.wgsl` (glTF 2.0 Appendix B with KHR_materials_specular, the glass reflection lobe
/// with min(F_r(n·wo), F_r(n·wi))), in f64.
///
/// The inputs are normalized in f64 first, and D is written with sin²θh = |n × h|² rather
/// than 1 − cos²θh: near a narrow peak at grazing incidence, 1 − cos² of f32-unit vectors
/// would cancel to a few percent.
fn f_reference(m: &Material, n: DVec3, wo: DVec3, wi: DVec3) -> DVec3 {
    let (n, wo, wi) = (n.normalize(), wo.normalize(), wi.normalize());
    let co = n.dot(wo);
    if co.abs() < 1e-6 {
        return DVec3::ZERO;
    }
    let outside = co >= 0.0;
    let nf = if outside { n } else { -n };
    let (co, ci) = (co.abs(), nf.dot(wi));
    if ci <= 0.0 {
        return DVec3::ZERO;
    }
    let base = m.base_color.as_dvec3();
    let metallic = f64::from(m.metallic);
    let t = f64::from(m.transmission);
    let a = f64::from(m.roughness).powi(2);
    let rough = a >= 1e-3;
    let h = (wo + wi).normalize();
    let (vh, nh) = (wo.dot(h).clamp(0.0, 1.0), nf.dot(h));
    let sin2 = nf.cross(h).length_squared();
    let d = a * a / (std::f64::consts::PI * (sin2 + a * a * nh * nh).powi(2));
    let g1 = |c: f64| 2.0 * c / (c + (a * a + (1.0 - a * a) * c * c).sqrt());
    let s = if rough {
        d * g1(co) * g1(ci) / (4.0 * co * ci)
    } else {
        0.0
    };
    let ior = f64::from(m.ior).max(1.0);
    let sf = f64::from(m.specular_factor);
    let f0 =
        (((ior - 1.0) / (ior + 1.0)).powi(2) * m.specular_color.as_dvec3()).min(DVec3::ONE) * sf;
    let f = f0 + (DVec3::splat(sf) - f0) * (1.0 - vh).powi(5);
    let opaque = (1.0 - f.max_element()) * base / std::f64::consts::PI + f * s;
    let metal = schlick(base, vh) * s;
    let fr = |c: f64| {
        if m.volume {
            fresnel_exact(c, if outside { ior } else { 1.0 / ior })
        } else {
            let r = fresnel_exact(c, ior);
            2.0 * r / (1.0 + r)
        }
    };
    let glass_r = DVec3::splat(fr(co).min(fr(ci)) * s);
    metallic * metal + (1.0 - metallic) * ((1.0 - t) * opaque + t * glass_r)
}

/// `bsdf_eval` equals the f64 reference formulas, at random and at sampled (so also near-peak)
/// wi, for random materials, both sides of n, within 2e-3 relative + 1e-5, plus the
/// conditioning of D near a narrow peak: the f32 inputs are unit only to ~1e-7, which tilts
/// h = normalize(wo + wi) by ~2e-7 / |wo + wi| (large at grazing incidence, where wo + wi is
/// short) and changes D by up to 4 δθh / α relative. That leaves room for rounding but not for
/// a wrong factor or angle.
#[test]
fn bsdf_eval_matches_the_gltf_formulas() {
    let mut rng = Pcg::new(21);
    let mut bad = Vec::new();
    for k in 0..40 {
        let m = Material {
            base_color: Vec3::new(rng.f32(), rng.f32(), rng.f32()),
            metallic: [0.0, 1.0, rng.f32()][k % 3],
            roughness: [0.05, 0.3, 1.0, rng.range(0.04, 1.0)][k % 4],
            ior: rng.range(1.0, 2.5),
            specular_factor: [1.0, rng.f32(), 0.0][(k / 3) % 3],
            specular_color: Vec3::new(rng.range(0.5, 1.5), rng.f32(), 1.0),
            transmission: [0.0, 0.0, 1.0, rng.f32()][(k / 2) % 4],
            volume: k % 5 != 0,
            ..Default::default()
        };
        let n = rng.sphere();
        let c = rng.range(-1.0, 1.0);
        let setup = Setup::new(
            &format!("material {k}"),
            m.clone(),
            n,
            c,
            rng.range(0.0, 6.0),
        );
        let mut dirs: Vec<Vec3> = (0..512).map(|_| rng.sphere()).collect();
        dirs.extend(
            sample(&setup, 512, 2000 + k as u32)
                .iter()
                .filter(|s| s.ok())
                .map(|s| s.wi),
        );
        let (nd, wo) = (setup.n.as_dvec3(), setup.wo.as_dvec3());
        for (wi, (f, _)) in dirs.iter().zip(evaluate(&setup, &dirs)) {
            let want = f_reference(&m, nd, wo, wi.as_dvec3());
            let err = (f.as_dvec3() - want).abs().max_element();
            let alpha = f64::from(m.roughness).powi(2);
            let tilt = 2e-7 / (wo + wi.as_dvec3()).length().max(1e-6);
            let rel = 2e-3 + 4.0 * tilt / alpha;
            if err > rel * want.max_element() + 1e-5 {
                bad.push(format!(
                    "{m:?}, n {n}, wo {}, wi {wi}: f {f} vs {want}",
                    setup.wo
                ));
            }
        }
    }
    assert!(
        bad.is_empty(),
        "{} mismatches, e.g.\n{}",
        bad.len(),
        bad[..bad.len().min(5)].join("\n")
    );
}

// ---- delta lobes ----

/// A mirror metal (roughness 0) reflects every sample to reflect(wo) with pdf 1 and weight
/// Schlick's F(baseColor, n·wo), to f32 rounding (1e-5).
#[test]
fn mirror_metal_reflects_with_schlick_fresnel() {
    let base = Vec3::new(0.9, 0.5, 0.2);
    let n = Vec3::new(0.1, -0.3, 0.9).normalize();
    for (k, c) in [1.0f32, 0.7, 0.3, 0.05, 1e-3].into_iter().enumerate() {
        let setup = Setup::new("mirror", metal(base, 0.0), n, c, 2.0);
        let (nd, wo) = (setup.n.as_dvec3(), setup.wo.as_dvec3());
        let f = schlick(base.as_dvec3(), nd.dot(wo));
        for s in sample(&setup, 1024, 400 + k as u32) {
            assert_eq!(s.flags & 0xff, DELTA, "cos θo = {c}: {s:?}");
            assert!((s.pdf - 1.0).abs() <= 1e-6, "cos θo = {c}: pdf {}", s.pdf);
            let err = (s.wi.as_dvec3() - reflect(wo, nd)).length();
            assert!(
                err <= 1e-5,
                "cos θo = {c}: wi {} off reflect(wo) by {err}",
                s.wi
            );
            let werr = (s.weight.as_dvec3() - f).abs().max_element();
            assert!(
                werr <= 1e-5,
                "cos θo = {c}: weight {} vs Schlick {f}",
                s.weight
            );
        }
    }
}

/// Checks the samples of smooth glass seen from wo: the fraction reflected equals the exact
/// Fresnel reflectance `fr` within 3 binomial standard errors (+1/N); reflections go to
/// reflect(wo) with weight 1 and pdf fr; transmissions have pdf 1 − fr, weight `t_weight`, and
/// go where `check_t` says.
fn check_glass(
    name: &str,
    setup: &Setup,
    seed: u32,
    fr: f64,
    t_weight: f64,
    check_t: &dyn Fn(DVec3) -> Result<(), String>,
) {
    let count = 1 << 17;
    let samples = sample(setup, count, seed);
    let (nd, wo) = (setup.n.as_dvec3(), setup.wo.as_dvec3());
    let mut reflected = 0usize;
    for s in &samples {
        let wi = s.wi.as_dvec3();
        if s.flags & 0xff == DELTA {
            reflected += 1;
            let err = (wi - reflect(wo, nd)).length();
            assert!(err <= 1e-5, "{name}: reflection {wi} off by {err}");
            assert!((f64::from(s.weight.x) - 1.0).abs() <= 1e-5, "{name}: {s:?}");
            assert!(
                (f64::from(s.pdf) - fr).abs() <= 1e-5 * fr.max(1e-3),
                "{name}: {s:?}"
            );
        } else {
            assert_eq!(s.flags & 0xff, DELTA | TRANSMISSION, "{name}: {s:?}");
            assert!(
                (s.weight.as_dvec3() - DVec3::splat(t_weight))
                    .abs()
                    .max_element()
                    <= 1e-5 * t_weight,
                "{name}: transmission weight {} vs {t_weight}",
                s.weight
            );
            assert!(
                (f64::from(s.pdf) - (1.0 - fr)).abs() <= 1e-5,
                "{name}: {s:?}, 1 − F = {}",
                1.0 - fr
            );
            if let Err(e) = check_t(wi) {
                panic!("{name}: {e}");
            }
        }
    }
    let n = count as f64;
    let frac = reflected as f64 / n;
    let tol = 3.0 * (fr * (1.0 - fr) / n).sqrt() + 1.0 / n;
    eprintln!("{name}: reflected {frac:.5}, Fresnel {fr:.5} (± {tol:.5})");
    assert!(
        (frac - fr).abs() <= tol,
        "{name}: reflected fraction {frac} vs Fresnel {fr} (tolerance {tol})"
    );
}

/// Snell's law for a refraction from wo (on the side of n where η = eta_o) to wi (η = eta_t):
/// wi on the other side, in the plane of n and wo, continuing across the normal, with
/// η_o sin θo = η_t sin θt within 1e-5.
fn snell(n: DVec3, wo: DVec3, wi: DVec3, eta_o: f64, eta_t: f64) -> Result<(), String> {
    let (co, ci) = (n.dot(wo), n.dot(wi));
    if co * ci >= 0.0 {
        return Err(format!("wi {wi} is not across the surface from wo {wo}"));
    }
    let plane = n.cross(wo);
    if plane.length() > 1e-3 && (wi.dot(plane) / plane.length()).abs() > 1e-5 {
        return Err(format!("wi {wi} leaves the plane of n and wo"));
    }
    let (to, ti) = (wo - co * n, wi - ci * n);
    if to.length() > 1e-3 && to.dot(ti) > 0.0 {
        return Err(format!("wi {wi} does not cross the normal"));
    }
    let (so, si) = (to.length(), ti.length());
    if (eta_o * so - eta_t * si).abs() > 1e-5 {
        return Err(format!(
            "Snell: η_o sin θo = {} but η_t sin θt = {}",
            eta_o * so,
            eta_t * si
        ));
    }
    Ok(())
}

/// Smooth glass from outside, in both transport modes: reflection probability = exact Fresnel,
/// refraction by Snell's law, refracted weight 1/η² for radiance and 1 for importance.
#[test]
fn glass_reflects_by_exact_fresnel_and_refracts_by_snell() {
    let n = Vec3::new(0.3, 0.2, 0.9).normalize();
    let cases = [
        (1.5f32, 0.999f32),
        (1.5, 0.6),
        (1.5, 0.2),
        (1.5, 0.02),
        (2.4, 0.8),
        (2.4, 0.1),
    ];
    for (k, (ior, c)) in cases.into_iter().enumerate() {
        for mode in [RADIANCE, IMPORTANCE] {
            let setup = Setup::new("glass", glass(ior, 0.0, false), n, c, 0.4).mode(mode);
            let (nd, wo) = (setup.n.as_dvec3(), setup.wo.as_dvec3());
            let eta = f64::from(ior);
            let fr = fresnel_exact(nd.dot(wo), eta);
            let tw = if mode == RADIANCE {
                1.0 / (eta * eta)
            } else {
                1.0
            };
            check_glass(
                &format!("glass ior {ior}, cos θo = {c}, mode {mode}"),
                &setup,
                500 + 2 * k as u32 + mode,
                fr,
                tw,
                &|wi| snell(nd, wo, wi, 1.0, eta),
            );
        }
    }
}

/// Smooth glass seen from inside (wo behind n): η = 1/ior; below the critical angle it
/// reflects with the exact Fresnel reflectance and refracts out by Snell with radiance weight
/// ior²; beyond it (grazing), total internal reflection: every sample reflects with weight 1.
#[test]
fn glass_totally_reflects_from_inside_beyond_the_critical_angle() {
    let n = Vec3::new(-0.4, 0.1, 0.9).normalize();
    let ior = 1.5f32;
    let eta = 1.0 / f64::from(ior);
    let critical = (1.0 - eta * eta).sqrt();
    for (k, c) in [0.95f32, 0.8, 0.7, 0.3, 0.01].into_iter().enumerate() {
        let setup = Setup::new("glass inside", glass(ior, 0.0, false), n, -c, 1.3);
        let (nd, wo) = (setup.n.as_dvec3(), setup.wo.as_dvec3());
        let cos_o = -nd.dot(wo);
        let fr = fresnel_exact(cos_o, eta);
        if cos_o < critical {
            assert_eq!(fr, 1.0);
        }
        check_glass(
            &format!("glass from inside, cos θo = {c}"),
            &setup,
            600 + k as u32,
            fr,
            1.0 / (eta * eta),
            &|wi| snell(-nd, wo, wi, f64::from(ior), 1.0),
        );
    }
}

/// Thin-walled glass transmits straight through (wi = −wo exactly, weight 1 in both modes)
/// and reflects 2R/(1 + R) of the light (the two interfaces' incoherent sum); with ior 1 a
/// volume interface neither reflects nor bends.
#[test]
fn thin_walled_glass_transmits_without_bending() {
    let n = Vec3::new(0.0, -0.3, 0.95).normalize();
    for (k, (c, side)) in [(0.9f32, 1.0f32), (0.4, -1.0), (0.05, 1.0)]
        .into_iter()
        .enumerate()
    {
        for mode in [RADIANCE, IMPORTANCE] {
            let setup = Setup::new("thin", glass(1.5, 0.0, true), n, side * c, 0.1).mode(mode);
            let (nd, wo) = (setup.n.as_dvec3(), setup.wo.as_dvec3());
            let r = fresnel_exact(nd.dot(wo).abs(), 1.5);
            let wo32 = setup.wo;
            check_glass(
                &format!("thin glass, cos θo = {}, mode {mode}", side * c),
                &setup,
                700 + 2 * k as u32 + mode,
                2.0 * r / (1.0 + r),
                1.0,
                &|wi| {
                    if wi.as_vec3() == -wo32 {
                        Ok(())
                    } else {
                        Err(format!("wi {wi} is not −wo {}", -wo32))
                    }
                },
            );
        }
    }
    let setup = Setup::new("ior 1", glass(1.0, 0.0, false), n, 0.3, 0.0);
    let wo = setup.wo.as_dvec3();
    check_glass("glass ior 1", &setup, 800, 0.0, 1.0, &|wi| {
        if (wi + wo).length() <= 1e-6 {
            Ok(())
        } else {
            Err(format!("wi {wi} is not −wo"))
        }
    });
}

/// `bsdf_is_delta` and `bsdf_has_delta` classify the materials by their lobes.
#[test]
fn delta_classification_follows_the_lobes() {
    let g = Vec3::splat(0.5);
    let cases: Vec<(&str, Material, bool, bool)> = vec![
        ("Lambert", lambert(g), false, false),
        ("rough dielectric", dielectric(g, 0.5), false, false),
        (
            "smooth dielectric (mirror layer over Lambert)",
            dielectric(g, 0.0),
            false,
            true,
        ),
        (
            "smooth dielectric, specularFactor 0",
            Material {
                specular_factor: 0.0,
                ..dielectric(g, 0.0)
            },
            false,
            false,
        ),
        ("mirror metal", metal(g, 0.0), true, true),
        (
            "metal roughness 0.01 (α below 1e-3)",
            metal(g, 0.01),
            true,
            true,
        ),
        ("rough metal", metal(g, 0.5), false, false),
        ("smooth glass", glass(1.5, 0.0, false), true, true),
        ("thin smooth glass", glass(1.5, 0.0, true), true, true),
        (
            "rough glass (rough reflection, delta transmission)",
            glass(1.5, 0.5, false),
            false,
            true,
        ),
        (
            "half-transmissive smooth dielectric",
            Material {
                transmission: 0.5,
                ..dielectric(g, 0.0)
            },
            false,
            true,
        ),
    ];
    for (name, m, is_delta, has_delta) in cases {
        let setup = Setup::new(name, m, Vec3::Z, 0.7, 0.0);
        let s = sample(&setup, 64, 900);
        for x in &s {
            assert_eq!(x.flags & IS_DELTA != 0, is_delta, "{name}: bsdf_is_delta");
            assert_eq!(
                x.flags & HAS_DELTA != 0,
                has_delta,
                "{name}: bsdf_has_delta"
            );
            if x.ok() && is_delta {
                assert!(x.delta(), "{name}: non-delta sample of a delta material");
            }
            if x.ok() && !has_delta {
                assert!(!x.delta(), "{name}: delta sample of a non-delta material");
            }
        }
    }
}

// ---- the warps of sampling.wgsl ----

/// Chi-square tests of the warps in `sampling.wgsl` against their stated pdfs, with 2^18
/// samples each, at a family-wise 1 % (Šidák over the five): uniform sphere (16 z × 32 φ
/// equal-area bins), uniform hemisphere (8 × 32), cosine hemisphere (8 z × 32 φ, expected
/// ∝ ∫ z dz / π), uniform cone of cos θmax = 0.6 (8 × 32 over z ∈ [0.6, 1]) and uniform
/// triangle (16 × 16 cells of (b0, b1), expected ∝ the cell's area inside b0 + b1 ≤ 1). Each warp's reported pdf must also equal its analytic value, and the
/// directions be unit, and frame_from_normal must give a right-handed orthonormal basis.
#[test]
fn sampling_warps_follow_their_pdfs() {
    let count = 1 << 18;
    let cos_max = 0.6f64;
    let mut rng = Pcg::new(31);
    let normals: Vec<[f32; 4]> = (0..count)
        .map(|i| {
            let n = match i % 4 {
                0 => rng.sphere(),
                1 => Vec3::new(rng.range(-1e-3, 1e-3), rng.range(-1e-3, 1e-3), -1.0).normalize(),
                2 => Vec3::new(0.0, 0.0, if i % 8 == 2 { 1.0 } else { -1.0 }),
                _ => Vec3::new(rng.range(-1.0, 1.0), rng.range(-1.0, 1.0), 0.0).normalize(),
            };
            [n.x, n.y, n.z, 0.0]
        })
        .collect();
    let setup = Setup::new("warps", lambert(Vec3::ONE), Vec3::Z, 1.0, 0.0);
    let out = dispatch_aux(&setup, TASK_WARPS, count, 5, &normals, 7, cos_max as f32);
    let tau = std::f64::consts::TAU;
    let phi_bin = |w: DVec3| (((w.y.atan2(w.x).rem_euclid(tau)) / tau * 32.0) as usize).min(31);
    // (name, z range, z bins, pdf of z per unit z, which output)
    let dirs: [(&str, f64, f64, usize, usize); 4] = [
        ("uniform sphere", -1.0, 1.0, 16, 0),
        ("uniform hemisphere", 0.0, 1.0, 8, 1),
        ("cosine hemisphere", 0.0, 1.0, 8, 2),
        ("uniform cone", cos_max, 1.0, 8, 3),
    ];
    let alpha = 1.0 - 0.99f64.powf(1.0 / 5.0);
    let mut failures = Vec::new();
    for (name, z0, z1, nz, k) in dirs {
        let mut obs = vec![0.0; nz * 32 + 1];
        for (i, c) in out.chunks_exact(7).enumerate() {
            let w = v3(c[k]).as_dvec3();
            assert!(
                (w.length() - 1.0).abs() < 1e-5,
                "{name} {i}: |w| = {}",
                w.length()
            );
            let want_pdf = match k {
                0 => 0.25 / std::f64::consts::PI,
                1 => 0.5 / std::f64::consts::PI,
                2 => w.z.max(0.0) / std::f64::consts::PI,
                _ => 1.0 / (tau * (1.0 - cos_max)),
            };
            assert!(
                (f64::from(c[k][3]) - want_pdf).abs() <= 1e-5 * want_pdf.max(1e-3),
                "{name} {i}: pdf {} vs {want_pdf}",
                c[k][3]
            );
            let zb = ((w.z - z0) / (z1 - z0) * nz as f64).floor();
            if w.z < z0 - 1e-6 || w.z > z1 + 1e-6 {
                obs[nz * 32] += 1.0;
                continue;
            }
            obs[(zb.clamp(0.0, nz as f64 - 1.0) as usize) * 32 + phi_bin(w)] += 1.0;
        }
        let mut exp = Vec::with_capacity(nz * 32 + 1);
        for iz in 0..nz {
            let (a, b) = (
                z0 + (z1 - z0) * iz as f64 / nz as f64,
                z0 + (z1 - z0) * (iz + 1) as f64 / nz as f64,
            );
            // ∫ pdf dω over the bin, dω = dz dφ.
            let p = match k {
                2 => (b * b - a * a) / 2.0 / std::f64::consts::PI * (tau / 32.0),
                _ => (b - a) / (z1 - z0) / 32.0,
            };
            exp.extend(std::iter::repeat_n(p * count as f64, 32));
        }
        exp.push(0.0);
        match pearson(&obs, &exp) {
            Ok((chi2, dof, p)) => {
                eprintln!("{name}: chi2 = {chi2:.1}, dof = {dof}, p = {p:.4}");
                if p < alpha {
                    failures.push(format!(
                        "{name}: chi2 = {chi2:.1}, dof = {dof}, p = {p:.2e}"
                    ));
                }
            }
            Err(e) => failures.push(format!("{name}: {e}")),
        }
    }
    // The triangle: barycentrics sum to 1, (b0, b1) uniform on b0, b1 ≥ 0, b0 + b1 ≤ 1.
    let cells = 16usize;
    let mut obs = vec![0.0; cells * cells];
    for c in out.chunks_exact(7) {
        let b = v3(c[4]).as_dvec3();
        assert!(
            (b.x + b.y + b.z - 1.0).abs() < 1e-6 && b.min_element() >= -1e-7,
            "{b}"
        );
        let i = ((b.x * cells as f64) as usize).min(cells - 1);
        let j = ((b.y * cells as f64) as usize).min(cells - 1);
        obs[i * cells + j] += 1.0;
    }
    // Cells wholly inside the triangle have area 1/cells², those the diagonal b0 + b1 = 1 cuts
    // (i + j = cells − 1) exactly half of it; the density is 2.
    let exp: Vec<f64> = (0..cells * cells)
        .map(|ij| {
            let (i, j) = (ij / cells, ij % cells);
            let fraction = match (i + j + 1).cmp(&cells) {
                std::cmp::Ordering::Less => 1.0,
                std::cmp::Ordering::Equal => 0.5,
                std::cmp::Ordering::Greater => 0.0,
            };
            2.0 * fraction / (cells * cells) as f64 * count as f64
        })
        .collect();
    match pearson(&obs, &exp) {
        Ok((chi2, dof, p)) => {
            eprintln!("uniform triangle: chi2 = {chi2:.1}, dof = {dof}, p = {p:.4}");
            if p < alpha {
                failures.push(format!(
                    "triangle: chi2 = {chi2:.1}, dof = {dof}, p = {p:.2e}"
                ));
            }
        }
        Err(e) => failures.push(format!("triangle: {e}")),
    }
    // Frames.
    for (c, n) in out.chunks_exact(7).zip(&normals) {
        let (t, b, n) = (v3(c[5]), v3(c[6]), v3(*n));
        let err = [
            t.length() - 1.0,
            b.length() - 1.0,
            t.dot(b),
            t.dot(n),
            b.dot(n),
            (t.cross(b) - n).length(),
        ]
        .map(f32::abs)
        .into_iter()
        .fold(0.0, f32::max);
        assert!(err < 1e-5, "frame of {n}: t {t}, b {b} (error {err})");
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

// ---- robustness ----

/// No NaN or Inf in any output (sample's wi, weight, pdf; eval and pdf at a second direction),
/// and no negative weight, f or pdf, for every combination of roughness 0/0.02/0.3/1, ior
/// 1/1.5/2.4, metallic 0/0.5/1, transmission 0/0.5/1 and thin-walled or not (base colour and
/// specular cycling through black, white and a tint), over random wo and wi, grazing ones
/// (|n·w| from 0 to 1e-3, with an exact 0 at n = +z) on both sides, ±n, wi = ±wo and the mirror
/// direction. A failed sample (pdf 0) has weight 0.
#[test]
fn outputs_are_finite_for_corner_case_materials_and_directions() {
    let mut rng = Pcg::new(11);
    let tints = [Vec3::ZERO, Vec3::ONE, Vec3::new(0.5, 0.2, 0.9)];
    let mut k = 0usize;
    let mut bad = Vec::new();
    for roughness in [0.0f32, 0.02, 0.3, 1.0] {
        for ior in [1.0f32, 1.5, 2.4] {
            for metallic in [0.0f32, 0.5, 1.0] {
                for transmission in [0.0f32, 0.5, 1.0] {
                    for thin in [false, true] {
                        k += 1;
                        let m = Material {
                            base_color: tints[k % 3],
                            metallic,
                            roughness,
                            ior,
                            transmission,
                            volume: !thin,
                            specular_factor: [0.0, 1.0, 0.5][(k / 3) % 3],
                            specular_color: tints[(k / 9) % 3],
                            ..Default::default()
                        };
                        let n = if k.is_multiple_of(2) {
                            Vec3::Z
                        } else {
                            rng.sphere()
                        };
                        let (t, _) = n.any_orthonormal_pair();
                        let grazing = [0.0f32, 1e-9, 1e-7, 1e-6, 2e-6, 1e-5, 1e-3];
                        let pick = |rng: &mut Pcg, wo: Vec3| -> Vec3 {
                            match rng.below(8) {
                                0 => n,
                                1 => -n,
                                2 => wo,
                                3 => -wo,
                                4 => (2.0 * wo.dot(n) * n - wo).normalize(),
                                5 => {
                                    let e = grazing[rng.below(grazing.len())];
                                    let s = if rng.below(2) == 0 { e } else { -e };
                                    let d = rng.sphere();
                                    let d = (d - n * d.dot(n)).normalize_or(t);
                                    (d + n * s).normalize()
                                }
                                _ => rng.sphere(),
                            }
                        };
                        let mut dirs = Vec::new();
                        for _ in 0..256 {
                            let w0 = rng.sphere();
                            let wo = pick(&mut rng, w0);
                            let wi = pick(&mut rng, wo);
                            dirs.push([wo.x, wo.y, wo.z, 0.0]);
                            dirs.push([wi.x, wi.y, wi.z, 0.0]);
                        }
                        let setup = Setup {
                            name: format!("{m:?}"),
                            material: m,
                            n,
                            wo: Vec3::Z,
                            mode: (k % 2) as u32,
                        };
                        let out = dispatch(&setup, TASK_PAIRS, 256, k as u32, &dirs, 3);
                        for (i, c) in out.chunks_exact(3).enumerate() {
                            let finite = c[0]
                                .iter()
                                .chain(&c[1][..3])
                                .chain(&c[2])
                                .all(|x| x.is_finite());
                            let (pdf, weight, f, epdf) = (c[0][3], v3(c[1]), v3(c[2]), c[2][3]);
                            let ok = finite
                                && pdf >= 0.0
                                && epdf >= 0.0
                                && weight.min_element() >= 0.0
                                && f.min_element() >= 0.0
                                && (pdf > 0.0 || weight == Vec3::ZERO);
                            if !ok {
                                bad.push(format!(
                                    "material {k} {:?}, n {n}, wo {:?}, wi {:?}: {c:?}",
                                    setup.material,
                                    dirs[2 * i],
                                    dirs[2 * i + 1]
                                ));
                            }
                        }
                    }
                }
            }
        }
    }
    assert!(
        bad.is_empty(),
        "{} bad outputs, e.g.\n{}",
        bad.len(),
        bad[..bad.len().min(5)].join("\n")
    );
}

/// The Rust mirror of the kernel's uniform matches naga's reflection of the WGSL struct.
#[test]
fn kernel_params_match_wgsl_layout() {
    let src = veach_tests::test_kernel_source("test_bsdf");
    let module = veach::shader::validate("test_bsdf", &src).unwrap();
    let (members, span) = module
        .types
        .iter()
        .find_map(|(_, ty)| match &ty.inner {
            naga::TypeInner::Struct { members, span }
                if ty.name.as_deref() == Some("BsdfTestParams") =>
            {
                Some((members.clone(), *span))
            }
            _ => None,
        })
        .expect("BsdfTestParams in test_bsdf.wgsl");
    assert_eq!(span as usize, std::mem::size_of::<BsdfTestParams>());
    let rust = [
        ("material", std::mem::offset_of!(BsdfTestParams, material)),
        ("wo", std::mem::offset_of!(BsdfTestParams, wo)),
        ("n", std::mem::offset_of!(BsdfTestParams, n)),
        ("mode", std::mem::offset_of!(BsdfTestParams, mode)),
        ("count", std::mem::offset_of!(BsdfTestParams, count)),
        ("seed", std::mem::offset_of!(BsdfTestParams, seed)),
        ("task", std::mem::offset_of!(BsdfTestParams, task)),
        ("row_pitch", std::mem::offset_of!(BsdfTestParams, row_pitch)),
        ("pad0", std::mem::offset_of!(BsdfTestParams, pad0)),
        ("pad1", std::mem::offset_of!(BsdfTestParams, pad1)),
        ("pad2", std::mem::offset_of!(BsdfTestParams, pad2)),
    ];
    assert_eq!(members.len(), rust.len());
    for (m, (name, off)) in members.iter().zip(rust) {
        assert_eq!(m.name.as_deref(), Some(name));
        assert_eq!(m.offset as usize, off, "BsdfTestParams.{name}");
    }
}

/// The chi-square machinery itself: Q(a, x) against known values, and the p-value of a table
/// drawn from its own expectation is not tiny while a shifted one is rejected.
#[test]
fn chi_square_cdf_matches_known_values() {
    // Q(k/2, x/2) is the chi-square survival function with k dof.
    let cases = [
        (1.0, 3.841_458_820_694_124, 0.05),
        (10.0, 23.209_251_158_954_36, 0.01),
        (100.0, 124.342_113_404_262_1, 0.05),
        (500.0, 500.0, 0.491_589_0),
    ];
    for (k, x, p) in cases {
        let q = gamma_q(k / 2.0, x / 2.0);
        assert!(
            (q - p).abs() < 1e-4 * p.max(0.01),
            "Q({k}/2, {x}/2) = {q}, want {p}"
        );
    }
    let exp = vec![100.0; 50];
    let obs_shifted: Vec<f64> = (0..50).map(|i| if i < 25 { 130.0 } else { 70.0 }).collect();
    let (_, _, p) = pearson(&obs_shifted, &exp).unwrap();
    assert!(p < 1e-6, "shifted table: p = {p}");
    let mut rng = Pcg::new(3);
    let mut obs = vec![0.0; 50];
    for _ in 0..5000 {
        obs[rng.below(50)] += 1.0;
    }
    let (_, _, p) = pearson(&obs, &exp).unwrap();
    assert!(p > 1e-3, "uniform table: p = {p}");
}

/// `test_rng`'s parameters (tests/shaders/test_rng.wgsl).
#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct RngParams {
    count: u32,
    points: u32,
    first_index: u32,
    key: u32,
    dims: u32,
    pad: [u32; 3],
}

/// The sobol sampler's draws ([x, y, 1-D] per dimension) of `points` indices from
/// `first_index` for each of `keys` streams from `key`: `out[(k · points + i) · dims + d]`.
fn sobol_draws(keys: u32, points: u32, first_index: u32, key: u32, dims: u32) -> Vec<[f32; 4]> {
    let n = keys * points;
    let params = RngParams {
        count: n,
        points,
        first_index,
        key,
        dims,
        pad: [0; 3],
    };
    let buffers = veach::gpu::SceneBuffers::new(gpu(), &veach_tests::cornell()).unwrap();
    veach_tests::run_test_kernel(
        "test_rng",
        &buffers,
        &params,
        (n * dims) as usize,
        (n.div_ceil(64), 1),
    )
}

/// Whether `points` (2^m of them, in [0, 1)²) are a (0, m, 2)-net: every elementary interval
/// of area 2^-m (2^a by 2^(m−a) cells, for every a) holds exactly one point.
fn is_net(points: &[[f32; 2]]) -> Result<(), String> {
    let m = points.len().trailing_zeros();
    assert_eq!(points.len(), 1 << m);
    for a in 0..=m {
        let mut seen = vec![false; points.len()];
        for p in points {
            let (cx, cy) = (
                (p[0] * (1u32 << a) as f32) as usize,
                (p[1] * (1u32 << (m - a)) as f32) as usize,
            );
            let cell = cx * (1 << (m - a)) + cy;
            if std::mem::replace(&mut seen[cell], true) {
                return Err(format!(
                    "two points in cell ({cx}, {cy}) of {} by {}",
                    1 << a,
                    1 << (m - a)
                ));
            }
        }
    }
    Ok(())
}

/// The sobol sampler stratifies: for 8 streams and 4 dimensions, the first 256 passes of
/// each 2-D draw are a (0, 8, 2)-net (one point in every elementary interval of area 1/256,
/// whatever its shape), their first 64 a (0, 6, 2)-net, and passes 256..512 one too (a render
/// that starts at pass 256 stratifies as well); the 1-D draws put one point in each of 256
/// equal intervals. These hold exactly for an Owen-scrambled Sobol (0, 2)-sequence with a
/// nested-uniform index shuffle, and fail for independent points (256 uniform points fill
/// 162 of 256 intervals on average), for a wrong second Sobol dimension (the Pascal matrix),
/// or for a scramble or shuffle that is not nested (one that mixes in lower digits).
#[test]
fn sobol_draws_are_nets_in_every_dimension() {
    let (keys, dims) = (8u32, 4u32);
    for first in [0u32, 256] {
        let out = sobol_draws(keys, 256, first, 77, dims);
        for k in 0..keys {
            for d in 0..dims {
                let at = |i: u32| out[((k * 256 + i) * dims + d) as usize];
                let pts: Vec<[f32; 2]> = (0..256).map(|i| [at(i)[0], at(i)[1]]).collect();
                is_net(&pts)
                    .unwrap_or_else(|e| panic!("key {k}, dim {d}, passes from {first}: {e}"));
                if first == 0 {
                    is_net(&pts[..64])
                        .unwrap_or_else(|e| panic!("key {k}, dim {d}, first 64: {e}"));
                }
                let mut seen = [false; 256];
                for i in 0..256 {
                    let c = (at(i)[2] * 256.0) as usize;
                    assert!(
                        !std::mem::replace(&mut seen[c], true),
                        "key {k}, dim {d}: 1-D draws share interval {c}"
                    );
                }
            }
        }
    }
}

/// Two coordinates from the draws of two dimensions (`[x, y, 1-D, 0]` each).
type Pair = fn(&[f32; 4], &[f32; 4]) -> (f32, f32);

/// The sobol sampler randomises: one pass's point over 8192 streams (pixels) is uniform in
/// each 2-D draw, and the draws of different dimensions are independent, by Pearson's test on
/// 16 × 16 cells (32 expected per cell; p > 1e-4 for each of 6 tables: a false failure about
/// once in 1 700 runs). Streams that shared a scramble, or dimensions that shared one (the
/// same point in two dimensions of a path), fail it.
#[test]
fn sobol_draws_are_uniform_and_independent_across_streams_and_dimensions() {
    let (keys, dims) = (8192u32, 3u32);
    for index in [0u32, 5] {
        let out = sobol_draws(keys, 1, index, 1000, dims);
        let table = |f: Pair, d0: u32, d1: u32| {
            let mut obs = vec![0.0; 256];
            for k in 0..keys {
                let (x, y) = f(
                    &out[(k * dims + d0) as usize],
                    &out[(k * dims + d1) as usize],
                );
                obs[(x * 16.0) as usize * 16 + (y * 16.0) as usize] += 1.0;
            }
            pearson(&obs, &[f64::from(keys) / 256.0; 256]).unwrap()
        };
        let cases: [(&str, u32, u32, Pair); 3] = [
            ("2-D draw of dimension 0", 0, 0, |a, _| (a[0], a[1])),
            ("dimensions 0 and 1", 0, 1, |a, b| (a[0], b[0])),
            ("dimensions 1 and 2 (1-D draws)", 1, 2, |a, b| (a[2], b[2])),
        ];
        for (what, d0, d1, f) in cases {
            let (chi2, dof, p) = table(f, d0, d1);
            assert!(
                p > 1e-4,
                "pass {index}, {what}: chi² {chi2:.1} with {dof} dof, p = {p:.2e}"
            );
        }
    }
}
