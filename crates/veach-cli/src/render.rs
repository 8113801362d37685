//! `veach render`.

use anyhow::{Context, Result, bail};
use serde_json::json;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::time::Duration;
use veach::gpu::GpuContext;
use veach::{Method, RenderConfig, Renderer, Scene};

#[derive(clap::Args)]
pub struct RenderArgs {
    /// A .gltf or .glb file; without it, the built-in default scene (the Cornell box).
    scene: Option<PathBuf>,
    /// Output image: .exr (linear f32 RGB, with --aovs also the AOV channels) or .png
    /// (exposure, sRGB); with --passes or --part a partial film (.vfilm) for `veach merge`.
    #[arg(short, long, default_value = "render.png")]
    output: PathBuf,
    /// Rendering method: pt (path tracing), lt (light tracing), bpt (bidirectional), vpl
    /// (virtual point lights / instant radiosity), vcm (vertex connection and merging), ppm
    /// (progressive photon mapping).
    #[arg(long, default_value = "pt")]
    method: Method,
    /// Execution plan: auto (cpu on a CPU adapter such as lavapipe, wavefront on a GPU),
    /// wavefront (one device over all its path slots), cpu (one device per core, each
    /// rendering every n-th pass; on lavapipe each runs its work on its own thread).
    #[arg(long, default_value = "auto")]
    pub plan: veach::ExecutionPlan,
    /// Samples per pixel.
    #[arg(long, conflicts_with = "time")]
    spp: Option<u32>,
    /// Render for this many seconds instead of a fixed number of samples.
    #[arg(long)]
    time: Option<f64>,
    /// Image width in pixels.
    #[arg(long, default_value_t = 512)]
    width: u32,
    /// Image height in pixels.
    #[arg(long, default_value_t = 512)]
    height: u32,
    /// Maximum path length in edges (direct light is 2).
    #[arg(long, default_value_t = 10)]
    max_depth: u32,
    /// Random seed (the same seed gives the same image on the same adapter).
    #[arg(long, default_value_t = 0)]
    seed: u32,
    /// Where the paths' random numbers come from: sobol (Owen-scrambled Sobol points, one per
    /// pass: less error where the image is smooth; the variance AOV then usually
    /// overestimates the error) or independent (PCG streams: the variance AOV estimates each
    /// pixel's error).
    #[arg(long, default_value = "sobol")]
    sampler: veach::Sampler,
    /// Exposure multiplier for PNG output.
    #[arg(long, default_value_t = 1.0)]
    exposure: f32,
    /// MIS with the balance heuristic for pt and bpt (default: power heuristic).
    #[arg(long)]
    balance: bool,
    /// With --method bpt: write one EXR per technique (s, t) of path length ≤
    /// --technique-depth into this directory, MIS-weighted (they sum to the bpt image) and
    /// unweighted (the technique alone): s{S}_t{T}_weighted.exr, s{S}_t{T}_unweighted.exr.
    #[arg(long)]
    techniques: Option<PathBuf>,
    /// Largest path length of the per-technique images.
    #[arg(long, default_value_t = 4)]
    technique_depth: u32,
    /// With --method vpl: light subpaths per pass whose vertices become the pass's virtual
    /// point lights (each pass draws a new set).
    #[arg(long, default_value_t = 2048)]
    vpls: u32,
    /// With --method vpl: clamp the connection term (max rgb of f·G·f) to this value; the
    /// energy removed is reported in the stats. Default: unclamped (unbiased).
    #[arg(long)]
    clamp: Option<f32>,
    /// With --method vpl: leave out the caustic splats (light subpath vertices reached
    /// through a mirror or glass connected to the camera), which are on by default.
    #[arg(long)]
    no_vpl_caustics: bool,
    /// With --method bpt: cache (the default: each camera vertex connects to vertices drawn
    /// from a light vertex cache shared by the sub-pass) or per-path (each camera subpath
    /// connects to every vertex of its own light subpath).
    #[arg(long)]
    light_vertices: Option<veach::LightVertices>,
    /// With --method vcm or ppm: the first pass's merge radius in scene units (default: 0.01
    /// of the scene's bounding-sphere radius); pass i merges within r · i^((alpha − 1)/2).
    #[arg(long)]
    radius: Option<f32>,
    /// With --method vcm or ppm: the radius schedule's alpha, in (0, 1] (1: constant radius).
    #[arg(long)]
    alpha: Option<f32>,
    /// Time each GPU stage (timestamp queries) and report it in the stats.
    #[arg(long)]
    profile: bool,
    /// Write render statistics as JSON to this file.
    #[arg(long)]
    stats: Option<PathBuf>,
    #[command(flatten)]
    environment: crate::environment::EnvironmentArgs,
    #[command(flatten)]
    camera: crate::camera::CameraArgs,
    /// Also write these AOVs as channels of the output EXR: a comma-separated list of
    /// variance (variance.R/G/B: of each pixel's mean), albedo (albedo.R/G/B) and normal
    /// (normal.X/Y/Z) at the first non-delta camera vertex, depth (depth.Z: distance to the
    /// first hit), spp (camera paths per pixel), or all.
    #[arg(long)]
    aovs: Option<String>,
    /// Render only sample passes A..B (A included, B not) of the --spp passes into a partial
    /// film (-o NAME.vfilm); `veach merge` adds partial films of disjoint passes into the
    /// image of one render of all of them.
    #[arg(long, conflicts_with_all = ["time", "part"])]
    passes: Option<String>,
    /// Render part I of N (I from 0) of the --spp passes into a partial film (-o NAME.vfilm):
    /// passes I·spp/N .. (I+1)·spp/N. For job arrays: Kubernetes' JOB_COMPLETION_INDEX or
    /// Slurm's SLURM_ARRAY_TASK_ID as I.
    #[arg(long, conflicts_with = "time")]
    part: Option<String>,
    /// Print nothing but warnings and errors (no progress bar, no summary line).
    #[arg(long)]
    quiet: bool,
    /// Print one JSON line per finished pass on standard output ({"event": "progress",
    /// "passes", "passes_total" (null with --time and no --spp), "elapsed_s"}) and one
    /// {"event": "done", …} at the end, for job managers; no progress bar.
    #[arg(long)]
    json_progress: bool,
}

/// Fails early (before rendering) if `path` cannot be written.
fn check_writable(path: &Path, what: &str) -> Result<()> {
    std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(path)
        .with_context(|| format!("cannot write the {what} {}", path.display()))?;
    Ok(())
}

/// The passes `(first, count)` of `--passes A..B` or `--part I/N` among `spp`.
fn pass_range(args: &RenderArgs, spp: u32) -> Result<Option<(u32, u32)>> {
    if let Some(p) = &args.passes {
        let parsed = p.split_once("..").and_then(|(a, b)| {
            Some((a.trim().parse::<u32>().ok()?, b.trim().parse::<u32>().ok()?))
        });
        let Some((a, b)) = parsed else {
            bail!("--passes {p}: use A..B, e.g. 0..16");
        };
        if a >= b {
            bail!("--passes {p}: the range is empty (A must be below B)");
        }
        if args.spp.is_some() && b > spp {
            bail!("--passes {p}: past the {spp} passes of --spp");
        }
        return Ok(Some((a, b - a)));
    }
    if let Some(p) = &args.part {
        let parsed = p.split_once('/').and_then(|(i, n)| {
            Some((i.trim().parse::<u64>().ok()?, n.trim().parse::<u64>().ok()?))
        });
        let Some((i, n)) = parsed.filter(|&(i, n)| n > 0 && i < n) else {
            bail!("--part {p}: use I/N with 0 <= I < N, e.g. 0/4");
        };
        let (a, b) = (i * u64::from(spp) / n, (i + 1) * u64::from(spp) / n);
        if a == b {
            bail!("--part {p}: part {i} of {n} holds none of the {spp} passes (use fewer parts)");
        }
        return Ok(Some((a as u32, (b - a) as u32)));
    }
    Ok(None)
}

pub fn run(args: &RenderArgs) -> Result<()> {
    let ext = args
        .output
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    let partial = args.passes.is_some() || args.part.is_some();
    if partial && ext.as_deref() != Some("vfilm") {
        bail!(
            "output {}: --passes and --part write a partial film: use a .vfilm file name",
            args.output.display()
        );
    }
    if !partial && !matches!(ext.as_deref(), Some("exr" | "png")) {
        bail!(
            "output {}: use a .exr or .png file name",
            args.output.display()
        );
    }
    let aovs = match &args.aovs {
        Some(list) => veach::film::Aov::parse_list(list)?,
        None => Vec::new(),
    };
    if !aovs.is_empty() && ext.as_deref() == Some("png") {
        bail!("--aovs: AOVs are written as EXR channels: use a .exr output");
    }
    let spp = match (args.spp, args.time) {
        (Some(s), _) => s,
        (None, Some(_)) => 0,
        (None, None) => 64,
    };
    let range = pass_range(args, spp)?;
    if let Some(t) = args.time
        && !(t.is_finite() && t > 0.0)
    {
        bail!("--time {t}: must be a positive number of seconds");
    }
    let config = RenderConfig {
        method: args.method,
        width: args.width,
        height: args.height,
        spp,
        time_budget: args.time.map(Duration::from_secs_f64),
        max_depth: args.max_depth,
        seed: args.seed,
        max_paths_in_flight: None,
        profile: args.profile,
        balance_heuristic: args.balance,
        technique_depth: if args.techniques.is_some() {
            args.technique_depth
        } else {
            0
        },
        vpl: veach::VplOptions {
            count: args.vpls,
            clamp: args.clamp,
            caustics: !args.no_vpl_caustics,
        },
        light_vertices: args.light_vertices.unwrap_or_default(),
        merge: veach::MergeOptions {
            radius: args.radius,
            alpha: args.alpha.unwrap_or(veach::MergeOptions::default().alpha),
        },
        aovs: aovs.iter().any(|a| a.needs_render_aovs()),
        first_pass: range.map_or(0, |r| r.0),
        sampler: args.sampler,
    };
    note_sobol_variance(args.sampler == veach::Sampler::Sobol, &aovs);
    let config = RenderConfig {
        spp: range.map_or(config.spp, |r| r.1),
        ..config
    };
    if args.light_vertices.is_some() && args.method != Method::Bpt {
        bail!("--light-vertices needs --method bpt");
    }
    if args.clamp.is_some() && args.method != Method::Vpl {
        bail!("--clamp needs --method vpl");
    }
    if (args.radius.is_some() || args.alpha.is_some()) && !args.method.merges() {
        bail!("--radius and --alpha need --method vcm or ppm");
    }
    if args.no_vpl_caustics && args.method != Method::Vpl {
        bail!("--no-vpl-caustics needs --method vpl");
    }
    if let Some(dir) = &args.techniques {
        if args.method != Method::Bpt {
            bail!("--techniques needs --method bpt");
        }
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    }
    let path = args
        .scene
        .clone()
        .unwrap_or_else(|| PathBuf::from(crate::DEFAULT_SCENE));
    let existed = args.output.exists();
    check_writable(&args.output, "output image")?;
    if let Some(s) = &args.stats {
        check_writable(s, "stats file")?;
    }
    let result = render(args, &config, &path, &aovs, partial);
    if result.is_err() && !existed {
        let _ = std::fs::remove_file(&args.output);
    }
    result
}

fn render(
    args: &RenderArgs,
    config: &RenderConfig,
    path: &Path,
    aovs: &[veach::film::Aov],
    partial: bool,
) -> Result<()> {
    let mut scene = Scene::from_gltf(path)?;
    args.environment.apply(&mut scene)?;
    args.camera
        .apply(&mut scene, config.width, config.height, args.quiet)?;
    for w in &scene.stats.warnings {
        eprintln!("warning: {w}");
    }
    if scene.emissive_triangles().is_empty()
        && scene.lights.is_empty()
        && scene.environment.is_none()
    {
        eprintln!(
            "warning: {} has no emitters (no emissive material, no punctual light, no --environment or --background): the image will be black",
            path.display()
        );
    }
    let ctx = GpuContext::new()?;
    log::info!("adapter: {}", ctx.adapter_summary());
    let renderer = Renderer::for_plan(&ctx, args.plan, &scene)?;
    log::info!(
        "execution plan: {} ({} devices)",
        args.plan.resolve(&ctx),
        renderer.devices()
    );
    let bar = if std::io::stderr().is_terminal() && !args.quiet && !args.json_progress {
        let b = match config.time_budget {
            Some(t) => indicatif::ProgressBar::new(t.as_millis() as u64),
            None => indicatif::ProgressBar::new(u64::from(config.spp)),
        };
        b.set_style(
            indicatif::ProgressStyle::with_template(
                "{bar:40} {pos}/{len} {msg} [{elapsed_precise}]",
            )
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        Some(b)
    } else {
        None
    };
    let mut progress = |p: &veach::Progress| {
        if args.json_progress {
            let total = (p.passes_total != u32::MAX).then_some(p.passes_total);
            println!(
                "{}",
                json!({
                    "event": "progress",
                    "passes": p.passes_done,
                    "passes_total": total,
                    "elapsed_s": p.elapsed.as_secs_f64(),
                })
            );
        }
        if let Some(b) = &bar {
            if config.time_budget.is_some() {
                b.set_position(p.elapsed.as_millis() as u64);
                b.set_message(format!("{} spp", p.passes_done));
            } else {
                b.set_position(u64::from(p.passes_done));
            }
        }
        true
    };
    let out = if partial {
        // A slice of the passes: pass by pass, then the sums as a partial film.
        let mut r = renderer.progressive(config)?;
        while r.passes() < config.spp {
            let before = r.passes();
            r.run_passes(config.spp - r.passes())?;
            for passes_done in before + 1..=r.passes() {
                progress(&veach::Progress {
                    passes_done,
                    passes_total: config.spp,
                    elapsed: r.elapsed(),
                });
            }
        }
        r.partial_film()?.save(&args.output)?;
        r.finish()?
    } else {
        renderer.render_with_progress(config, &mut progress)?
    };
    if let Some(b) = &bar {
        b.finish_and_clear();
    }
    if !partial {
        if aovs.is_empty() {
            out.film.mean.save(&args.output, args.exposure)?;
        } else {
            out.film.save_exr_with(&args.output, aovs)?;
        }
    }
    if let Some(dir) = &args.techniques {
        for t in &out.film.techniques {
            t.weighted
                .save(dir.join(format!("s{}_t{}_weighted.exr", t.s, t.t)), 1.0)?;
            t.unweighted
                .save(dir.join(format!("s{}_t{}_unweighted.exr", t.s, t.t)), 1.0)?;
        }
        if !args.quiet {
            eprintln!(
                "{}: {} techniques",
                dir.display(),
                out.film.techniques.len()
            );
        }
    }
    let s = &out.stats;
    let rays = s.extension_rays + s.shadow_rays;
    let nan_pixels = out.film.mean.non_finite_pixels();
    if args.json_progress {
        println!(
            "{}",
            json!({
                "event": "done",
                "output": args.output.display().to_string(),
                "spp": out.film.samples,
                "wall_s": s.wall_s,
                "cancelled": s.cancelled,
            })
        );
    }
    if !args.quiet {
        eprintln!(
            "{}: {}x{} {} spp, {} in {:.2} s ({:.2} M paths/s, {:.2} M rays/s)",
            args.output.display(),
            config.width,
            config.height,
            out.film.samples,
            config.method,
            s.wall_s,
            s.paths as f64 / s.render_s.max(1e-9) / 1e6,
            rays as f64 / s.render_s.max(1e-9) / 1e6
        );
        for (stage, t) in &s.stage_seconds {
            eprintln!("  {stage:<20} {:>8.3} s GPU", t);
        }
    }
    if let Some(stats_path) = &args.stats {
        let j = json!({
            "scene": path.display().to_string(),
            "method": config.method.to_string(),
            "width": config.width,
            "height": config.height,
            "spp": out.film.samples,
            "passes": { "first": config.first_pass, "end": config.first_pass + out.film.samples },
            "aovs": aovs.iter().map(|a| format!("{a:?}").to_lowercase()).collect::<Vec<_>>(),
            "max_depth": config.max_depth,
            "seed": config.seed,
            "sampler": config.sampler.to_string(),
            "wall_s": s.wall_s,
            "render_s": s.render_s,
            "paths": s.paths,
            "paths_per_s": s.paths as f64 / s.render_s.max(1e-9),
            "rays": { "extension": s.extension_rays, "shadow": s.shadow_rays, "total": rays },
            "rays_per_s": rays as f64 / s.render_s.max(1e-9),
            "nan_pixels": nan_pixels,
            "nan_samples_discarded": s.nan_samples_discarded,
            "russian_roulette_kills": s.russian_roulette_kills,
            "cancelled": s.cancelled,
            "memory": {
                "paths_in_flight": s.paths_in_flight,
                "path_state_bytes": s.path_state_bytes,
                "bytes_per_path_in_flight": s.path_state_bytes as f64 / f64::from(s.paths_in_flight.max(1)),
                "film_bytes": s.film_bytes,
                "scene_bytes": s.scene_bytes,
                "texture_bytes": s.texture_bytes,
            },
            "pipelines": s.pipelines,
            "cannot_sample": s.cannot_sample,
            "light_vertices": if config.method == Method::Bpt {
                json!(config.light_vertices.to_string())
            } else {
                serde_json::Value::Null
            },
            "vpl": if config.method == Method::Vpl {
                json!({
                    "light_paths_per_pass": config.vpl.count,
                    "clamp": config.vpl.clamp,
                    "caustics": config.vpl.caustics,
                    "virtual_point_lights": s.virtual_point_lights,
                    "clamped_energy_fraction": s.vpl_clamped_energy,
                })
            } else {
                serde_json::Value::Null
            },
            "merge": if config.method.merges() {
                json!({
                    "alpha": config.merge.alpha,
                    "final_radius": s.merge_radius,
                })
            } else {
                serde_json::Value::Null
            },
            "stage_seconds": s.stage_seconds.iter().map(|(k, v)| (k.clone(), json!(v))).collect::<serde_json::Map<_, _>>(),
            "adapter": renderer.context().adapter_summary(),
            "plan": args.plan.resolve(renderer.context()).to_string(),
            "devices": renderer.devices(),
        });
        std::fs::write(stats_path, serde_json::to_string_pretty(&j)?)
            .with_context(|| format!("writing {}", stats_path.display()))?;
    }
    Ok(())
}

/// The note that `render` and `merge` print where the variance AOV is written from sobol
/// passes, which are correlated: the variance then usually overestimates the error.
pub(crate) fn note_sobol_variance(sobol: bool, aovs: &[veach::film::Aov]) {
    if sobol && aovs.contains(&veach::film::Aov::Variance) {
        eprintln!(
            "note: with the sobol sampler the variance AOV usually overestimates the error \
             (its passes are correlated); --sampler independent for an estimate"
        );
    }
}
