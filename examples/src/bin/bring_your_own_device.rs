//! Bring your own device: the application creates the wgpu device (as a game engine or a
//! viewer would), shares it with Veach, and has each progressive pass written into its own
//! texture on the GPU.
//!
//! `cargo run -p veach-examples --bin bring_your_own_device -- [OUT.png] [SIZE]`

fn main() -> anyhow::Result<()> {
    let mut args = std::env::args().skip(1);
    let out = args.next().unwrap_or_else(|| "byod.png".into());
    let size: u32 = args.next().map(|s| s.parse()).transpose()?.unwrap_or(128);

    // The application's own device, created with its own limits merged with what Veach needs
    // (more storage buffers per stage than wgpu's defaults) and the features Veach can use.
    let mut desc = wgpu::InstanceDescriptor::new_without_display_handle();
    desc.backends = wgpu::Backends::VULKAN | wgpu::Backends::METAL | wgpu::Backends::DX12;
    let instance = wgpu::Instance::new(desc);
    let adapter =
        pollster::block_on(instance.request_adapter(&wgpu::RequestAdapterOptions::default()))?;
    let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
        label: Some("my app"),
        required_limits:
            wgpu::Limits::default().or_better_values_from(&veach::required_limits(&adapter)),
        required_features: veach::required_features() | veach::optional_features(&adapter),
        ..Default::default()
    }))?;

    // Hand it to Veach; the application keeps using `device` and `queue` as before.
    let ctx = veach::GpuContext::from_device(device.clone(), queue.clone(), adapter.get_info())?;
    let scene = veach::Scene::from_gltf(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../assets/scenes/cornell-box.gltf"
    ))?;
    let renderer = veach::Renderer::new(&ctx, &scene)?;

    // The application's texture, as a viewer would sample it each frame.
    let texture = device.create_texture(&wgpu::TextureDescriptor {
        label: Some("my app's view"),
        size: wgpu::Extent3d {
            width: size,
            height: size,
            depth_or_array_layers: 1,
        },
        mip_level_count: 1,
        sample_count: 1,
        dimension: wgpu::TextureDimension::D2,
        format: wgpu::TextureFormat::Rgba32Float,
        usage: wgpu::TextureUsages::STORAGE_BINDING
            | wgpu::TextureUsages::TEXTURE_BINDING
            | wgpu::TextureUsages::COPY_SRC,
        view_formats: &[],
    });
    // Render progressively; after each pass the image goes into the texture on the GPU (no
    // CPU round trip), where the application's own passes would draw it.
    let mut render = renderer.progressive(&veach::RenderConfig {
        width: size,
        height: size,
        ..Default::default()
    })?;
    for _ in 0..8 {
        render.run_pass()?;
        render.resolve_to_texture(&texture)?;
    }

    // Here the application saves its texture (a CPU read-back, only for this example).
    let bytes_per_row = (size * 16).div_ceil(256) * 256;
    let staging = device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("my app's read-back"),
        size: u64::from(bytes_per_row * size),
        usage: wgpu::BufferUsages::COPY_DST | wgpu::BufferUsages::MAP_READ,
        mapped_at_creation: false,
    });
    let mut encoder = device.create_command_encoder(&Default::default());
    encoder.copy_texture_to_buffer(
        texture.as_image_copy(),
        wgpu::TexelCopyBufferInfo {
            buffer: &staging,
            layout: wgpu::TexelCopyBufferLayout {
                offset: 0,
                bytes_per_row: Some(bytes_per_row),
                rows_per_image: Some(size),
            },
        },
        texture.size(),
    );
    queue.submit([encoder.finish()]);
    staging
        .slice(..)
        .map_async(wgpu::MapMode::Read, |r| r.expect("map"));
    device.poll(wgpu::PollType::wait_indefinitely())?;
    let data = staging.slice(..).get_mapped_range()?;
    let mut image = veach::Image::new(size, size);
    for y in 0..size as usize {
        let row: &[f32] =
            bytemuck::cast_slice(&data[y * bytes_per_row as usize..][..size as usize * 16]);
        for x in 0..size as usize {
            image.pixels[y * size as usize + x] = [row[4 * x], row[4 * x + 1], row[4 * x + 2]];
        }
    }
    image.save(&out, 1.0)?;
    println!(
        "{out}: rendered on the application's device into its texture ({})",
        ctx.adapter_summary()
    );
    Ok(())
}
