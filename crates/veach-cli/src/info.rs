//! `veach info [SCENE]`.

use anyhow::Result;
use std::path::Path;
use veach::gpu::GpuContext;
use veach::{Scene, bvh::Bvh};

pub fn run(
    scene: Option<&Path>,
    environment: &crate::environment::EnvironmentArgs,
    strict: bool,
) -> Result<()> {
    let ctx = GpuContext::new()?;
    let i = &ctx.adapter_info;
    println!("adapter:   {}", i.name);
    println!("backend:   {:?}", i.backend);
    println!("type:      {:?}", i.device_type);
    println!("driver:    {} {}", i.driver, i.driver_info);
    let plan = veach::ExecutionPlan::Auto.resolve(&ctx);
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    match plan {
        veach::ExecutionPlan::Cpu => println!("plan:      cpu (a device per core: {cores})"),
        _ => println!("plan:      {plan}"),
    }
    let l = &ctx.limits;
    println!("limits:");
    println!(
        "  max_storage_buffer_binding_size   {}",
        l.max_storage_buffer_binding_size
    );
    println!("  max_buffer_size                   {}", l.max_buffer_size);
    println!(
        "  max_storage_buffers_per_stage     {}",
        l.max_storage_buffers_per_shader_stage
    );
    println!(
        "  max_compute_workgroups_per_dim    {}",
        l.max_compute_workgroups_per_dimension
    );
    println!(
        "  max_compute_invocations_per_wg    {}",
        l.max_compute_invocations_per_workgroup
    );
    println!(
        "  max_compute_workgroup_size_x      {}",
        l.max_compute_workgroup_size_x
    );
    println!("features used:");
    for (name, f) in [
        (
            "SHADER_FLOAT32_ATOMIC",
            wgpu::Features::SHADER_FLOAT32_ATOMIC,
        ),
        ("TIMESTAMP_QUERY", wgpu::Features::TIMESTAMP_QUERY),
        (
            "TIMESTAMP_QUERY_INSIDE_ENCODERS",
            wgpu::Features::TIMESTAMP_QUERY_INSIDE_ENCODERS,
        ),
        ("SUBGROUP", wgpu::Features::SUBGROUP),
    ] {
        println!(
            "  {name:<32}  {}",
            if ctx.features.contains(f) {
                "yes"
            } else {
                "no"
            }
        );
    }
    let Some(path) = scene else {
        return Ok(());
    };
    let mut scene = Scene::from_gltf(path)?;
    if strict && !scene.stats.schema_violations.is_empty() {
        anyhow::bail!(
            "{} breaks the glTF schema (--strict): {}",
            path.display(),
            scene.stats.schema_violations.join("; ")
        );
    }
    environment.apply(&mut scene)?;
    println!("scene:     {}", path.display());
    println!("  triangles              {}", scene.triangles.len());
    println!(
        "  degenerate dropped     {}",
        scene.stats.degenerate_triangles
    );
    println!("  vertices               {}", scene.positions.len());
    println!("  mesh instances         {}", scene.stats.mesh_instances);
    println!("  materials              {}", scene.materials.len());
    let emissive = scene.emissive_triangles();
    println!("  emissive triangles     {}", emissive.len());
    println!("  punctual lights        {}", scene.lights.len());
    println!(
        "  camera                 {:?} at {:.3}, yfov {:.1}°",
        scene.camera.source,
        scene.camera.position(),
        scene.camera.yfov.to_degrees()
    );
    println!("  cameras                {}", scene.cameras.len());
    for (i, c) in scene.cameras.iter().enumerate() {
        println!(
            "    {i}: \"{}\" at {:.3}, yfov {:.1}°{}",
            c.name,
            c.camera.position(),
            c.camera.yfov.to_degrees(),
            c.aspect_ratio
                .map(|a| format!(", aspectRatio {a}"))
                .unwrap_or_default()
        );
    }
    println!("  textures               {}", scene.textures.len());
    for (i, t) in scene.textures.iter().enumerate() {
        println!(
            "    {i}: {} × {} {} ({}), {} KiB",
            t.width,
            t.height,
            t.format,
            t.name,
            (t.texels.len() * 4).div_ceil(1024)
        );
    }
    println!(
        "  texture memory         {} KiB (RGBA8, in the shading texture)",
        veach::gpu::scene_buffers::texture_bytes(&scene).div_ceil(1024)
    );
    let mut modes = std::collections::BTreeMap::new();
    for m in &scene.materials {
        let mode = match m.alpha_mode {
            veach::AlphaMode::Opaque => "OPAQUE",
            veach::AlphaMode::Mask(_) => "MASK",
            veach::AlphaMode::Blend => "BLEND",
        };
        *modes.entry(mode).or_insert(0) += 1;
    }
    let modes: Vec<String> = modes.iter().map(|(k, v)| format!("{k} {v}")).collect();
    println!("  alpha modes            {}", modes.join(", "));
    if scene.stats.occlusion_textures > 0 {
        println!(
            "  occlusion textures     {} (not needed by a path tracer: occlusion is simulated)",
            scene.stats.occlusion_textures
        );
    }
    match &scene.environment {
        Some(e) => println!(
            "  environment            {} ({} × {}, strength {}, rotation {}°)",
            e.source, e.width, e.height, e.strength, e.rotation_degrees
        ),
        None => println!("  environment            none (--environment or --background sets one)"),
    }
    for w in &scene.stats.warnings {
        println!("  warning: {w}");
    }
    let bvh = Bvh::build(&scene.positions, &scene.triangles);
    let s = &bvh.stats;
    println!("BVH:");
    println!("  nodes                  {}", s.nodes);
    println!("  leaves                 {}", s.leaves);
    println!("  depth                  {}", s.depth);
    println!("  SAH cost               {:.2}", s.sah_cost);
    println!("  build time             {:.3} ms", s.build_seconds * 1e3);
    Ok(())
}
