//! `veach bench`: BVH build time and ray throughput on procedural scenes, and paths/s of each
//! method on the default Cornell box.

use anyhow::Result;
use glam::Vec3;
use serde_json::json;
use std::path::PathBuf;
use veach::Scene;
use veach::bvh::Bvh;
use veach::gpu::layout::GpuRay;
use veach::gpu::raycast::CastKind;
use veach::gpu::{GpuContext, RayCaster, ReferenceCaster, SceneBuffers};
use veach::scene::procedural::sphere_field;

#[derive(clap::Args)]
pub struct BenchArgs {
    /// Write the results as JSON to this file.
    #[arg(long)]
    json: Option<PathBuf>,
    /// Smaller scenes and fewer runs (under a minute on lavapipe).
    #[arg(long)]
    quick: bool,
    /// Triangle counts of the procedural scenes, comma-separated (default 10k, 100k, 1M, 4M;
    /// 10k, 100k with --quick).
    #[arg(long, value_delimiter = ',')]
    triangles: Vec<usize>,
    /// Skip the per-method Cornell box measurements (ray casting only).
    #[arg(long)]
    rays_only: bool,
    /// Measure the methods on this execution plan only (auto, wavefront, cpu); without it,
    /// on both wavefront and cpu.
    #[arg(long)]
    pub plan: Option<veach::ExecutionPlan>,
}

/// A tiny deterministic generator for benchmark rays.
struct Lcg(u64);
impl Lcg {
    fn f(&mut self) -> f32 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((self.0 >> 40) as f32) / (1u64 << 24) as f32
    }
    fn sphere(&mut self) -> Vec3 {
        let z = 2.0 * self.f() - 1.0;
        let phi = std::f32::consts::TAU * self.f();
        let r = (1.0 - z * z).max(0.0).sqrt();
        Vec3::new(r * phi.cos(), r * phi.sin(), z)
    }
}

/// Incoherent rays: random origins in the scene's box, uniformly random directions.
fn incoherent_rays(n: usize, seed: u64) -> Vec<GpuRay> {
    let mut rng = Lcg(seed);
    (0..n)
        .map(|_| {
            let o = Vec3::new(rng.f(), rng.f(), rng.f()) * 2.0 - 1.0;
            GpuRay::new(o, rng.sphere(), 0.0, f32::MAX)
        })
        .collect()
}

/// Coherent rays: a pinhole camera's primary rays, row by row, looking at the scene.
fn camera_rays(side: usize) -> Vec<GpuRay> {
    let eye = Vec3::new(0.3, 0.4, 3.2);
    let fwd = (Vec3::ZERO - eye).normalize();
    let right = fwd.cross(Vec3::Y).normalize();
    let up = right.cross(fwd);
    let tan = (25f32.to_radians()).tan();
    let mut rays = Vec::with_capacity(side * side);
    for y in 0..side {
        for x in 0..side {
            let sx = ((x as f32 + 0.5) / side as f32 * 2.0 - 1.0) * tan;
            let sy = (1.0 - (y as f32 + 0.5) / side as f32 * 2.0) * tan;
            rays.push(GpuRay::new(
                eye,
                (fwd + right * sx + up * sy).normalize(),
                0.0,
                f32::MAX,
            ));
        }
    }
    rays
}

/// The host's CPU model, family and model numbers and widest vector extension (from
/// /proc/cpuinfo where there is one) and its logical cores: a CPU adapter's figures are the
/// host's, and they differ by 3x between machines of one name (an "AMD EPYC" may be a Zen 3
/// without AVX-512 or a Zen 4 with it).
fn host_cpu() -> String {
    let info = std::fs::read_to_string("/proc/cpuinfo").unwrap_or_default();
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    describe_cpu(&info, threads)
}

/// [`host_cpu`] from the text of /proc/cpuinfo (empty where there is none).
fn describe_cpu(info: &str, threads: usize) -> String {
    let field = |name: &str| {
        info.lines()
            .find(|l| l.split(':').next().is_some_and(|k| k.trim() == name))
            .and_then(|l| l.split_once(':'))
            .map(|(_, v)| v.trim().to_string())
    };
    let model = field("model name").unwrap_or_else(|| std::env::consts::ARCH.to_string());
    let mut details = Vec::new();
    if let (Some(family), Some(number)) = (field("cpu family"), field("model")) {
        details.push(format!("family {family} model {number}"));
    }
    if let Some(flags) = field("flags") {
        let has = |f: &str| flags.split_whitespace().any(|x| x == f);
        if let Some(simd) = ["avx512f", "avx2", "avx", "sse4_2"]
            .into_iter()
            .find(|f| has(f))
        {
            details.push(simd.to_string());
        }
    }
    if details.is_empty() {
        format!("{model}, {threads} logical cores")
    } else {
        format!("{model} ({}), {threads} logical cores", details.join(", "))
    }
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    v[v.len() / 2]
}

pub fn run(args: &BenchArgs) -> Result<()> {
    let ctx = GpuContext::new()?;
    println!("adapter: {}", ctx.adapter_summary());
    let host = host_cpu();
    println!("host: {host}");
    let caster = RayCaster::new(&ctx)?;
    let sizes: &[usize] = if !args.triangles.is_empty() {
        &args.triangles
    } else if args.quick {
        &[10_000, 100_000]
    } else {
        &[10_000, 100_000, 1_000_000, 4_000_000]
    };
    let runs = if args.quick { 3 } else { 5 };
    let n_rays = if args.quick { 1 << 18 } else { 1 << 20 };
    let side = if args.quick { 512 } else { 1024 };
    let incoherent = incoherent_rays(n_rays, 7);
    let coherent = camera_rays(side);
    println!(
        "{:>10} {:>9} {:>6} {:>8} {:>10} | Mrays/s (wall, median of {runs}) {:>10} {:>10} {:>10} {:>10} | {:>9} {:>6}",
        "triangles",
        "nodes",
        "depth",
        "SAH",
        "build ms",
        "incoh-CH",
        "incoh-AH",
        "coh-CH",
        "coh-AH",
        "plain-CH",
        "ratio"
    );
    let mut rows = Vec::new();
    for &target in sizes {
        let (p, t) = sphere_field(target);
        let mut scene = Scene::new();
        let m = scene.add_material(veach::Material::diffuse(Vec3::splat(0.5)));
        scene.add_mesh(&p, &[], &t, m)?;
        // Build time: median of several builds (the first warms the thread pool).
        let mut builds = Vec::new();
        let mut bvh = None;
        for _ in 0..runs.min(3) {
            let b = Bvh::build_with_binary_tree(&scene.positions, &scene.triangles);
            builds.push(b.stats.build_seconds);
            bvh = Some(b);
        }
        let bvh = bvh.expect("at least one build");
        let stats = bvh.stats.clone();
        let build_ms = median(builds) * 1e3;
        // The textbook kernel on the same BVH (storage buffers: skipped where they exceed a
        // binding).
        let reference = ReferenceCaster::new(&ctx, &bvh).ok();
        let buffers = match SceneBuffers::from_bvh(&ctx, &scene, bvh) {
            Ok(b) => b,
            Err(e) => {
                println!("{:>10} skipped: {e}", scene.triangles.len());
                rows.push(json!({"triangles": scene.triangles.len(), "skipped": e.to_string(), "build_ms": build_ms, "nodes": stats.nodes}));
                continue;
            }
        };
        // The textbook kernel on the same incoherent rays, timed in turn with Veach's
        // incoherent closest hit (one run of each per round) so that both see the same
        // machine state: the ratio of the two is the figure that matters.
        let reference_batch = match &reference {
            Some(reference) => {
                let batch = reference.upload(&incoherent)?;
                reference.run(&batch, 1)?; // warm-up
                Some((reference, batch))
            }
            None => None,
        };
        let mut plain_times = Vec::new();
        let mut rates = Vec::new();
        let mut gpu_rates = Vec::new();
        for (c, (rays, kind)) in [
            (&incoherent, CastKind::Closest),
            (&incoherent, CastKind::Any),
            (&coherent, CastKind::Closest),
            (&coherent, CastKind::Any),
        ]
        .into_iter()
        .enumerate()
        {
            let batch = caster.upload(kind, rays)?;
            caster.run(&buffers, &batch, 1)?; // warm-up
            // A cast that the driver's loop limit cut short would be timed for less work.
            batch.check_complete(&ctx)?;
            let mut times: Vec<(f64, Option<f64>)> = Vec::new();
            for _ in 0..runs {
                times.push(caster.run_timed(&buffers, &batch, 1)?);
                if let (0, Some((reference, plain))) = (c, &reference_batch) {
                    plain_times.push(reference.run(plain, 1)?);
                }
            }
            let wall = median(times.iter().map(|t| t.0).collect());
            let gpu: Option<Vec<f64>> = times.iter().map(|t| t.1).collect();
            rates.push(rays.len() as f64 / wall / 1e6);
            gpu_rates.push(gpu.map(|g| rays.len() as f64 / median(g) / 1e6));
        }
        let plain =
            (!plain_times.is_empty()).then(|| incoherent.len() as f64 / median(plain_times) / 1e6);
        println!(
            "{:>10} {:>9} {:>6} {:>8.1} {:>10.1} | {:>42.2} {:>10.2} {:>10.2} {:>10.2} | {:>9} {:>6}",
            scene.triangles.len(),
            stats.nodes,
            stats.depth,
            stats.sah_cost,
            build_ms,
            rates[0],
            rates[1],
            rates[2],
            rates[3],
            plain.map_or("-".into(), |p| format!("{p:.2}")),
            plain.map_or("-".into(), |p| format!("{:.2}", rates[0] / p)),
        );
        rows.push(json!({
            "triangles": scene.triangles.len(),
            "nodes": stats.nodes,
            "depth": stats.depth,
            "sah_cost": stats.sah_cost,
            "build_ms": build_ms,
            "gpu_bytes": buffers.bytes,
            "gpu_bytes_per_triangle": buffers.bytes as f64 / scene.triangles.len() as f64,
            "incoherent_closest_mrays_s": rates[0],
            "incoherent_any_mrays_s": rates[1],
            "coherent_closest_mrays_s": rates[2],
            "coherent_any_mrays_s": rates[3],
            "reference_incoherent_closest_mrays_s": plain,
            "incoherent_closest_speedup_over_reference": plain.map(|p| rates[0] / p),
            "gpu_timestamp_mrays_s": {
                "incoherent_closest": gpu_rates[0],
                "incoherent_any": gpu_rates[1],
                "coherent_closest": gpu_rates[2],
                "coherent_any": gpu_rates[3],
            },
        }));
        if let [Some(a), Some(b), Some(c), Some(d)] = gpu_rates[..] {
            println!(
                "{:>10} {:>9} {:>6} {:>8} {:>10} | {:>42.2} {:>10.2} {:>10.2} {:>10.2}",
                "", "", "", "", "GPU time", a, b, c, d
            );
        }
    }
    let methods = if args.rays_only {
        Vec::new()
    } else {
        bench_methods(&ctx, args, runs)?
    };
    if let Some(path) = &args.json {
        let out = json!({
            "methods": methods,
            "adapter": ctx.adapter_summary(),
            "host": host,
            "timing": "Mrays/s fields: wall clock per submission (includes submit and wait), median of runs; gpu_timestamp_mrays_s: from timestamp queries around the dispatch, where the adapter has them",
            "rays_incoherent": n_rays,
            "rays_coherent": side * side,
            "scenes": rows,
        });
        std::fs::write(path, serde_json::to_string_pretty(&out)?)?;
        println!("wrote {}", path.display());
    }
    Ok(())
}

/// paths/s and rays/s of each method on the default Cornell box at 256×256, max depth 10,
/// on each execution plan (`--plan`, or wavefront and cpu).
fn bench_methods(
    ctx: &GpuContext,
    args: &BenchArgs,
    runs: usize,
) -> Result<Vec<serde_json::Value>> {
    let scene = Scene::from_gltf(crate::DEFAULT_SCENE)?;
    let plans = match args.plan {
        Some(p) => vec![p.resolve(ctx)],
        None => vec![veach::ExecutionPlan::Wavefront, veach::ExecutionPlan::Cpu],
    };
    let threads = std::env::var("LP_NUM_THREADS").unwrap_or_else(|_| "unset".into());
    let mut methods = Vec::new();
    for plan in plans {
        let renderer = veach::Renderer::for_plan(ctx, plan, &scene)?;
        println!(
            "plan {plan}: {} device(s) (LP_NUM_THREADS={threads})",
            renderer.devices()
        );
        methods.extend(bench_plan(&renderer, plan, args, runs)?);
    }
    Ok(methods)
}

/// [`bench_methods`] on one plan's renderer.
fn bench_plan(
    renderer: &veach::Renderer,
    plan: veach::ExecutionPlan,
    args: &BenchArgs,
    runs: usize,
) -> Result<Vec<serde_json::Value>> {
    let spp = if args.quick { 4 } else { 16 };
    let mut methods = Vec::new();
    println!(
        "{:>12} {:>12} {:>12} {:>12} {:>12} {:>10} {:>10}   (Cornell box 256x256, max depth 10, {spp} spp, median of {runs})",
        "method", "M paths/s", "M rays/s", "ext rays", "shadow rays", "in flight", "B/path"
    );
    // A pass per device at least, so that every device renders.
    let devices = renderer.devices() as u32;
    // vpl: every pixel connects to every VPL, so its cost per pass grows with the VPL count;
    // it is measured with 128 light subpaths per pass (about 300 VPLs here), 1 pass per
    // device.
    let vpl_paths = 128;
    use veach::LightVertices::{Cache, PerPath};
    for (name, method, light_vertices) in [
        ("pt", veach::Method::Pt, PerPath),
        ("lt", veach::Method::Lt, PerPath),
        ("bpt", veach::Method::Bpt, Cache),
        ("bpt-per-path", veach::Method::Bpt, PerPath),
        ("vpl", veach::Method::Vpl, PerPath),
        ("vcm", veach::Method::Vcm, PerPath),
        ("ppm", veach::Method::Ppm, PerPath),
    ] {
        let cfg = veach::RenderConfig {
            method,
            light_vertices,
            width: 256,
            height: 256,
            spp: if method == veach::Method::Vpl {
                devices
            } else {
                spp.max(devices)
            },
            max_depth: 10,
            vpl: veach::VplOptions {
                count: vpl_paths,
                clamp: None,
                ..Default::default()
            },
            ..Default::default()
        };
        renderer.render(&veach::RenderConfig {
            spp: devices,
            ..cfg.clone()
        })?; // warm-up (every device compiles its pipelines)
        let mut outs: Vec<veach::RenderOutput> = (0..runs)
            .map(|_| renderer.render(&cfg))
            .collect::<Result<_, _>>()?;
        outs.sort_by(|a, b| a.stats.render_s.total_cmp(&b.stats.render_s));
        let s = &outs[outs.len() / 2].stats;
        let rays = s.extension_rays + s.shadow_rays;
        let paths_s = s.paths as f64 / s.render_s / 1e6;
        let rays_s = rays as f64 / s.render_s / 1e6;
        let per_path = s.path_state_bytes as f64 / f64::from(s.paths_in_flight.max(1));
        println!(
            "{:>12} {:>12.3} {:>12.3} {:>12} {:>12} {:>10} {:>10.0}",
            name, paths_s, rays_s, s.extension_rays, s.shadow_rays, s.paths_in_flight, per_path
        );
        // Vertex merging: the grid's build and the merges per pass, from one profiled render
        // (GPU timestamps; null where the adapter has none).
        let merge_stages = if method.merges() {
            let p = renderer.render(&veach::RenderConfig {
                profile: true,
                ..cfg.clone()
            })?;
            let stage = |names: &[&str]| -> Option<f64> {
                let t: Vec<f64> = p
                    .stats
                    .stage_seconds
                    .iter()
                    .filter(|(k, _)| names.contains(&k.as_str()))
                    .map(|(_, v)| *v)
                    .collect();
                (!t.is_empty()).then(|| t.iter().sum::<f64>() / f64::from(cfg.spp))
            };
            let grid = stage(&["grid_count", "grid_scan", "grid_scatter"]);
            let merge = stage(&["merge"]);
            if let (Some(g), Some(m)) = (grid, merge) {
                println!(
                    "{:>12} grid build {:.2} ms per pass, merging {:.2} ms per pass, final radius {:.4}",
                    "",
                    g * 1e3,
                    m * 1e3,
                    p.stats.merge_radius.unwrap_or(0.0)
                );
            }
            json!({
                "grid_build_s_per_pass": grid,
                "merge_s_per_pass": merge,
                "final_radius": p.stats.merge_radius,
            })
        } else {
            json!(null)
        };
        methods.push(json!({
            "method": method.to_string(),
            "name": name,
            "plan": plan.to_string(),
            "devices": devices,
            "light_vertices": if method == veach::Method::Bpt { json!(light_vertices.to_string()) } else { json!(null) },
            "width": 256, "height": 256, "max_depth": 10, "spp": cfg.spp,
            "vpl_light_paths": if method == veach::Method::Vpl { json!(vpl_paths) } else { json!(null) },
            "virtual_point_lights": s.virtual_point_lights,
            "render_s": s.render_s,
            "paths_per_s": paths_s * 1e6,
            "rays_per_s": rays_s * 1e6,
            "extension_rays": s.extension_rays,
            "shadow_rays": s.shadow_rays,
            "paths_in_flight": s.paths_in_flight,
            "path_state_bytes": s.path_state_bytes,
            "gpu_bytes_per_path_in_flight": per_path,
            "merging": merge_stages,
        }));
    }
    Ok(methods)
}

#[cfg(test)]
mod tests {
    use super::describe_cpu;

    #[test]
    fn the_host_cpu_names_its_family_model_and_vector_width() {
        let zen3 = "processor\t: 0\nvendor_id\t: AuthenticAMD\ncpu family\t: 25\nmodel\t\t: 1\n\
                    model name\t: AMD EPYC\nflags\t\t: fpu sse4_2 avx avx2 fma\n";
        assert_eq!(
            describe_cpu(zen3, 2),
            "AMD EPYC (family 25 model 1, avx2), 2 logical cores"
        );
        let zen4 = zen3
            .replace("model\t\t: 1", "model\t\t: 17")
            .replace("fma", "fma avx512f");
        assert_eq!(
            describe_cpu(&zen4, 2),
            "AMD EPYC (family 25 model 17, avx512f), 2 logical cores"
        );
        assert_eq!(
            describe_cpu("", 4),
            format!("{}, 4 logical cores", std::env::consts::ARCH)
        );
    }
}
