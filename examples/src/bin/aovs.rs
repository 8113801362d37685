//! A denoiser-ready render: the image with its AOVs (variance, albedo, normal, depth, spp) in
//! one multi-channel EXR, and optionally a PNG of them side by side.
//!
//! `cargo run -p veach-examples --bin aovs -- [SCENE] [OUT.exr] [SIZE] [SPP] [FIGURE.png]`
//!
//! The figure shows, left to right: the image, the albedo, the normal (as 0.5 + 0.5 n), the
//! depth (from the nearest hit, bright, to the farthest) and the relative standard error of each pixel's mean (its standard
//! deviation over its value, ×4, clamped).

use veach::film::Aov;
use veach::{Image, RenderConfig, Renderer, Scene};

fn main() -> anyhow::Result<()> {
    let mut args = std::env::args().skip(1);
    let scene = args.next().unwrap_or_else(|| {
        concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../assets/scenes/cornell-specular.gltf"
        )
        .into()
    });
    let out = args.next().unwrap_or_else(|| "aovs.exr".into());
    let size: u32 = args.next().map(|s| s.parse()).transpose()?.unwrap_or(256);
    let spp: u32 = args.next().map(|s| s.parse()).transpose()?.unwrap_or(64);
    let figure = args.next();

    let scene = Scene::from_gltf(&scene)?;
    let ctx = veach::GpuContext::new()?;
    let renderer = Renderer::new(&ctx, &scene)?;
    let output = renderer.render(&RenderConfig {
        width: size,
        height: size,
        spp,
        aovs: true,
        ..Default::default()
    })?;
    let film = &output.film;
    film.save_exr_with(&out, &Aov::ALL)?;
    println!("{out}: {size}x{size}, {spp} spp, channels:");
    for (name, _) in film.channels(&Aov::ALL)? {
        print!(" {name}");
    }
    println!();

    if let Some(figure) = figure {
        let aovs = film.aovs.as_ref().expect("the render was asked for AOVs");
        let hits = aovs.depth.pixels.iter().map(|p| p[0]).filter(|&d| d > 0.0);
        let near = hits.clone().fold(f32::MAX, f32::min);
        let far = hits.fold(0.0f32, f32::max);
        let span = (far - near).max(1e-6);
        let panels: [Box<dyn Fn(usize) -> [f32; 3]>; 5] = [
            Box::new(|i| film.mean.pixels[i]),
            Box::new(|i| aovs.albedo.pixels[i]),
            Box::new(|i| aovs.normal.pixels[i].map(|n| 0.5 + 0.5 * n)),
            Box::new(|i| {
                let d = aovs.depth.pixels[i][0];
                [if d > 0.0 {
                    1.0 - 0.85 * (d - near) / span
                } else {
                    0.0
                }; 3]
            }),
            Box::new(|i| {
                let (m, v) = (film.mean.pixels[i], film.variance.pixels[i]);
                let rel = |c: usize| 4.0 * v[c].sqrt() / m[c].max(1e-3);
                [rel(0), rel(1), rel(2)]
            }),
        ];
        let mut side = Image::new(5 * size, size);
        for y in 0..size as usize {
            for x in 0..size as usize {
                for (k, panel) in panels.iter().enumerate() {
                    side.pixels[y * 5 * size as usize + k * size as usize + x] =
                        panel(y * size as usize + x);
                }
            }
        }
        side.save(&figure, 1.0)?;
        println!("{figure}: image | albedo | normal | depth | relative standard error");
    }
    Ok(())
}
