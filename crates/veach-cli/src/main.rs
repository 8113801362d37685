//! `veach`: render glTF scenes with path tracing and its bidirectional relatives on the GPU.
//!
//! Subcommands: `render`, `converge` (error against time of each method at equal time),
//! `merge` (partial films of a render split across machines), `info` (adapter, limits, scene
//! and BVH statistics) and `bench` (BVH build, ray and path throughput).

mod bench;
mod camera;
mod converge;
mod environment;
mod info;
mod merge;
mod render;

use clap::{Parser, Subcommand};
use std::path::PathBuf;

/// The path to the built-in default scene (the Cornell box shipped in `assets/scenes/`).
pub const DEFAULT_SCENE: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../../assets/scenes/cornell-box.gltf"
);

#[derive(Parser)]
#[command(
    name = "veach",
    version,
    about = "Bidirectional path tracing of glTF scenes on the GPU"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Print the GPU adapter, its limits and features, and (given a scene) the scene's counts and
    /// BVH statistics.
    Info {
        /// A .gltf or .glb file.
        scene: Option<PathBuf>,
        #[command(flatten)]
        environment: environment::EnvironmentArgs,
        /// Fail on a glTF file that breaks the schema but can still be read (an empty
        /// `scenes` array, a `scene` index past them, an accessor of count 0, POSITION without
        /// min/max), which otherwise imports with a warning.
        #[arg(long)]
        strict: bool,
    },
    /// Render a scene to an image.
    Render(render::RenderArgs),
    /// Render each method for the same time budget, recording its error against a reference:
    /// CSV, log-log chart, images and an equal-time side-by-side picture.
    Converge(converge::ConvergeArgs),
    /// Add partial films of disjoint pass ranges (`veach render --passes` or `--part`) into
    /// the image of one render of all their passes.
    Merge(merge::MergeArgs),
    /// Measure BVH build time and ray throughput on procedural scenes.
    Bench(bench::BenchArgs),
}

/// Mesa's Vulkan layers print "error: XDG_RUNTIME_DIR is invalid or not set in the
/// environment." (twice) when the variable is unset, even for a headless render that needs no
/// display: an error that is none. Where it is unset, point it at a private directory of our
/// own before any GPU library starts.
fn runtime_dir_for_mesa() {
    if std::env::var_os("XDG_RUNTIME_DIR").is_some() {
        return;
    }
    #[cfg(unix)]
    {
        use std::os::unix::fs::{MetadataExt, PermissionsExt};
        let uid = std::fs::metadata("/proc/self")
            .map(|m| m.uid())
            .unwrap_or(0);
        let dir = std::env::temp_dir().join(format!("veach-xdg-{uid}"));
        let ok = std::fs::create_dir_all(&dir).is_ok()
            && std::fs::set_permissions(&dir, std::fs::Permissions::from_mode(0o700)).is_ok();
        if ok {
            // SAFETY: called first thing in `main`, before any other thread exists, so no
            // thread can read the environment while it changes.
            #[allow(unsafe_code)]
            unsafe {
                std::env::set_var("XDG_RUNTIME_DIR", &dir);
            }
        }
    }
}

/// Where the execution plan may be [`veach::ExecutionPlan::Cpu`] and `LP_NUM_THREADS` is
/// unset, sets it to 0, so that each lavapipe device runs its dispatches on its queue's
/// thread instead of handing each to a thread pool (the plan runs a device per core). It
/// must be set before lavapipe starts; other drivers ignore it.
fn lavapipe_inline() {
    if std::env::var_os("LP_NUM_THREADS").is_none() {
        // SAFETY: called in `main` before any GPU library starts and before any other thread
        // exists, so no thread can read the environment while it changes.
        #[allow(unsafe_code)]
        unsafe {
            std::env::set_var("LP_NUM_THREADS", "0");
        }
    }
}

fn main() {
    runtime_dir_for_mesa();
    env_logger::Builder::from_env(env_logger::Env::default().default_filter_or("warn")).init();
    let cli = Cli::parse();
    let plan = match &cli.command {
        Command::Render(a) => Some(a.plan),
        Command::Converge(a) => Some(a.plan),
        Command::Bench(a) => Some(a.plan.unwrap_or_default()),
        Command::Info { .. } => Some(veach::ExecutionPlan::Auto),
        Command::Merge(_) => None,
    };
    if plan.is_some_and(|p| p != veach::ExecutionPlan::Wavefront) {
        lavapipe_inline();
    }
    let result = match cli.command {
        Command::Info {
            scene,
            environment,
            strict,
        } => info::run(scene.as_deref(), &environment, strict),
        Command::Bench(args) => bench::run(&args),
        Command::Render(args) => render::run(&args),
        Command::Converge(args) => converge::run(&args),
        Command::Merge(args) => merge::run(&args),
    };
    if let Err(e) = result {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}
