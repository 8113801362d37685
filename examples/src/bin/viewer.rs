//! A live viewer: the progressive render in a window as it converges, on the application's
//! own wgpu device and surface (winit).
//!
//! `cargo run --release -p veach-examples --bin viewer -- [SCENE] [--size WxH] [--frames N]
//! [--screenshot FILE.png] [--orbit] [--cycle-methods]`
//!
//! Drag with the left button to orbit, with the right (or shift + left) to pan, wheel to
//! zoom: each move restarts the accumulation (`ProgressiveRender::set_camera`, nothing is
//! uploaded again). Keys 1–6 switch the method (pt, lt, bpt, vpl, vcm, ppm), Escape quits. The title
//! shows the method, the samples per pixel and the paths per second.
//!
//! `--frames N` quits after N presented frames and prints how many were presented (for a
//! headless run under Xvfb); `--orbit` turns the camera a little every frame and
//! `--cycle-methods` switches to the next method every frame (steering without a mouse or a
//! keyboard); `--screenshot FILE.png` saves the last presented frame, as the window shows it.

use std::sync::Arc;
use std::time::Instant;
use veach::glam::{Mat4, Vec3};
use veach::{Camera, Method, ProgressiveRender, RenderConfig, Renderer, Scene, wgpu};
use winit::application::ApplicationHandler;
use winit::dpi::PhysicalSize;
use winit::event::{ElementState, MouseButton, MouseScrollDelta, WindowEvent};
use winit::event_loop::{ActiveEventLoop, ControlFlow, EventLoop};
use winit::keyboard::{KeyCode, ModifiersState, PhysicalKey};
use winit::window::{Window, WindowId};

const BLIT: &str = r#"
@group(0) @binding(0) var image: texture_2d<f32>;
// The surface stores sRGB-encoded values itself (an *Srgb format), or this shader encodes.
override ENCODE_SRGB: bool = false;

@vertex
fn vs(@builtin(vertex_index) i: u32) -> @builtin(position) vec4<f32> {
    let uv = vec2<f32>(f32((i << 1u) & 2u), f32(i & 2u));
    return vec4<f32>(uv * 2.0 - 1.0, 0.0, 1.0);
}

fn encode(x: f32) -> f32 {
    if x <= 0.0031308 {
        return 12.92 * x;
    }
    return 1.055 * pow(x, 1.0 / 2.4) - 0.055;
}

@fragment
fn fs(@builtin(position) p: vec4<f32>) -> @location(0) vec4<f32> {
    let c = clamp(textureLoad(image, vec2<i32>(p.xy), 0).rgb, vec3<f32>(0.0), vec3<f32>(1.0));
    if ENCODE_SRGB {
        return vec4<f32>(encode(c.r), encode(c.g), encode(c.b), 1.0);
    }
    return vec4<f32>(c, 1.0);
}
"#;

struct Options {
    scene: String,
    size: (u32, u32),
    frames: Option<u32>,
    screenshot: Option<String>,
    orbit: bool,
    cycle_methods: bool,
}

fn options() -> anyhow::Result<Options> {
    let mut o = Options {
        scene: concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../assets/scenes/cornell-box.gltf"
        )
        .into(),
        size: (480, 360),
        frames: None,
        screenshot: None,
        orbit: false,
        cycle_methods: false,
    };
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        let mut value = || {
            args.next()
                .ok_or_else(|| anyhow::anyhow!("{a} needs a value"))
        };
        match a.as_str() {
            "--size" => {
                let v = value()?;
                let (w, h) = v
                    .split_once('x')
                    .ok_or_else(|| anyhow::anyhow!("--size {v}: use WxH"))?;
                o.size = (w.parse()?, h.parse()?);
            }
            "--frames" => o.frames = Some(value()?.parse()?),
            "--screenshot" => o.screenshot = Some(value()?),
            "--orbit" => o.orbit = true,
            "--cycle-methods" => o.cycle_methods = true,
            s if s.starts_with("--") => anyhow::bail!("unknown option {s}"),
            s => o.scene = s.into(),
        }
    }
    Ok(o)
}

/// An orbiting camera: a target, a distance and two angles.
#[derive(Clone, Copy)]
struct Orbit {
    target: Vec3,
    distance: f32,
    yaw: f32,
    pitch: f32,
    yfov: f32,
}

impl Orbit {
    /// The orbit through the scene camera's position around the centre of the scene.
    fn of(scene: &Scene) -> Self {
        let c = scene.camera;
        let eye = c.position();
        let (lo, hi) = scene.bounds().unwrap_or((Vec3::splat(-1.0), Vec3::ONE));
        let target = 0.5 * (lo + hi);
        let d = eye - target;
        let distance = d.length().max(1e-3);
        Orbit {
            target,
            distance,
            yaw: d.x.atan2(d.z),
            pitch: (d.y / distance).clamp(-1.0, 1.0).asin(),
            yfov: c.yfov,
        }
    }

    fn eye(&self) -> Vec3 {
        let (sy, cy) = self.yaw.sin_cos();
        let (sp, cp) = self.pitch.sin_cos();
        self.target + self.distance * Vec3::new(sy * cp, sp, cy * cp)
    }

    fn camera(&self) -> Camera {
        Camera::look_at(self.eye(), self.target, Vec3::Y, self.yfov)
    }

    /// Moves the target in the image plane by (dx, dy) pixels of an image `height` high.
    fn pan(&mut self, dx: f32, dy: f32, height: f32) {
        let m: Mat4 = self.camera().world_from_camera;
        let scale = 2.0 * self.distance * (0.5 * self.yfov).tan() / height;
        self.target += (-dx * m.x_axis.truncate() + dy * m.y_axis.truncate()) * scale;
    }
}

struct Gpu {
    window: Arc<Window>,
    surface: wgpu::Surface<'static>,
    device: wgpu::Device,
    queue: wgpu::Queue,
    config: wgpu::SurfaceConfiguration,
    blit: wgpu::RenderPipeline,
    blit_layout: wgpu::BindGroupLayout,
    image: wgpu::Texture,
    group: wgpu::BindGroup,
    render: ProgressiveRender,
    orbit: Orbit,
}

impl Gpu {
    fn new(window: Arc<Window>, scene: &Scene) -> anyhow::Result<Self> {
        let instance = wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle());
        let surface = instance.create_surface(window.clone())?;
        let adapter = pollster::block_on(instance.request_adapter(&wgpu::RequestAdapterOptions {
            power_preference: wgpu::PowerPreference::HighPerformance,
            compatible_surface: Some(&surface),
            ..Default::default()
        }))?;
        // The application's limits (wgpu's defaults) merged with what Veach needs.
        let (device, queue) = pollster::block_on(
            adapter.request_device(&wgpu::DeviceDescriptor {
                label: Some("viewer"),
                required_features: veach::required_features() | veach::optional_features(&adapter),
                required_limits: wgpu::Limits::default()
                    .or_better_values_from(&veach::required_limits(&adapter)),
                ..Default::default()
            }),
        )?;
        let size = window.inner_size();
        let caps = surface.get_capabilities(&adapter);
        let format = caps
            .formats
            .iter()
            .copied()
            .find(|f| f.is_srgb())
            .unwrap_or(caps.formats[0]);
        let mut usage = wgpu::TextureUsages::RENDER_ATTACHMENT;
        if caps.usages.contains(wgpu::TextureUsages::COPY_SRC) {
            usage |= wgpu::TextureUsages::COPY_SRC;
        }
        let config = wgpu::SurfaceConfiguration {
            usage,
            format,
            width: size.width.max(1),
            height: size.height.max(1),
            present_mode: wgpu::PresentMode::Fifo,
            alpha_mode: caps.alpha_modes[0],
            view_formats: vec![],
            desired_maximum_frame_latency: 2,
            color_space: wgpu::SurfaceColorSpace::Auto,
        };
        surface.configure(&device, &config);

        let ctx =
            veach::GpuContext::from_device(device.clone(), queue.clone(), adapter.get_info())?;
        let renderer = Renderer::new(&ctx, scene)?;
        let orbit = Orbit::of(scene);
        let mut render = renderer.progressive(&RenderConfig {
            width: config.width,
            height: config.height,
            ..Default::default()
        })?;
        render.set_camera(orbit.camera())?;

        let blit_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("blit"),
            entries: &[wgpu::BindGroupLayoutEntry {
                binding: 0,
                visibility: wgpu::ShaderStages::FRAGMENT,
                ty: wgpu::BindingType::Texture {
                    sample_type: wgpu::TextureSampleType::Float { filterable: false },
                    view_dimension: wgpu::TextureViewDimension::D2,
                    multisampled: false,
                },
                count: None,
            }],
        });
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("blit"),
            source: wgpu::ShaderSource::Wgsl(BLIT.into()),
        });
        let layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("blit"),
            bind_group_layouts: &[Some(&blit_layout)],
            immediate_size: 0,
        });
        let encode = if format.is_srgb() { 0.0 } else { 1.0 };
        let blit = device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some("blit"),
            layout: Some(&layout),
            vertex: wgpu::VertexState {
                module: &module,
                entry_point: Some("vs"),
                compilation_options: Default::default(),
                buffers: &[],
            },
            fragment: Some(wgpu::FragmentState {
                module: &module,
                entry_point: Some("fs"),
                compilation_options: wgpu::PipelineCompilationOptions {
                    constants: &[("ENCODE_SRGB", encode)],
                    ..Default::default()
                },
                targets: &[Some(format.into())],
            }),
            primitive: Default::default(),
            depth_stencil: None,
            multisample: Default::default(),
            multiview_mask: None,
            cache: None,
        });
        let (image, group) = Self::image(&device, &blit_layout, config.width, config.height);
        Ok(Gpu {
            window,
            surface,
            device,
            queue,
            config,
            blit,
            blit_layout,
            image,
            group,
            render,
            orbit,
        })
    }

    /// The texture Veach resolves into (storage) and the blit reads (texture binding).
    fn image(
        device: &wgpu::Device,
        layout: &wgpu::BindGroupLayout,
        width: u32,
        height: u32,
    ) -> (wgpu::Texture, wgpu::BindGroup) {
        let image = device.create_texture(&wgpu::TextureDescriptor {
            label: Some("veach image"),
            size: wgpu::Extent3d {
                width,
                height,
                depth_or_array_layers: 1,
            },
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format: wgpu::TextureFormat::Rgba32Float,
            usage: wgpu::TextureUsages::STORAGE_BINDING | wgpu::TextureUsages::TEXTURE_BINDING,
            view_formats: &[],
        });
        let view = image.create_view(&Default::default());
        let group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("blit"),
            layout,
            entries: &[wgpu::BindGroupEntry {
                binding: 0,
                resource: wgpu::BindingResource::TextureView(&view),
            }],
        });
        (image, group)
    }

    fn resize(&mut self, size: PhysicalSize<u32>) -> anyhow::Result<()> {
        let (w, h) = (size.width.max(1), size.height.max(1));
        if (w, h) == (self.config.width, self.config.height) {
            return Ok(());
        }
        self.config.width = w;
        self.config.height = h;
        self.surface.configure(&self.device, &self.config);
        self.render.resize(w, h)?;
        (self.image, self.group) = Self::image(&self.device, &self.blit_layout, w, h);
        Ok(())
    }

    /// One more sample pass, shown; with `screenshot`, the presented frame saved too.
    fn frame(&mut self, screenshot: Option<&str>) -> anyhow::Result<()> {
        self.render.run_pass()?;
        self.render.resolve_to_texture(&self.image)?;
        let frame = match self.surface.get_current_texture() {
            wgpu::CurrentSurfaceTexture::Success(f)
            | wgpu::CurrentSurfaceTexture::Suboptimal(f) => f,
            other => {
                // Outdated or lost: configure again and skip this frame.
                log::warn!("surface: {other:?}");
                self.surface.configure(&self.device, &self.config);
                return Ok(());
            }
        };
        let view = frame.texture.create_view(&Default::default());
        let mut enc = self.device.create_command_encoder(&Default::default());
        {
            let mut pass = enc.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("blit"),
                color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                    view: &view,
                    depth_slice: None,
                    resolve_target: None,
                    ops: wgpu::Operations {
                        load: wgpu::LoadOp::Clear(wgpu::Color::BLACK),
                        store: wgpu::StoreOp::Store,
                    },
                })],
                depth_stencil_attachment: None,
                timestamp_writes: None,
                occlusion_query_set: None,
                multiview_mask: None,
            });
            pass.set_pipeline(&self.blit);
            pass.set_bind_group(0, &self.group, &[]);
            pass.draw(0..3, 0..1);
        }
        let copy = screenshot.map(|path| {
            let (w, h) = (self.config.width, self.config.height);
            let row = (w * 4).div_ceil(256) * 256;
            let buffer = self.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("screenshot"),
                size: u64::from(row * h),
                usage: wgpu::BufferUsages::COPY_DST | wgpu::BufferUsages::MAP_READ,
                mapped_at_creation: false,
            });
            enc.copy_texture_to_buffer(
                frame.texture.as_image_copy(),
                wgpu::TexelCopyBufferInfo {
                    buffer: &buffer,
                    layout: wgpu::TexelCopyBufferLayout {
                        offset: 0,
                        bytes_per_row: Some(row),
                        rows_per_image: None,
                    },
                },
                frame.texture.size(),
            );
            (path, buffer, row)
        });
        if copy.is_some() && !self.config.usage.contains(wgpu::TextureUsages::COPY_SRC) {
            anyhow::bail!("this surface cannot be copied from: no screenshot");
        }
        self.queue.submit([enc.finish()]);
        self.window.pre_present_notify();
        self.queue.present(frame);
        if let Some((path, buffer, row)) = copy {
            self.save(path, &buffer, row)?;
        }
        let spp = self.render.passes();
        let paths = f64::from(spp) * f64::from(self.config.width * self.config.height);
        self.window.set_title(&format!(
            "veach — {} — {spp} spp — {:.2} M paths/s",
            self.render.config().method,
            paths / self.render.elapsed().as_secs_f64().max(1e-9) / 1e6
        ));
        Ok(())
    }

    fn save(&self, path: &str, buffer: &wgpu::Buffer, row: u32) -> anyhow::Result<()> {
        let slice = buffer.slice(..);
        slice.map_async(wgpu::MapMode::Read, |_| {});
        self.device.poll(wgpu::PollType::wait_indefinitely())?;
        let data = slice.get_mapped_range()?;
        let (w, h) = (self.config.width, self.config.height);
        let bgra = matches!(
            self.config.format,
            wgpu::TextureFormat::Bgra8Unorm | wgpu::TextureFormat::Bgra8UnormSrgb
        );
        let mut img = veach::Image::new(w, h);
        for y in 0..h as usize {
            for x in 0..w as usize {
                let p = &data[y * row as usize + 4 * x..][..4];
                let (r, b) = if bgra { (p[2], p[0]) } else { (p[0], p[2]) };
                // The stored bytes are sRGB-encoded: decode so that save_png encodes them back.
                let d = |v: u8| {
                    let c = f32::from(v) / 255.0;
                    if c <= 0.04045 {
                        c / 12.92
                    } else {
                        ((c + 0.055) / 1.055).powf(2.4)
                    }
                };
                img.pixels[y * w as usize + x] = [d(r), d(p[1]), d(b)];
            }
        }
        drop(data);
        buffer.unmap();
        img.save(path, 1.0)?;
        Ok(())
    }
}

struct App {
    options: Options,
    scene: Scene,
    gpu: Option<Gpu>,
    error: Option<anyhow::Error>,
    presented: u32,
    start: Instant,
    drag: Option<(MouseButton, (f64, f64))>,
    cursor: (f64, f64),
    modifiers: ModifiersState,
}

impl App {
    fn fail(&mut self, event_loop: &ActiveEventLoop, e: anyhow::Error) {
        self.error = Some(e);
        event_loop.exit();
    }

    fn steer(&mut self, f: impl FnOnce(&mut Orbit)) -> anyhow::Result<()> {
        if let Some(g) = self.gpu.as_mut() {
            f(&mut g.orbit);
            g.render.set_camera(g.orbit.camera())?;
        }
        Ok(())
    }

    fn event(&mut self, event_loop: &ActiveEventLoop, event: WindowEvent) -> anyhow::Result<()> {
        match event {
            WindowEvent::CloseRequested => event_loop.exit(),
            WindowEvent::Resized(size) => {
                if let Some(g) = self.gpu.as_mut() {
                    g.resize(size)?;
                }
            }
            WindowEvent::ModifiersChanged(m) => self.modifiers = m.state(),
            WindowEvent::KeyboardInput { event, .. } if event.state == ElementState::Pressed => {
                let method = match event.physical_key {
                    PhysicalKey::Code(KeyCode::Escape) => {
                        event_loop.exit();
                        None
                    }
                    PhysicalKey::Code(KeyCode::Digit1) => Some(Method::Pt),
                    PhysicalKey::Code(KeyCode::Digit2) => Some(Method::Lt),
                    PhysicalKey::Code(KeyCode::Digit3) => Some(Method::Bpt),
                    PhysicalKey::Code(KeyCode::Digit4) => Some(Method::Vpl),
                    PhysicalKey::Code(KeyCode::Digit5) => Some(Method::Vcm),
                    PhysicalKey::Code(KeyCode::Digit6) => Some(Method::Ppm),
                    _ => None,
                };
                if let (Some(m), Some(g)) = (method, self.gpu.as_mut()) {
                    g.render.set_method(m)?;
                }
            }
            WindowEvent::MouseInput { state, button, .. } => {
                self.drag = (state == ElementState::Pressed).then_some((button, self.cursor));
            }
            WindowEvent::CursorMoved { position, .. } => {
                self.cursor = (position.x, position.y);
                if let Some((button, from)) = self.drag {
                    let (dx, dy) = ((position.x - from.0) as f32, (position.y - from.1) as f32);
                    self.drag = Some((button, self.cursor));
                    let pan = button == MouseButton::Right || self.modifiers.shift_key();
                    let height = self.gpu.as_ref().map_or(1.0, |g| g.config.height as f32);
                    self.steer(|o| {
                        if pan {
                            o.pan(dx, dy, height);
                        } else {
                            o.yaw -= dx * 0.01;
                            o.pitch = (o.pitch + dy * 0.01).clamp(-1.5, 1.5);
                        }
                    })?;
                }
            }
            WindowEvent::MouseWheel { delta, .. } => {
                let steps = match delta {
                    MouseScrollDelta::LineDelta(_, y) => y,
                    MouseScrollDelta::PixelDelta(p) => p.y as f32 / 40.0,
                };
                self.steer(|o| o.distance *= 0.9f32.powf(steps))?;
            }
            WindowEvent::RedrawRequested => {
                if self.options.orbit && self.presented > 0 {
                    self.steer(|o| o.yaw += 0.05)?;
                }
                if self.options.cycle_methods
                    && self.presented > 0
                    && let Some(g) = self.gpu.as_mut()
                {
                    let all = Method::ALL;
                    let at = all.iter().position(|&m| m == g.render.config().method);
                    let next = all[at.map_or(0, |i| (i + 1) % all.len())];
                    g.render.set_method(next)?;
                }
                let last = self.options.frames.is_some_and(|n| self.presented + 1 >= n);
                let shot = self.options.screenshot.clone().filter(|_| last);
                if let Some(g) = self.gpu.as_mut() {
                    g.frame(shot.as_deref())?;
                    self.presented += 1;
                }
                if last {
                    event_loop.exit();
                }
            }
            _ => {}
        }
        Ok(())
    }
}

impl ApplicationHandler for App {
    fn resumed(&mut self, event_loop: &ActiveEventLoop) {
        if self.gpu.is_some() {
            return;
        }
        let (w, h) = self.options.size;
        let attributes = Window::default_attributes()
            .with_title("veach")
            .with_inner_size(PhysicalSize::new(w, h));
        let made = event_loop
            .create_window(attributes)
            .map_err(anyhow::Error::from)
            .and_then(|w| Gpu::new(Arc::new(w), &self.scene));
        match made {
            Ok(g) => self.gpu = Some(g),
            Err(e) => self.fail(event_loop, e),
        }
    }

    fn window_event(&mut self, event_loop: &ActiveEventLoop, _: WindowId, event: WindowEvent) {
        if let Err(e) = self.event(event_loop, event) {
            self.fail(event_loop, e);
        }
    }

    fn about_to_wait(&mut self, _: &ActiveEventLoop) {
        if let Some(g) = &self.gpu {
            g.window.request_redraw();
        }
    }
}

fn main() -> anyhow::Result<()> {
    env_logger_lite();
    let options = options()?;
    let scene = Scene::from_gltf(&options.scene)?;
    let event_loop = EventLoop::new()?;
    event_loop.set_control_flow(ControlFlow::Poll);
    let mut app = App {
        options,
        scene,
        gpu: None,
        error: None,
        presented: 0,
        start: Instant::now(),
        drag: None,
        cursor: (0.0, 0.0),
        modifiers: ModifiersState::default(),
    };
    event_loop.run_app(&mut app)?;
    if let Some(e) = app.error {
        return Err(e);
    }
    println!(
        "presented {} frames in {:.2} s",
        app.presented,
        app.start.elapsed().as_secs_f64()
    );
    if let Some(n) = app.options.frames
        && app.presented < n
    {
        anyhow::bail!("presented {} of {n} frames", app.presented);
    }
    Ok(())
}

/// Warnings from wgpu and Veach on standard error, without a logging crate.
fn env_logger_lite() {
    struct Stderr;
    impl log::Log for Stderr {
        fn enabled(&self, m: &log::Metadata) -> bool {
            m.level() <= log::Level::Warn
        }
        fn log(&self, r: &log::Record) {
            if self.enabled(r.metadata()) {
                eprintln!("{}: {}", r.level(), r.args());
            }
        }
        fn flush(&self) {}
    }
    static LOGGER: Stderr = Stderr;
    let _ = log::set_logger(&LOGGER);
    log::set_max_level(log::LevelFilter::Warn);
}
