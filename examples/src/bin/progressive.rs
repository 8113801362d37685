//! Progressive rendering with a live progress line, stopping after a time budget or a number
//! of passes, whichever comes first.
//!
//! `cargo run -p veach-examples --bin progressive -- [SECONDS] [SIZE]`

use std::io::Write;
use std::time::Duration;

fn main() -> anyhow::Result<()> {
    let mut args = std::env::args().skip(1);
    let seconds: f64 = args.next().map(|s| s.parse()).transpose()?.unwrap_or(5.0);
    let size: u32 = args.next().map(|s| s.parse()).transpose()?.unwrap_or(256);

    let scene = veach::Scene::from_gltf(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../assets/scenes/cornell-box.gltf"
    ))?;
    let ctx = veach::GpuContext::new()?;
    let renderer = veach::Renderer::new(&ctx, &scene)?;
    let config = veach::RenderConfig {
        width: size,
        height: size,
        spp: 10_000,
        time_budget: Some(Duration::from_secs_f64(seconds)),
        ..Default::default()
    };
    let output = renderer.render_with_progress(&config, &mut |p| {
        eprint!(
            "\r{} passes in {:.1} s",
            p.passes_done,
            p.elapsed.as_secs_f64()
        );
        let _ = std::io::stderr().flush();
        true
    })?;
    eprintln!();
    output.film.mean.save("progressive.png", 1.0)?;
    println!("progressive.png: {} spp", output.film.samples);
    Ok(())
}
