//! `veach`: render glTF scenes with path tracing and its bidirectional relatives on the GPU.
//!
//! Subcommands: `render`, `converge` (error against time of each method at equal time),
//! `info` (adapter, limits, scene and BVH statistics) and `bench` (BVH build, ray and path
//! throughput).

mod bench;
mod converge;
mod environment;
mod info;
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
    },
    /// Render a scene to an image.
    Render(render::RenderArgs),
    /// Render each method for the same time budget, recording its error against a reference:
    /// CSV, log-log chart, images and an equal-time side-by-side picture.
    Converge(converge::ConvergeArgs),
    /// Measure BVH build time and ray throughput on procedural scenes.
    Bench(bench::BenchArgs),
}

fn main() {
    env_logger::Builder::from_env(env_logger::Env::default().default_filter_or("warn")).init();
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Info { scene, environment } => info::run(scene.as_deref(), &environment),
        Command::Bench(args) => bench::run(&args),
        Command::Render(args) => render::run(&args),
        Command::Converge(args) => converge::run(&args),
    };
    if let Err(e) = result {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}
