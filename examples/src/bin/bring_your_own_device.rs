//! Bring your own device: the application creates the wgpu device (as a game engine or a
//! viewer would) and shares it with Veach.
//!
//! `cargo run -p veach-examples --bin bring_your_own_device -- [OUT.png] [SIZE]`

fn main() -> anyhow::Result<()> {
    let mut args = std::env::args().skip(1);
    let out = args.next().unwrap_or_else(|| "byod.png".into());
    let size: u32 = args.next().map(|s| s.parse()).transpose()?.unwrap_or(128);

    // The application's own device, created with the adapter's limits (Veach's kernels need
    // more storage buffers per stage than wgpu's defaults).
    let mut desc = wgpu::InstanceDescriptor::new_without_display_handle();
    desc.backends = wgpu::Backends::VULKAN | wgpu::Backends::METAL | wgpu::Backends::DX12;
    let instance = wgpu::Instance::new(desc);
    let adapter =
        pollster::block_on(instance.request_adapter(&wgpu::RequestAdapterOptions::default()))?;
    let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
        label: Some("my app"),
        required_limits: adapter.limits(),
        ..Default::default()
    }))?;

    // Hand it to Veach; the application keeps using `device` and `queue` as before.
    let ctx = veach::GpuContext::from_device(device.clone(), queue.clone(), adapter.get_info());
    let scene = veach::Scene::from_gltf(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../assets/scenes/cornell-box.gltf"
    ))?;
    let renderer = veach::Renderer::new(&ctx, &scene)?;
    let output = renderer.render(&veach::RenderConfig {
        width: size,
        height: size,
        spp: 8,
        ..Default::default()
    })?;
    output.film.mean.save(&out, 1.0)?;
    println!(
        "{out}: rendered on the application's device ({})",
        ctx.adapter_summary()
    );
    Ok(())
}
