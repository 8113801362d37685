//! Headless render of a glTF file to EXR.
//!
//! `cargo run -p veach-examples --bin render_gltf -- [SCENE] [OUT.exr] [SIZE] [SPP]`

fn main() -> anyhow::Result<()> {
    let mut args = std::env::args().skip(1);
    let scene = args.next().unwrap_or_else(|| {
        concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../assets/scenes/cornell-box.gltf"
        )
        .into()
    });
    let out = args.next().unwrap_or_else(|| "render.exr".into());
    let size: u32 = args.next().map(|s| s.parse()).transpose()?.unwrap_or(256);
    let spp: u32 = args.next().map(|s| s.parse()).transpose()?.unwrap_or(16);

    let scene = veach::Scene::from_gltf(&scene)?;
    let ctx = veach::GpuContext::new()?;
    println!("adapter: {}", ctx.adapter_summary());
    let renderer = veach::Renderer::new(&ctx, &scene)?;
    let config = veach::RenderConfig {
        width: size,
        height: size,
        spp,
        ..Default::default()
    };
    let output = renderer.render(&config)?;
    output.film.mean.save(&out, 1.0)?;
    println!(
        "{out}: {size}x{size}, {spp} spp, {:.2} s",
        output.stats.wall_s
    );
    Ok(())
}
