//! The film: per-pixel sums, sums of squares and sample counts on the GPU, read back as the
//! mean image and the variance of each pixel's mean.

use crate::error::{Error, Result};
use crate::gpu::GpuContext;
use crate::image::Image;

/// Film buffers on the GPU.
pub struct Film {
    /// Width.
    pub width: u32,
    /// Height.
    pub height: u32,
    /// Per pixel: rgb sums, w = sample count.
    pub sum: wgpu::Buffer,
    /// Per pixel: rgb sums of squares.
    pub sq: wgpu::Buffer,
    /// Per pixel: rgb splat sums (f32 bits; light tracing and connections add here with
    /// atomics, from any path); a placeholder of 256 bytes for methods that do not splat.
    pub splat: wgpu::Buffer,
    /// Whether `splat` is the image's (else a placeholder).
    pub splats: bool,
    /// Sample passes rendered (the splat sums' divisor).
    pub passes: u32,
    /// Largest path length with per-technique images (0: none).
    pub technique_depth: u32,
    /// Per technique (s, t) of length ≤ `technique_depth` and pixel: weighted rgb, then
    /// unweighted rgb (f32 bits, atomics).
    pub techniques: wgpu::Buffer,
    /// Per pixel: rgb sums of the contribution removed by clamping virtual point lights; a
    /// placeholder of 256 bytes when nothing is clamped.
    pub loss: wgpu::Buffer,
    /// Whether `loss` is the image's (else a placeholder).
    pub clamp_loss: bool,
    memory: crate::gpu::MemoryReservation,
}

/// The number of techniques (s, t) with 1 ≤ k = s + t − 1 ≤ `depth`: k + 1 of each length.
pub fn technique_count(depth: u32) -> u32 {
    depth * (depth + 3) / 2
}

/// One technique's images: (s, t), path length, MIS-weighted and unweighted.
#[derive(Clone, Debug)]
pub struct TechniqueImage {
    /// Light subpath vertices.
    pub s: u32,
    /// Camera subpath vertices (the pinhole counts).
    pub t: u32,
    /// The MIS-weighted contribution (these sum to the bidirectional image).
    pub weighted: Image,
    /// The technique alone: an unbiased estimator of all light of path length s + t − 1 that
    /// it can sample.
    pub unweighted: Image,
}

/// The film read back: the estimate and its per-pixel variance.
#[derive(Clone, Debug)]
pub struct FilmImage {
    /// Mean of each pixel's samples.
    pub mean: Image,
    /// Estimated variance of each pixel's mean: the sample variance over n − 1, divided by n,
    /// of the per-path (camera) estimates. Splatted contributions (light tracing, and
    /// bidirectional connections) are not in it: estimate their variance from independent
    /// renders.
    pub variance: Image,
    /// Samples per pixel (sample passes).
    pub samples: u32,
    /// Per-technique images (bidirectional path tracing with technique output on).
    pub techniques: Vec<TechniqueImage>,
    /// Per pixel, the mean contribution that clamping virtual point lights removed (zero for
    /// the other methods): `mean + clamp_loss` is the unclamped estimate.
    pub clamp_loss: Image,
}

impl Film {
    /// A zeroed film of `width` × `height`, with per-technique images of path lengths up to
    /// `technique_depth` (0: none), a splat image if `splats` and a clamp-loss image if
    /// `clamp_loss` (else 256-byte placeholders for their bindings).
    pub fn new(
        ctx: &GpuContext,
        width: u32,
        height: u32,
        technique_depth: u32,
        splats: bool,
        clamp_loss: bool,
    ) -> Result<Self> {
        let bytes = u64::from(width) * u64::from(height) * 16;
        ctx.check_binding("film", bytes)?;
        let tech_bytes = (bytes / 16) * 24 * u64::from(technique_count(technique_depth));
        ctx.check_binding("per-technique images", tech_bytes)?;
        let splat_bytes = if splats { bytes / 16 * 12 } else { 0 }.max(256);
        let loss_bytes = if clamp_loss { bytes } else { 0 }.max(256);
        let memory = ctx.reserve_memory(
            "the film",
            2 * bytes.max(256) + splat_bytes + loss_bytes + tech_bytes.max(256),
        )?;
        let make = |label, size: u64| {
            ctx.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some(label),
                size,
                usage: wgpu::BufferUsages::STORAGE
                    | wgpu::BufferUsages::COPY_SRC
                    | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            })
        };
        let (sum, sq, splat, loss) = ctx.scoped(|| {
            (
                make("film sum", bytes.max(256)),
                make("film squares", bytes.max(256)),
                make("film splat", splat_bytes),
                make("film clamp loss", loss_bytes),
            )
        })?;
        let techniques = ctx.scoped(|| {
            ctx.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("film techniques"),
                size: tech_bytes.max(256),
                usage: wgpu::BufferUsages::STORAGE
                    | wgpu::BufferUsages::COPY_SRC
                    | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            })
        })?;
        Ok(Film {
            width,
            height,
            sum,
            sq,
            splat,
            splats,
            passes: 0,
            technique_depth,
            techniques,
            loss,
            clamp_loss,
            memory,
        })
    }

    /// GPU bytes the film holds.
    pub fn bytes(&self) -> u64 {
        self.memory.bytes()
    }

    /// Reads the film back.
    pub fn read(&self, ctx: &GpuContext) -> Result<FilmImage> {
        let sum: Vec<[f32; 4]> = ctx.read_buffer(&self.sum)?;
        let sq: Vec<[f32; 4]> = ctx.read_buffer(&self.sq)?;
        let n = (self.width * self.height) as usize;
        let splat: Vec<[f32; 3]> = if self.splats {
            ctx.read_buffer(&self.splat)?
        } else {
            vec![[0.0; 3]; n]
        };
        let loss: Vec<[f32; 4]> = if self.clamp_loss {
            ctx.read_buffer(&self.loss)?
        } else {
            vec![[0.0; 4]; n]
        };
        let passes = f64::from(self.passes.max(1));
        let mut mean = Image::new(self.width, self.height);
        let mut variance = Image::new(self.width, self.height);
        let mut clamp_loss = Image::new(self.width, self.height);
        for i in 0..n {
            let count = f64::from(sum[i][3]);
            for c in 0..3 {
                if count > 0.0 {
                    clamp_loss.pixels[i][c] = (f64::from(loss[i][c]) / count) as f32;
                }
                mean.pixels[i][c] = (f64::from(splat[i][c]) / passes) as f32;
                if count > 0.0 {
                    let m = f64::from(sum[i][c]) / count;
                    mean.pixels[i][c] += m as f32;
                    if count > 1.0 {
                        let var =
                            (f64::from(sq[i][c]) / count - m * m).max(0.0) * count / (count - 1.0);
                        variance.pixels[i][c] = (var / count) as f32;
                    }
                }
            }
        }
        let mut techniques = Vec::new();
        if self.technique_depth > 0 {
            let t: Vec<f32> = ctx.read_buffer(&self.techniques)?;
            let mut tag = 0usize;
            for k in 1..=self.technique_depth {
                for s in 0..=k {
                    let mut weighted = Image::new(self.width, self.height);
                    let mut unweighted = Image::new(self.width, self.height);
                    for i in 0..n {
                        let base = (tag * n + i) * 6;
                        for c in 0..3 {
                            weighted.pixels[i][c] = (f64::from(t[base + c]) / passes) as f32;
                            unweighted.pixels[i][c] = (f64::from(t[base + 3 + c]) / passes) as f32;
                        }
                    }
                    techniques.push(TechniqueImage {
                        s,
                        t: k + 1 - s,
                        weighted,
                        unweighted,
                    });
                    tag += 1;
                }
            }
        }
        Ok(FilmImage {
            mean,
            variance,
            samples: self.passes,
            techniques,
            clamp_loss,
        })
    }
}

/// Writes a film's mean image into a caller's `wgpu::Buffer` or `wgpu::Texture` on the GPU
/// (`shaders/kernels/resolve_*.wgsl`), for display without a CPU round trip.
pub(crate) struct Resolver {
    buffer_layout: wgpu::BindGroupLayout,
    buffer_pipeline: wgpu::ComputePipeline,
    /// (format, layout, pipeline) per supported storage-texture format.
    textures: Vec<(
        wgpu::TextureFormat,
        wgpu::BindGroupLayout,
        wgpu::ComputePipeline,
    )>,
}

/// `ResolveParams` of shaders/shared/resolve.wgsl.
#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
struct ResolveParams {
    width: u32,
    height: u32,
    passes: u32,
    splats: u32,
}

impl Resolver {
    pub(crate) fn new(ctx: &GpuContext) -> Result<Self> {
        use crate::gpu::{kernel_pipeline_with, storage_entry, uniform_entry};
        let layout = |out: wgpu::BindGroupLayoutEntry| {
            ctx.device
                .create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
                    label: Some("resolve"),
                    entries: &[
                        uniform_entry(0),
                        storage_entry(1, true),
                        storage_entry(2, true),
                        out,
                    ],
                })
        };
        let buffer_layout = layout(storage_entry(3, false));
        let buffer_pipeline = kernel_pipeline_with(ctx, "resolve_buffer", &[&buffer_layout], &[])?;
        let mut textures = Vec::new();
        for (format, kernel) in [
            (
                wgpu::TextureFormat::Rgba32Float,
                "resolve_texture_rgba32float",
            ),
            (
                wgpu::TextureFormat::Rgba16Float,
                "resolve_texture_rgba16float",
            ),
        ] {
            let l = layout(wgpu::BindGroupLayoutEntry {
                binding: 3,
                visibility: wgpu::ShaderStages::COMPUTE,
                ty: wgpu::BindingType::StorageTexture {
                    access: wgpu::StorageTextureAccess::WriteOnly,
                    format,
                    view_dimension: wgpu::TextureViewDimension::D2,
                },
                count: None,
            });
            let p = kernel_pipeline_with(ctx, kernel, &[&l], &[])?;
            textures.push((format, l, p));
        }
        Ok(Resolver {
            buffer_layout,
            buffer_pipeline,
            textures,
        })
    }

    fn run(
        &self,
        ctx: &GpuContext,
        film: &Film,
        layout: &wgpu::BindGroupLayout,
        pipeline: &wgpu::ComputePipeline,
        out: wgpu::BindingResource<'_>,
    ) -> Result<()> {
        let params = ResolveParams {
            width: film.width,
            height: film.height,
            passes: film.passes,
            splats: u32::from(film.splats),
        };
        ctx.scoped(|| {
            let buf = ctx.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("resolve params"),
                size: std::mem::size_of::<ResolveParams>() as u64,
                usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            });
            ctx.queue.write_buffer(&buf, 0, bytemuck::bytes_of(&params));
            let group = ctx.device.create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some("resolve"),
                layout,
                entries: &[
                    wgpu::BindGroupEntry {
                        binding: 0,
                        resource: buf.as_entire_binding(),
                    },
                    wgpu::BindGroupEntry {
                        binding: 1,
                        resource: film.sum.as_entire_binding(),
                    },
                    wgpu::BindGroupEntry {
                        binding: 2,
                        resource: film.splat.as_entire_binding(),
                    },
                    wgpu::BindGroupEntry {
                        binding: 3,
                        resource: out,
                    },
                ],
            });
            let mut enc = ctx.device.create_command_encoder(&Default::default());
            {
                let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                    label: Some("resolve"),
                    timestamp_writes: None,
                });
                pass.set_pipeline(pipeline);
                pass.set_bind_group(0, &group, &[]);
                pass.dispatch_workgroups(film.width.div_ceil(8), film.height.div_ceil(8), 1);
            }
            ctx.queue.submit([enc.finish()]);
        })
    }

    /// Writes `film`'s mean image into `out`: `width × height` vec4<f32> (rgb, a = 1),
    /// row-major from the top-left. `out` needs `STORAGE` usage and at least that size.
    pub(crate) fn to_buffer(
        &self,
        ctx: &GpuContext,
        film: &Film,
        out: &wgpu::Buffer,
    ) -> Result<()> {
        let need = u64::from(film.width) * u64::from(film.height) * 16;
        if !out.usage().contains(wgpu::BufferUsages::STORAGE) {
            return Err(Error::InvalidConfig(
                "the output buffer needs wgpu::BufferUsages::STORAGE".into(),
            ));
        }
        if out.size() < need {
            return Err(Error::InvalidConfig(format!(
                "the output buffer holds {} bytes; a {}x{} image needs {need} (16 per pixel)",
                out.size(),
                film.width,
                film.height
            )));
        }
        self.run(
            ctx,
            film,
            &self.buffer_layout,
            &self.buffer_pipeline,
            out.as_entire_binding(),
        )
    }

    /// Writes `film`'s mean image into `texture` (2D, the image's size, `Rgba32Float` or
    /// `Rgba16Float`, `STORAGE_BINDING` usage; mip level 0, layer 0).
    pub(crate) fn to_texture(
        &self,
        ctx: &GpuContext,
        film: &Film,
        texture: &wgpu::Texture,
    ) -> Result<()> {
        let (_, layout, pipeline) = self
            .textures
            .iter()
            .find(|(f, _, _)| *f == texture.format())
            .ok_or_else(|| {
                Error::InvalidConfig(format!(
                    "output texture format {:?}: use Rgba32Float or Rgba16Float",
                    texture.format()
                ))
            })?;
        if !texture
            .usage()
            .contains(wgpu::TextureUsages::STORAGE_BINDING)
        {
            return Err(Error::InvalidConfig(
                "the output texture needs wgpu::TextureUsages::STORAGE_BINDING".into(),
            ));
        }
        if texture.dimension() != wgpu::TextureDimension::D2
            || (texture.width(), texture.height()) != (film.width, film.height)
        {
            return Err(Error::InvalidConfig(format!(
                "the output texture is {}x{} ({:?}); the image is a 2D {}x{}",
                texture.width(),
                texture.height(),
                texture.dimension(),
                film.width,
                film.height
            )));
        }
        let view = texture.create_view(&wgpu::TextureViewDescriptor {
            base_mip_level: 0,
            mip_level_count: Some(1),
            base_array_layer: 0,
            array_layer_count: Some(1),
            dimension: Some(wgpu::TextureViewDimension::D2),
            ..Default::default()
        });
        self.run(
            ctx,
            film,
            layout,
            pipeline,
            wgpu::BindingResource::TextureView(&view),
        )
    }
}
