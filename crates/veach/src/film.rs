//! The film: per-pixel sums, sums of squares and sample counts on the GPU, read back as the
//! mean image and the variance of each pixel's mean.

use crate::error::Result;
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
    /// atomics, from any path).
    pub splat: wgpu::Buffer,
    /// Sample passes rendered (the splat sums' divisor).
    pub passes: u32,
    /// Largest path length with per-technique images (0: none).
    pub technique_depth: u32,
    /// Per technique (s, t) of length ≤ `technique_depth` and pixel: weighted rgb, then
    /// unweighted rgb (f32 bits, atomics).
    pub techniques: wgpu::Buffer,
    /// Per pixel: rgb sums of the contribution removed by clamping virtual point lights.
    pub loss: wgpu::Buffer,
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
    /// `technique_depth` (0: none).
    pub fn new(ctx: &GpuContext, width: u32, height: u32, technique_depth: u32) -> Result<Self> {
        let bytes = u64::from(width) * u64::from(height) * 16;
        ctx.check_binding("film", bytes)?;
        let make = |label| {
            ctx.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some(label),
                size: bytes.max(16),
                usage: wgpu::BufferUsages::STORAGE
                    | wgpu::BufferUsages::COPY_SRC
                    | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            })
        };
        let (sum, sq, splat, loss) = ctx.scoped(|| {
            let splat = ctx.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("film splat"),
                size: (bytes / 16 * 12).max(16),
                usage: wgpu::BufferUsages::STORAGE
                    | wgpu::BufferUsages::COPY_SRC
                    | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            });
            (
                make("film sum"),
                make("film squares"),
                splat,
                make("film clamp loss"),
            )
        })?;
        let tech_bytes = (bytes / 16) * 24 * u64::from(technique_count(technique_depth));
        ctx.check_binding("per-technique images", tech_bytes)?;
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
            passes: 0,
            technique_depth,
            techniques,
            loss,
        })
    }

    /// Reads the film back.
    pub fn read(&self, ctx: &GpuContext) -> Result<FilmImage> {
        let sum: Vec<[f32; 4]> = ctx.read_buffer(&self.sum)?;
        let sq: Vec<[f32; 4]> = ctx.read_buffer(&self.sq)?;
        let splat: Vec<[f32; 3]> = ctx.read_buffer(&self.splat)?;
        let loss: Vec<[f32; 4]> = ctx.read_buffer(&self.loss)?;
        let passes = f64::from(self.passes.max(1));
        let n = (self.width * self.height) as usize;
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
