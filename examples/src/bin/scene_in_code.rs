//! A scene built in code: a glossy sphere on a diffuse floor under a point light and a small
//! area light, without any glTF file.
//!
//! `cargo run -p veach-examples --bin scene_in_code -- [OUT.png] [SIZE]`

use glam::Vec3;
use veach::scene::procedural::{quad, uv_sphere};
use veach::{Camera, Material, PunctualLight, Scene};

fn main() -> anyhow::Result<()> {
    let mut args = std::env::args().skip(1);
    let out = args.next().unwrap_or_else(|| "scene_in_code.png".into());
    let size: u32 = args.next().map(|s| s.parse()).transpose()?.unwrap_or(128);

    let mut scene = Scene::new();
    let floor = scene.add_material(Material::diffuse(Vec3::new(0.7, 0.7, 0.65)));
    let gold = scene.add_material(Material {
        base_color: Vec3::new(1.0, 0.77, 0.34),
        metallic: 1.0,
        roughness: 0.3,
        ..Default::default()
    });
    let lamp = scene.add_material(Material::emissive(Vec3::ZERO, Vec3::splat(20.0)));

    let (p, t) = quad(Vec3::ZERO, Vec3::X * 3.0, -Vec3::Z * 3.0);
    scene.add_mesh(&p, &[], &t, floor)?;
    let (p, n, t) = uv_sphere(Vec3::new(0.0, 0.6, 0.0), 0.6, 32, 64);
    scene.add_mesh(&p, &n, &t, gold)?;
    // A small square lamp facing down.
    let (p, t) = quad(Vec3::new(0.8, 2.5, 0.5), Vec3::X * 0.25, Vec3::Z * 0.25);
    scene.add_mesh(&p, &[], &t, lamp)?;
    scene.add_light(PunctualLight::Point {
        position: Vec3::new(-2.0, 3.0, 2.0),
        intensity: Vec3::new(4.0, 4.0, 5.0),
    });
    scene.camera = Camera::look_at(
        Vec3::new(0.0, 1.5, 4.0),
        Vec3::new(0.0, 0.5, 0.0),
        Vec3::Y,
        0.7,
    );

    let ctx = veach::GpuContext::new()?;
    let renderer = veach::Renderer::new(&ctx, &scene)?;
    let output = renderer.render(&veach::RenderConfig {
        width: size,
        height: size,
        spp: 16,
        ..Default::default()
    })?;
    output.film.mean.save(&out, 1.0)?;
    println!(
        "{out}: {} triangles, {} lights",
        scene.triangles.len(),
        scene.lights.len() + scene.emissive_triangles().len()
    );
    Ok(())
}
