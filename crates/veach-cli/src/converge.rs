//! `veach converge`: error against time for each method at an equal wall-clock budget, as a CSV,
//! a log-log chart, the methods' images and an equal-time side-by-side picture with a zoomed
//! crop.

use anyhow::{Context, Result, bail};
use plotters::prelude::*;
use serde_json::json;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};
use veach::gpu::GpuContext;
use veach::{Image, LightVertices, Method, RenderConfig, Renderer, Scene};

#[derive(clap::Args)]
pub struct ConvergeArgs {
    /// A .gltf or .glb file; without it, the built-in default scene (the Cornell box).
    scene: Option<PathBuf>,
    /// Execution plan: auto (cpu on a CPU adapter such as lavapipe, wavefront on a GPU),
    /// wavefront (one device over all its path slots), cpu (one device per core, each
    /// rendering every n-th pass; on lavapipe each runs its work on its own thread).
    #[arg(long, default_value = "auto")]
    pub plan: veach::ExecutionPlan,
    /// Reference image (linear EXR) to measure the error against; without it, one is rendered
    /// with --reference-method for --reference-multiple × --budget seconds (and saved as
    /// reference.exr).
    #[arg(long)]
    reference: Option<PathBuf>,
    /// The method of the rendered reference (an unbiased one, or vcm for the paths only
    /// merging samples well).
    #[arg(long, default_value = "bpt")]
    reference_method: Method,
    /// Methods to compare, comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "pt,lt,bpt,vpl,vcm,ppm")]
    methods: Vec<Method>,
    /// Wall-clock rendering seconds per method (the time axis counts rendering only, after an
    /// untimed warm-up pass, not the read-backs that measure the error).
    #[arg(long, default_value_t = 10.0)]
    budget: f64,
    /// Output directory: convergence.csv, convergence.png, `<method>.exr`, equal-time.png,
    /// summary.json (and reference.exr when it is rendered here).
    #[arg(long, default_value = "converge")]
    out: PathBuf,
    /// Image width (default: the reference's, else 128).
    #[arg(long)]
    width: Option<u32>,
    /// Image height (default: the reference's, else 128).
    #[arg(long)]
    height: Option<u32>,
    /// Maximum path length in edges, for every method and the rendered reference.
    #[arg(long, default_value_t = 10)]
    max_depth: u32,
    /// Random seed.
    #[arg(long, default_value_t = 0)]
    seed: u32,
    /// The sampler of the methods and of a reference rendered here: sobol or independent
    /// (`veach render --sampler`).
    #[arg(long, default_value = "sobol")]
    sampler: veach::Sampler,
    /// vpl: light subpaths per pass (every pixel connects to all their vertices).
    #[arg(long, default_value_t = 256)]
    vpls: u32,
    /// vpl: also run vpl with its connection term clamped to this value, as `vpl-clamped`
    /// (vpl itself stays unclamped), with the energy clamping removed in the CSV.
    #[arg(long)]
    clamp: Option<f32>,
    /// vcm, ppm: the first pass's merge radius in scene units (default: 0.01 of the scene's
    /// bounding-sphere radius).
    #[arg(long)]
    radius: Option<f32>,
    /// vcm, ppm: the radius schedule's alpha (pass i merges within r · i^((alpha − 1)/2)).
    #[arg(long, default_value_t = 0.75)]
    alpha: f32,
    /// bpt: also run bpt with per-path light vertices (`--light-vertices per-path` of `veach
    /// render`; bpt itself uses the light vertex cache), as `bpt-per-path`.
    #[arg(long)]
    bpt_per_path: bool,
    /// The rendered reference's time, as a multiple of --budget.
    #[arg(long, default_value_t = 8.0)]
    reference_multiple: f64,
    /// The zoomed crop of equal-time.png as X,Y,SIZE in pixels (default: the window where
    /// the methods' errors are largest).
    #[arg(long)]
    crop: Option<String>,
    /// Exposure of the PNG images.
    #[arg(long, default_value_t = 1.0)]
    exposure: f32,
    #[command(flatten)]
    environment: crate::environment::EnvironmentArgs,
    #[command(flatten)]
    camera: crate::camera::CameraArgs,
}

/// One measurement of a method's error.
struct Point {
    seconds: f64,
    spp: u32,
    rmse: f64,
    relmse: f64,
    clamped: f64,
}

/// A method's run: its error curve and final image.
struct Run {
    method: Method,
    /// The method's name in the outputs: `vpl-clamped` for the clamped VPL run.
    name: String,
    points: Vec<Point>,
    image: Image,
    /// vcm, ppm: the last pass's merge radius.
    merge_radius: Option<f32>,
}

const FONT: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");

/// Line colours of the methods (colour-blind safe: Okabe–Ito).
fn colour(r: &Run) -> RGBColor {
    match r.method {
        Method::Pt => RGBColor(0, 114, 178),
        Method::Lt => RGBColor(230, 159, 0),
        Method::Bpt if r.name == "bpt" => RGBColor(0, 158, 115),
        Method::Bpt => RGBColor(86, 180, 233),
        Method::Vpl if r.name == "vpl" => RGBColor(204, 121, 167),
        Method::Vpl => RGBColor(213, 94, 0),
        Method::Vcm => RGBColor(0, 0, 0),
        Method::Ppm => RGBColor(150, 150, 150),
    }
}

pub fn run(args: &ConvergeArgs) -> Result<()> {
    if !(args.budget.is_finite() && args.budget > 0.0) {
        bail!(
            "--budget {}: must be a positive number of seconds",
            args.budget
        );
    }
    if !(args.reference_multiple.is_finite() && args.reference_multiple > 0.0) {
        bail!("--reference-multiple must be positive");
    }
    if args.methods.is_empty() {
        bail!("--methods: name at least one of pt, lt, bpt, vpl, vcm, ppm");
    }
    let mut methods = args.methods.clone();
    methods.dedup();
    let reference = match &args.reference {
        Some(p) => {
            Some(Image::load_exr(p).with_context(|| format!("reading reference {}", p.display()))?)
        }
        None => None,
    };
    let (width, height) = match (&reference, args.width, args.height) {
        (Some(r), w, h) => {
            let (w, h) = (w.unwrap_or(r.width), h.unwrap_or(r.height));
            if (w, h) != (r.width, r.height) {
                bail!(
                    "the reference is {}x{} but the render is {w}x{h}: they must match",
                    r.width,
                    r.height
                );
            }
            (w, h)
        }
        (None, w, h) => (w.unwrap_or(128), h.unwrap_or(128)),
    };
    let crop = args.crop.as_deref().map(parse_crop).transpose()?;
    if let Some((x, y, s)) = crop
        && (s == 0 || x + s > width || y + s > height)
    {
        bail!("--crop {x},{y},{s} is not inside the {width}x{height} image");
    }
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create {}", args.out.display()))?;
    let scene_path = args
        .scene
        .clone()
        .unwrap_or_else(|| PathBuf::from(crate::DEFAULT_SCENE));
    let mut scene = Scene::from_gltf(&scene_path)?;
    args.environment.apply(&mut scene)?;
    args.camera.apply(&mut scene, width, height, false)?;
    for w in &scene.stats.warnings {
        eprintln!("warning: {w}");
    }
    let scene_name = scene_path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "scene".into());
    let ctx = GpuContext::new()?;
    let renderer = Renderer::for_plan(&ctx, args.plan, &scene)?;
    let adapter = format!(
        "{}, plan {} ({} devices)",
        ctx.adapter_summary(),
        args.plan.resolve(&ctx),
        renderer.devices()
    );
    eprintln!("adapter: {adapter}");
    let base = RenderConfig {
        width,
        height,
        max_depth: args.max_depth,
        seed: args.seed,
        sampler: args.sampler,
        vpl: veach::VplOptions {
            count: args.vpls,
            clamp: None,
            ..Default::default()
        },
        merge: veach::MergeOptions {
            radius: args.radius,
            alpha: args.alpha,
        },
        ..Default::default()
    };
    let (reference, reference_note) = match reference {
        Some(r) => (
            r,
            format!("reference {}", args.reference.as_ref().unwrap().display()),
        ),
        None => {
            let secs = args.budget * args.reference_multiple;
            eprintln!(
                "no --reference: rendering one with {} for {} × the budget = {secs:.1} s (max depth {})",
                args.reference_method, args.reference_multiple, args.max_depth
            );
            let out = renderer.render(&RenderConfig {
                method: args.reference_method,
                spp: 0,
                time_budget: Some(Duration::from_secs_f64(secs)),
                seed: args.seed ^ 0x5eed_0001,
                ..base.clone()
            })?;
            let path = args.out.join("reference.exr");
            out.film.mean.save(&path, 1.0)?;
            let m = args.reference_method;
            eprintln!("{}: {m}, {} spp", path.display(), out.film.samples);
            (
                out.film.mean,
                format!("reference: {m} {secs:.0} s, {} spp", out.film.samples),
            )
        }
    };
    // (method, vpl clamp, bpt light vertices): each method as it stands, then the variants.
    let mut plan: Vec<(Method, Option<f32>, LightVertices)> = methods
        .iter()
        .map(|&m| (m, None, LightVertices::default()))
        .collect();
    if let Some(c) = args.clamp {
        if !methods.contains(&Method::Vpl) {
            bail!("--clamp needs vpl in --methods");
        }
        plan.push((Method::Vpl, Some(c), LightVertices::default()));
    }
    if args.bpt_per_path {
        if !methods.contains(&Method::Bpt) {
            bail!("--bpt-per-path needs bpt in --methods");
        }
        plan.push((Method::Bpt, None, LightVertices::PerPath));
    }
    let mut runs = Vec::new();
    for (method, clamp, light_vertices) in plan {
        let mut cfg = base.clone();
        cfg.vpl.clamp = clamp;
        cfg.light_vertices = light_vertices;
        let run = converge_method(&renderer, &cfg, method, args.budget, &reference)?;
        let name = &run.name;
        let last = run.points.last().unwrap();
        eprintln!(
            "{name:>11}: {:.2} s, {} spp, rmse {:.5}, relMSE {:.5}{}",
            last.seconds,
            last.spp,
            last.rmse,
            last.relmse,
            if method == Method::Vpl && last.clamped > 0.0 {
                format!(
                    ", clamping removed {:.2}% of the energy",
                    100.0 * last.clamped
                )
            } else {
                String::new()
            }
        );
        run.image.save(args.out.join(format!("{name}.exr")), 1.0)?;
        runs.push(run);
    }
    write_csv(&args.out.join("convergence.csv"), &scene_name, &runs)?;
    plotters::style::register_font("sans-serif", FontStyle::Normal, FONT)
        .map_err(|_| anyhow::anyhow!("the embedded chart font is invalid"))?;
    chart(
        &args.out.join("convergence.png"),
        &format!(
            "{scene_name}: relMSE against time ({width}x{height}, max depth {})",
            args.max_depth
        ),
        &adapter,
        &runs,
    )?;
    let crop = crop.unwrap_or_else(|| worst_window(&runs, &reference));
    side_by_side(
        &args.out.join("equal-time.png"),
        &reference,
        &reference_note,
        &runs,
        crop,
        args.exposure,
    )?;
    let summary = summary(&scene_name, &adapter, args, &runs);
    std::fs::write(
        args.out.join("summary.json"),
        serde_json::to_string_pretty(&summary)?,
    )?;
    if let Some(t) = summary["time_to_relmse"]["target"].as_f64() {
        eprintln!("time to reach relMSE {t:.5}:");
        for r in &runs {
            let v = &summary["time_to_relmse"]["seconds"][&r.name];
            if let Some(s) = v.as_f64() {
                eprintln!("  {:>11}: {s:.3} s", r.name);
            }
        }
    }
    for r in &runs {
        if let Some(s) = summary["slopes"][&r.name].as_f64() {
            eprintln!(
                "  {:>11}: log-log slope of relMSE against time {s:.3}",
                r.name
            );
        }
    }
    eprintln!(
        "wrote {}/{{convergence.csv, convergence.png, equal-time.png, summary.json, <method>.exr}}",
        args.out.display()
    );
    Ok(())
}

fn parse_crop(s: &str) -> Result<(u32, u32, u32)> {
    let v: Vec<u32> = s
        .split(',')
        .map(|x| x.trim().parse::<u32>())
        .collect::<Result<_, _>>()
        .with_context(|| format!("--crop {s:?}: expected X,Y,SIZE"))?;
    match v[..] {
        [x, y, size] => Ok((x, y, size)),
        _ => bail!("--crop {s:?}: expected X,Y,SIZE"),
    }
}

/// Renders `method` progressively for `budget` seconds of rendering, measuring the error
/// after log-spaced pass counts (about four per doubling of the time).
fn converge_method(
    renderer: &Renderer,
    base: &RenderConfig,
    method: Method,
    budget: f64,
    reference: &Image,
) -> Result<Run> {
    let cfg = RenderConfig {
        method,
        ..base.clone()
    };
    // A warm-up pass, not timed: drivers compile pipelines at their first dispatch (lavapipe
    // takes about half a second), which would shift every point of the time axis.
    renderer.progressive(&cfg)?.run_pass()?;
    let mut render = renderer.progressive(&cfg)?;
    let mut seconds = 0.0;
    let mut next_measure = 0.0;
    let mut points = Vec::new();
    loop {
        let t = Instant::now();
        render.run_pass()?;
        seconds += t.elapsed().as_secs_f64();
        let done = seconds >= budget;
        if seconds >= next_measure || done {
            let out = render.read()?;
            points.push(Point {
                seconds,
                spp: out.film.samples,
                rmse: out.film.mean.rmse(reference)?,
                relmse: out.film.mean.relmse(reference)?,
                clamped: out.stats.vpl_clamped_energy,
            });
            next_measure = seconds * 2f64.powf(0.25);
            if done {
                return Ok(Run {
                    method,
                    name: if method == Method::Vpl && base.vpl.clamp.is_some() {
                        "vpl-clamped".into()
                    } else if method == Method::Bpt
                        && base.light_vertices != LightVertices::default()
                    {
                        format!("bpt-{}", base.light_vertices)
                    } else {
                        method.to_string()
                    },
                    points,
                    image: out.film.mean,
                    merge_radius: out.stats.merge_radius,
                });
            }
        }
    }
}

fn write_csv(path: &Path, scene: &str, runs: &[Run]) -> Result<()> {
    let mut f = std::io::BufWriter::new(
        std::fs::File::create(path).with_context(|| format!("writing {}", path.display()))?,
    );
    writeln!(f, "scene,method,seconds,spp,rmse,relmse,clamped_energy")?;
    for r in runs {
        for p in &r.points {
            let clamped = if r.method == Method::Vpl {
                format!("{:.6e}", p.clamped)
            } else {
                String::new()
            };
            writeln!(
                f,
                "{scene},{},{:.6},{},{:.6e},{:.6e},{clamped}",
                r.name, p.seconds, p.spp, p.rmse, p.relmse
            )?;
        }
    }
    Ok(())
}

/// Least-squares slope of log relMSE against log seconds, over the points from 4 spp on (the
/// first passes are start-up transients).
fn slope(points: &[Point]) -> Option<f64> {
    let pts: Vec<(f64, f64)> = points
        .iter()
        .filter(|p| p.spp >= 4 && p.relmse > 0.0 && p.seconds > 0.0)
        .map(|p| (p.seconds.ln(), p.relmse.ln()))
        .collect();
    if pts.len() < 3 {
        return None;
    }
    let n = pts.len() as f64;
    let mx = pts.iter().map(|p| p.0).sum::<f64>() / n;
    let my = pts.iter().map(|p| p.1).sum::<f64>() / n;
    let sxx: f64 = pts.iter().map(|p| (p.0 - mx).powi(2)).sum();
    let sxy: f64 = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    (sxx > 0.0).then(|| sxy / sxx)
}

/// The first time a run's relMSE reaches `target`, interpolated log-log between points.
fn time_to(points: &[Point], target: f64) -> Option<f64> {
    let mut prev: Option<&Point> = None;
    for p in points {
        if p.relmse <= target {
            return Some(match prev {
                Some(q) if q.relmse > target && p.relmse > 0.0 => {
                    let f = (q.relmse / target).ln() / (q.relmse / p.relmse).ln();
                    (q.seconds.ln() + f * (p.seconds / q.seconds).ln()).exp()
                }
                _ => p.seconds,
            });
        }
        prev = Some(p);
    }
    None
}

fn summary(scene: &str, adapter: &str, args: &ConvergeArgs, runs: &[Run]) -> serde_json::Value {
    // The target error: the worst final relMSE among the methods that converge (all reach
    // it), so the times say how much faster each gets there.
    let finals: Vec<f64> = runs
        .iter()
        .map(|r| r.points.last().unwrap().relmse)
        .collect();
    let target = finals.iter().cloned().fold(0.0, f64::max);
    let mut slopes = serde_json::Map::new();
    let mut times = serde_json::Map::new();
    let mut finals_j = serde_json::Map::new();
    for r in runs {
        let last = r.points.last().unwrap();
        slopes.insert(r.name.clone(), json!(slope(&r.points)));
        times.insert(r.name.clone(), json!(time_to(&r.points, target)));
        finals_j.insert(
            r.name.clone(),
            json!({
                "seconds": last.seconds, "spp": last.spp, "rmse": last.rmse,
                "relmse": last.relmse, "clamped_energy": last.clamped,
            }),
        );
    }
    // The time each method needs to reach the path tracer's final error: how much faster it
    // is than pt at pt's quality.
    let mut vs_pt = serde_json::Map::new();
    if let Some(pt) = runs.iter().find(|r| r.name == "pt") {
        let e = pt.points.last().unwrap().relmse;
        for r in runs {
            vs_pt.insert(r.name.clone(), json!(time_to(&r.points, e)));
        }
        vs_pt.insert("target".into(), json!(e));
    }
    json!({
        "time_to_pt_final_relmse": vs_pt,
        "scene": scene,
        "adapter": adapter,
        "budget_s": args.budget,
        "max_depth": args.max_depth,
        "final": finals_j,
        "slopes": slopes,
        "final_merge_radius": runs
            .iter()
            .filter_map(|r| r.merge_radius.map(|m| (r.name.clone(), json!(m))))
            .collect::<serde_json::Map<_, _>>(),
        "time_to_relmse": { "target": target, "seconds": times },
    })
}

fn chart(path: &Path, title: &str, adapter: &str, runs: &[Run]) -> Result<()> {
    let all = runs.iter().flat_map(|r| &r.points);
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, 0.0f64, f64::MAX, 0.0f64);
    for p in all {
        if p.seconds > 0.0 && p.relmse > 0.0 {
            x0 = x0.min(p.seconds);
            x1 = x1.max(p.seconds);
            y0 = y0.min(p.relmse);
            y1 = y1.max(p.relmse);
        }
    }
    if x1 <= 0.0 {
        (x0, x1, y0, y1) = (0.01, 1.0, 1e-4, 1.0);
    }
    let (cw, ch) = (960u32, 640u32);
    let mut canvas = vec![255u8; (cw * ch * 3) as usize];
    let root = BitMapBackend::with_buffer(&mut canvas, (cw, ch)).into_drawing_area();
    let draw = || -> std::result::Result<(), Box<dyn std::error::Error>> {
        root.fill(&WHITE)?;
        let (top, bottom) = root.split_vertically(610);
        let mut c = ChartBuilder::on(&top)
            .caption(title, ("sans-serif", 22))
            .margin(16)
            .x_label_area_size(46)
            .y_label_area_size(80)
            .build_cartesian_2d(
                (x0 / 1.2..x1 * 1.2).log_scale(),
                (y0 / 1.5..y1 * 1.5).log_scale(),
            )?;
        c.configure_mesh()
            .x_desc("seconds of rendering")
            .y_desc("relative MSE")
            .y_label_formatter(&|v| format!("{v:.0e}"))
            .x_label_formatter(&|v| format!("{v:.3}"))
            .label_style(("sans-serif", 15))
            .draw()?;
        for r in runs {
            let col = colour(r);
            let pts: Vec<(f64, f64)> = r
                .points
                .iter()
                .filter(|p| p.seconds > 0.0 && p.relmse > 0.0)
                .map(|p| (p.seconds, p.relmse))
                .collect();
            c.draw_series(LineSeries::new(pts.clone(), col.stroke_width(2)))?
                .label(r.name.clone())
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 24, y)], col.stroke_width(3))
                });
            c.draw_series(pts.into_iter().map(|p| Circle::new(p, 3, col.filled())))?;
        }
        c.configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .label_font(("sans-serif", 16))
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .draw()?;
        bottom.draw_text(
            &format!("Veach on {adapter}"),
            &("sans-serif", 13).into_font().color(&RGBColor(90, 90, 90)),
            (16, 8),
        )?;
        root.present()?;
        Ok(())
    };
    draw().map_err(|e| anyhow::anyhow!("drawing {}: {e}", path.display()))?;
    drop(root);
    image::save_buffer(path, &canvas, cw, ch, image::ColorType::Rgb8)
        .with_context(|| format!("writing {}", path.display()))
}

/// The square window (a quarter of the smaller side) where the methods' relative squared
/// errors, summed, are largest.
fn worst_window(runs: &[Run], reference: &Image) -> (u32, u32, u32) {
    let (w, h) = (reference.width as usize, reference.height as usize);
    let size = (w.min(h) / 4).max(1);
    // Integral image of the summed per-pixel error.
    let mut integral = vec![0.0f64; (w + 1) * (h + 1)];
    for y in 0..h {
        for x in 0..w {
            let i = y * w + x;
            let b = reference.pixels[i];
            let e: f64 = runs
                .iter()
                .map(|r| {
                    (0..3)
                        .map(|c| {
                            let (a, b) = (f64::from(r.image.pixels[i][c]), f64::from(b[c]));
                            let d = (a - b).powi(2) / (b * b + 0.01);
                            if d.is_finite() { d } else { 0.0 }
                        })
                        .sum::<f64>()
                })
                .sum();
            integral[(y + 1) * (w + 1) + x + 1] =
                e + integral[y * (w + 1) + x + 1] + integral[(y + 1) * (w + 1) + x]
                    - integral[y * (w + 1) + x];
        }
    }
    let mut best = (0, 0, f64::MIN);
    for y in 0..=h - size {
        for x in 0..=w - size {
            let at = |x: usize, y: usize| integral[y * (w + 1) + x];
            let s = at(x + size, y + size) - at(x, y + size) - at(x + size, y) + at(x, y);
            if s > best.2 {
                best = (x, y, s);
            }
        }
    }
    (best.0 as u32, best.1 as u32, size as u32)
}

/// The equal-time picture: the reference and every method's image side by side, each with its
/// label and error, and below each the zoomed crop (outlined in the images above).
fn side_by_side(
    path: &Path,
    reference: &Image,
    reference_note: &str,
    runs: &[Run],
    crop: (u32, u32, u32),
    exposure: f32,
) -> Result<()> {
    let (w, h) = (reference.width, reference.height);
    let scale = (256 / w.max(1)).max(1);
    let (pw, ph) = (w * scale, h * scale);
    let label = 40u32;
    let gap = 8u32;
    let panels: Vec<(&Image, String, String)> = std::iter::once((
        reference,
        "reference".to_string(),
        reference_note.to_string(),
    ))
    .chain(runs.iter().map(|r| {
        let p = r.points.last().unwrap();
        let mut detail = format!("{:.1} s, {} spp, relMSE {:.2e}", p.seconds, p.spp, p.relmse);
        if r.method == Method::Vpl && p.clamped > 0.0 {
            detail += &format!(", -{:.1}% clamped", 100.0 * p.clamped);
        }
        (&r.image, r.name.clone(), detail)
    }))
    .collect();
    let cols = panels.len() as u32;
    let width = cols * pw + (cols + 1) * gap;
    let height = label + ph + gap + pw + gap;
    let mut canvas = vec![255u8; (width * height * 3) as usize];
    let (cx, cy, cs) = crop;
    for (k, (img, _, _)) in panels.iter().enumerate() {
        let srgb = img.to_srgb8(exposure);
        let x0 = gap + k as u32 * (pw + gap);
        // The image, scaled up by `scale` (nearest neighbour).
        for y in 0..ph {
            for x in 0..pw {
                let s = (((y / scale) * w + x / scale) * 3) as usize;
                let d = (((label + y) * width + x0 + x) * 3) as usize;
                canvas[d..d + 3].copy_from_slice(&srgb[s..s + 3]);
            }
        }
        // The crop, magnified to the panel's width.
        let y0 = label + ph + gap;
        for y in 0..pw {
            for x in 0..pw {
                let sx = cx + x * cs / pw;
                let sy = cy + y * cs / pw;
                let s = ((sy * w + sx) * 3) as usize;
                let d = (((y0 + y) * width + x0 + x) * 3) as usize;
                canvas[d..d + 3].copy_from_slice(&srgb[s..s + 3]);
            }
        }
    }
    {
        let root = BitMapBackend::with_buffer(&mut canvas, (width, height)).into_drawing_area();
        let draw = || -> std::result::Result<(), Box<dyn std::error::Error>> {
            for (k, (_, name, detail)) in panels.iter().enumerate() {
                let x0 = (gap + k as u32 * (pw + gap)) as i32;
                root.draw_text(name, &("sans-serif", 17).into_font().color(&BLACK), (x0, 3))?;
                root.draw_text(
                    detail,
                    &("sans-serif", 12).into_font().color(&RGBColor(60, 60, 60)),
                    (x0, 22),
                )?;
                let (rx, ry) = (x0 + (cx * scale) as i32, (label + cy * scale) as i32);
                let rs = (cs * scale) as i32;
                root.draw(&Rectangle::new(
                    [(rx, ry), (rx + rs - 1, ry + rs - 1)],
                    RGBColor(255, 40, 40).stroke_width(2),
                ))?;
            }
            root.present()?;
            Ok(())
        };
        draw().map_err(|e| anyhow::anyhow!("drawing {}: {e}", path.display()))?;
    }
    image::save_buffer(path, &canvas, width, height, image::ColorType::Rgb8)
        .with_context(|| format!("writing {}", path.display()))
}
