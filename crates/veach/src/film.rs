//! The film: per-pixel sums, sums of squares and sample counts on the GPU, read back as the
//! mean image and the variance of each pixel's mean.

use crate::error::{Error, Result};
use crate::gpu::GpuContext;
use crate::image::Image;

/// u32 words per pixel of the film's sums: rgb as 128-bit fixed point (four limbs each, least
/// significant first, in units of 2^-48: `shaders/shared/film.wgsl`), then the sample count
/// and three zero words (whole vec4s for the GPU).
pub const SUM_WORDS: u32 = 16;
/// u32 words per pixel of the film's sums of squares (rgb, fixed point as the sums).
pub const SQ_WORDS: u32 = 12;
/// u32 words per pixel of the AOV sums (after the squares, with AOVs on): seven values, each
/// exact fixed point in two limbs, in units of 2^-24 (normals stored plus one), then two zero
/// words.
pub const AOV_WORDS: u32 = 16;

/// Word offsets of each AOV in a pixel's [`AOV_WORDS`].
pub mod aov {
    /// Albedo (rgb): the base colour at the first non-delta camera vertex.
    pub const ALBEDO: u32 = 0;
    /// Normal (xyz, plus one): the shading normal there, facing the ray.
    pub const NORMAL: u32 = 6;
    /// Depth: the first hit's distance from the camera.
    pub const DEPTH: u32 = 12;
}

/// The value of a fixed-point sum's four limbs (`shaders/shared/film.wgsl`), rounded to f64
/// once.
pub fn fixed_value(limbs: &[u32]) -> f64 {
    let v = limbs
        .iter()
        .rev()
        .fold(0u128, |acc, &l| (acc << 32) | u128::from(l));
    v as f64 * 2f64.powi(-48)
}

/// Film buffers on the GPU.
pub struct Film {
    /// Width.
    pub width: u32,
    /// Height.
    pub height: u32,
    /// Per pixel: [`SUM_WORDS`] (rgb sums as exact fixed point, then the sample count).
    pub sum: wgpu::Buffer,
    /// Per pixel: [`SQ_WORDS`] (rgb sums of squares), then with AOVs [`AOV_WORDS`] per
    /// pixel.
    pub sq: wgpu::Buffer,
    /// Per pixel: the pass's rgb splat sums (f32 bits; light tracing and connections add here
    /// with atomics, from any path), folded into `sum` and `sq` at the end of every pass; a
    /// placeholder of 256 bytes for methods that do not splat.
    pub splat: wgpu::Buffer,
    /// Per pixel, with splats: the pass's camera-path sample (rgb, w = 1 if there was one),
    /// squared with the pass's splats at its end; else a placeholder of 256 bytes.
    pub pass_sample: wgpu::Buffer,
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
    /// Whether `sq` holds the AOVs.
    pub aovs: bool,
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

/// Auxiliary images for denoisers and compositing, averaged over each pixel's camera paths
/// (so anti-aliased like the image): albedo and normal at the first non-delta vertex of the
/// camera path (through mirrors and glass, as Open Image Denoise defines them; zero where the
/// path leaves the scene or ends on delta vertices), depth at its first hit.
#[derive(Clone, Debug)]
pub struct Aovs {
    /// The base colour (textures and vertex colours applied) at the first non-delta vertex.
    pub albedo: Image,
    /// The shading normal there (world space, facing the camera ray; the mean over the
    /// pixel's paths, so shorter than 1 where they disagree).
    pub normal: Image,
    /// The distance from the camera to the first hit along the ray (0 where nothing is hit),
    /// in every channel.
    pub depth: Image,
}

/// The film read back: the estimate and its per-pixel variance.
#[derive(Clone, Debug)]
pub struct FilmImage {
    /// Mean of each pixel's samples.
    pub mean: Image,
    /// Estimated variance of each pixel's mean: the sample variance over n − 1, divided by n,
    /// of the pixel's per-pass estimates (its camera path's sample plus, for the methods that
    /// splat, everything splatted onto it in that pass). An estimate of the mean's error with
    /// [`crate::Sampler::Independent`]; with [`crate::Sampler::Sobol`], whose passes are
    /// correlated, usually an overestimate of it.
    pub variance: Image,
    /// Samples per pixel (sample passes).
    pub samples: u32,
    /// Per pixel, the camera paths that reached the film (`samples` for every pixel of
    /// methods with camera subpaths; 0 for light tracing).
    pub pixel_samples: Vec<u32>,
    /// Per-technique images (bidirectional path tracing with technique output on).
    pub techniques: Vec<TechniqueImage>,
    /// Per pixel, the mean contribution that clamping virtual point lights removed (zero for
    /// the other methods): `mean + clamp_loss` is the unclamped estimate.
    pub clamp_loss: Image,
    /// The AOVs, when the render asked for them ([`crate::RenderConfig::aovs`]).
    pub aovs: Option<Aovs>,
}

/// An auxiliary output of a multi-channel EXR ([`FilmImage::save_exr_with`]), with the
/// channel names Mitsuba, pbrt and Open Image Denoise users expect.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Aov {
    /// `variance.R/G/B`: the variance of each pixel's mean ([`FilmImage::variance`]).
    Variance,
    /// `albedo.R/G/B` ([`Aovs::albedo`]).
    Albedo,
    /// `normal.X/Y/Z` ([`Aovs::normal`]).
    Normal,
    /// `depth.Z` ([`Aovs::depth`]).
    Depth,
    /// `spp`: the camera paths each pixel's mean is over ([`FilmImage::pixel_samples`]).
    Spp,
}

impl Aov {
    /// Every AOV, in channel order.
    pub const ALL: [Aov; 5] = [
        Aov::Variance,
        Aov::Albedo,
        Aov::Normal,
        Aov::Depth,
        Aov::Spp,
    ];

    /// Whether the render must accumulate it ([`crate::RenderConfig::aovs`]); the variance
    /// and the sample counts are in every film.
    pub fn needs_render_aovs(self) -> bool {
        matches!(self, Aov::Albedo | Aov::Normal | Aov::Depth)
    }

    /// Parses a comma-separated list of `variance`, `albedo`, `normal`, `depth`, `spp`, or
    /// `all`.
    pub fn parse_list(list: &str) -> Result<Vec<Aov>> {
        let mut out = Vec::new();
        for name in list.split(',').map(str::trim) {
            let more: &[Aov] = match name {
                "all" => &Aov::ALL,
                "variance" => &[Aov::Variance],
                "albedo" => &[Aov::Albedo],
                "normal" => &[Aov::Normal],
                "depth" => &[Aov::Depth],
                "spp" => &[Aov::Spp],
                other => {
                    return Err(Error::InvalidConfig(format!(
                        "unknown AOV {other:?}: the AOVs are variance, albedo, normal, depth, spp (or all)"
                    )));
                }
            };
            for a in more {
                if !out.contains(a) {
                    out.push(*a);
                }
            }
        }
        Ok(out)
    }
}

impl FilmImage {
    /// The EXR channels of the image (`R`, `G`, `B`) and of `aovs`, by name; an AOV the
    /// render did not accumulate is an error.
    pub fn channels(&self, aovs: &[Aov]) -> Result<Vec<(String, Vec<f32>)>> {
        let plane = |img: &Image, c: usize| img.pixels.iter().map(|p| p[c]).collect::<Vec<f32>>();
        let mut out = vec![
            ("R".to_string(), plane(&self.mean, 0)),
            ("G".to_string(), plane(&self.mean, 1)),
            ("B".to_string(), plane(&self.mean, 2)),
        ];
        let missing = || {
            Error::InvalidConfig(
                "the albedo, normal and depth AOVs need a render with AOVs on (RenderConfig::aovs, --aovs)"
                    .into(),
            )
        };
        for aov in aovs {
            let (img, names): (&Image, &[&str]) = match aov {
                Aov::Variance => (&self.variance, &["variance.R", "variance.G", "variance.B"]),
                Aov::Albedo => (
                    &self.aovs.as_ref().ok_or_else(missing)?.albedo,
                    &["albedo.R", "albedo.G", "albedo.B"],
                ),
                Aov::Normal => (
                    &self.aovs.as_ref().ok_or_else(missing)?.normal,
                    &["normal.X", "normal.Y", "normal.Z"],
                ),
                Aov::Depth => (&self.aovs.as_ref().ok_or_else(missing)?.depth, &["depth.Z"]),
                Aov::Spp => {
                    let spp = self.pixel_samples.iter().map(|&n| n as f32).collect();
                    out.push(("spp".to_string(), spp));
                    continue;
                }
            };
            for (c, name) in names.iter().enumerate() {
                out.push((name.to_string(), plane(img, c)));
            }
        }
        Ok(out)
    }

    /// Saves the image with `aovs` as one multi-channel f32 EXR (channels of
    /// [`FilmImage::channels`]).
    pub fn save_exr_with(&self, path: impl AsRef<std::path::Path>, aovs: &[Aov]) -> Result<()> {
        use exr::prelude::*;
        let path = path.as_ref();
        let channels: SmallVec<[AnyChannel<FlatSamples>; 4]> = self
            .channels(aovs)?
            .into_iter()
            .map(|(name, v)| AnyChannel::new(name.as_str(), FlatSamples::F32(v)))
            .collect();
        let size = (self.mean.width as usize, self.mean.height as usize);
        let layer = Layer::new(
            size,
            LayerAttributes::default(),
            Encoding::SMALL_LOSSLESS,
            AnyChannels::sort(channels),
        );
        exr::image::Image::from_layer(layer)
            .write()
            .to_file(path)
            .map_err(|e| crate::Error::Image {
                path: path.into(),
                message: e.to_string(),
            })
    }
}

/// A film's sums as numbers: what [`FilmImage`] is computed from, read back from the GPU or
/// merged from films of disjoint pass ranges ([`crate::partial::PartialFilm`]). The sums and
/// squares are exact fixed point, so merging them is exact.
#[derive(Clone, Debug, PartialEq)]
pub struct FilmSums {
    /// Width.
    pub width: u32,
    /// Height.
    pub height: u32,
    /// Sample passes in the sums.
    pub passes: u32,
    /// [`SUM_WORDS`] per pixel.
    pub sum: Vec<u32>,
    /// [`SQ_WORDS`] per pixel.
    pub sq: Vec<u32>,
    /// [`AOV_WORDS`] per pixel, or empty without AOVs.
    pub aov: Vec<u32>,
    /// Rgba clamp-loss sums per pixel, or empty.
    pub loss: Vec<f32>,
    /// Largest path length of the technique images (0: none).
    pub technique_depth: u32,
    /// Per technique and pixel: weighted rgb, unweighted rgb; or empty.
    pub techniques: Vec<f32>,
}

/// Adds `b`'s fixed-point sums (`limbs` words each) into `a`'s exactly; `false` on overflow.
fn add_fixed(a: &mut [u32], b: &[u32]) -> bool {
    let mut carry = 0u64;
    for (x, y) in a.iter_mut().zip(b) {
        let s = u64::from(*x) + u64::from(*y) + carry;
        *x = s as u32;
        carry = s >> 32;
    }
    carry == 0
}

impl FilmSums {
    fn pixels(&self) -> usize {
        self.width as usize * self.height as usize
    }

    /// Adds `other`'s sums to these: exactly for the sums, squares, AOVs and sample counts
    /// (what camera paths add), with one f32 rounding per value for the splat, clamp-loss and
    /// technique sums (whose GPU atomics are not ordered anyway). The films must have the
    /// same size and buffers.
    pub fn add(&mut self, other: &FilmSums) -> Result<()> {
        let same = (self.width, self.height, self.technique_depth)
            == (other.width, other.height, other.technique_depth)
            && (self.aov.len(), self.loss.len(), self.techniques.len())
                == (other.aov.len(), other.loss.len(), other.techniques.len());
        if !same || self.sum.len() != other.sum.len() || self.sq.len() != other.sq.len() {
            return Err(Error::InvalidConfig(
                "films of different sizes or outputs cannot be added".into(),
            ));
        }
        let overflow = || Error::InvalidConfig("a pixel's sum overflows 2^80".into());
        for (a, b) in self
            .sum
            .chunks_exact_mut(SUM_WORDS as usize)
            .zip(other.sum.chunks_exact(SUM_WORDS as usize))
        {
            for c in 0..3 {
                if !add_fixed(&mut a[4 * c..4 * c + 4], &b[4 * c..4 * c + 4]) {
                    return Err(overflow());
                }
            }
            a[12] = a[12].checked_add(b[12]).ok_or_else(overflow)?;
        }
        for (a, b) in self.sq.chunks_exact_mut(4).zip(other.sq.chunks_exact(4)) {
            if !add_fixed(a, b) {
                return Err(overflow());
            }
        }
        for (a, b) in self.aov.chunks_exact_mut(2).zip(other.aov.chunks_exact(2)) {
            if !add_fixed(a, b) {
                return Err(overflow());
            }
        }
        for (a, b) in [
            (&mut self.loss, &other.loss),
            (&mut self.techniques, &other.techniques),
        ] {
            for (x, y) in a.iter_mut().zip(b.iter()) {
                *x += *y;
            }
        }
        self.passes = self.passes.checked_add(other.passes).ok_or_else(overflow)?;
        Ok(())
    }

    /// The image, its variance, the AOVs and the technique images these sums make.
    pub fn image(&self) -> FilmImage {
        let n = self.pixels();
        let passes = f64::from(self.passes.max(1));
        let mut mean = Image::new(self.width, self.height);
        let mut variance = Image::new(self.width, self.height);
        let mut clamp_loss = Image::new(self.width, self.height);
        let pixel_samples: Vec<u32> = self
            .sum
            .chunks_exact(SUM_WORDS as usize)
            .map(|s| s[12])
            .collect();
        let mut aovs = (!self.aov.is_empty()).then(|| Aovs {
            albedo: Image::new(self.width, self.height),
            normal: Image::new(self.width, self.height),
            depth: Image::new(self.width, self.height),
        });
        for i in 0..n {
            let s = &self.sum[i * SUM_WORDS as usize..(i + 1) * SUM_WORDS as usize];
            let q = &self.sq[i * SQ_WORDS as usize..(i + 1) * SQ_WORDS as usize];
            let count = f64::from(s[12]);
            for c in 0..3 {
                if count > 0.0 {
                    if !self.loss.is_empty() {
                        clamp_loss.pixels[i][c] = (f64::from(self.loss[4 * i + c]) / count) as f32;
                    }
                    let m = fixed_value(&s[4 * c..4 * c + 4]) / count;
                    mean.pixels[i][c] = m as f32;
                    if count > 1.0 {
                        let sq = fixed_value(&q[4 * c..4 * c + 4]);
                        let var = (sq / count - m * m).max(0.0) * count / (count - 1.0);
                        variance.pixels[i][c] = (var / count) as f32;
                    }
                }
            }
            if let Some(a) = aovs.as_mut()
                && count > 0.0
            {
                let w = &self.aov[i * AOV_WORDS as usize..(i + 1) * AOV_WORDS as usize];
                let avg = |k: u32| {
                    let k = k as usize;
                    let v = (u64::from(w[k + 1]) << 32) | u64::from(w[k]);
                    v as f64 * 2f64.powi(-24) / count
                };
                for c in 0..3 {
                    let c2 = 2 * c as u32;
                    a.albedo.pixels[i][c] = avg(aov::ALBEDO + c2) as f32;
                    a.normal.pixels[i][c] = (avg(aov::NORMAL + c2) - 1.0) as f32;
                }
                a.depth.pixels[i] = [avg(aov::DEPTH) as f32; 3];
            }
        }
        let mut techniques = Vec::new();
        if self.technique_depth > 0 && !self.techniques.is_empty() {
            let t = &self.techniques;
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
        FilmImage {
            mean,
            variance,
            samples: self.passes,
            pixel_samples,
            techniques,
            clamp_loss,
            aovs,
        }
    }
}

impl Film {
    /// A zeroed film of `width` × `height`, with per-technique images of path lengths up to
    /// `technique_depth` (0: none), a splat image if `splats`, a clamp-loss image if
    /// `clamp_loss` (else 256-byte placeholders for their bindings) and AOVs if `aovs`.
    pub fn new(
        ctx: &GpuContext,
        width: u32,
        height: u32,
        technique_depth: u32,
        splats: bool,
        clamp_loss: bool,
        aovs: bool,
    ) -> Result<Self> {
        let pixels = u64::from(width) * u64::from(height);
        let sum_bytes = pixels * u64::from(SUM_WORDS) * 4;
        let sq_bytes = pixels * u64::from(SQ_WORDS + if aovs { AOV_WORDS } else { 0 }) * 4;
        ctx.check_binding("film", sum_bytes)?;
        ctx.check_binding("film squares and AOVs", sq_bytes)?;
        let tech_bytes = pixels * 24 * u64::from(technique_count(technique_depth));
        ctx.check_binding("per-technique images", tech_bytes)?;
        let splat_bytes = if splats { pixels * 12 } else { 0 }.max(256);
        let pass_bytes = if splats { pixels * 16 } else { 0 }.max(256);
        let loss_bytes = if clamp_loss { pixels * 16 } else { 0 }.max(256);
        let memory = ctx.reserve_memory(
            "the film",
            sum_bytes.max(256)
                + sq_bytes.max(256)
                + splat_bytes
                + pass_bytes
                + loss_bytes
                + tech_bytes.max(256),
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
        let (sum, sq, splat, pass_sample, loss, techniques) = ctx.scoped(|| {
            (
                make("film sum", sum_bytes.max(256)),
                make("film squares", sq_bytes.max(256)),
                make("film splat", splat_bytes),
                make("film pass sample", pass_bytes),
                make("film clamp loss", loss_bytes),
                make("film techniques", tech_bytes.max(256)),
            )
        })?;
        Ok(Film {
            width,
            height,
            sum,
            sq,
            splat,
            pass_sample,
            splats,
            passes: 0,
            technique_depth,
            techniques,
            loss,
            clamp_loss,
            aovs,
            memory,
        })
    }

    /// GPU bytes the film holds.
    pub fn bytes(&self) -> u64 {
        self.memory.bytes()
    }

    /// Whether the film has the buffers a render of `width` × `height` with these outputs
    /// needs (so it can be cleared and reused).
    pub fn fits(
        &self,
        width: u32,
        height: u32,
        technique_depth: u32,
        splats: bool,
        clamp_loss: bool,
        aovs: bool,
    ) -> bool {
        (self.width, self.height, self.technique_depth) == (width, height, technique_depth)
            && (self.splats, self.clamp_loss, self.aovs) == (splats, clamp_loss, aovs)
    }

    /// Zeroes every sum (submitted, not waited for): the film of no pass.
    pub fn clear(&mut self, ctx: &GpuContext) {
        let mut enc = ctx.device.create_command_encoder(&Default::default());
        for b in [
            &self.sum,
            &self.sq,
            &self.splat,
            &self.pass_sample,
            &self.techniques,
            &self.loss,
        ] {
            enc.clear_buffer(b, 0, None);
        }
        ctx.queue.submit([enc.finish()]);
        self.passes = 0;
    }

    /// Reads the film's sums back.
    #[cfg(not(target_arch = "wasm32"))]
    pub fn read_sums(&self, ctx: &GpuContext) -> Result<FilmSums> {
        pollster::block_on(self.read_sums_async(ctx))
    }

    /// [`read_sums`](Self::read_sums) without blocking.
    pub async fn read_sums_async(&self, ctx: &GpuContext) -> Result<FilmSums> {
        let n = self.width as usize * self.height as usize;
        let mut sum: Vec<u32> = ctx.read_buffer_async(&self.sum).await?;
        sum.truncate(n * SUM_WORDS as usize);
        let mut sq_aov: Vec<u32> = ctx.read_buffer_async(&self.sq).await?;
        let sq_words = n * SQ_WORDS as usize;
        let aov = if self.aovs {
            sq_aov[sq_words..sq_words + n * AOV_WORDS as usize].to_vec()
        } else {
            Vec::new()
        };
        sq_aov.truncate(sq_words);
        async fn floats(
            ctx: &GpuContext,
            on: bool,
            buffer: &wgpu::Buffer,
            len: usize,
        ) -> Result<Vec<f32>> {
            if !on {
                return Ok(Vec::new());
            }
            let mut v: Vec<f32> = ctx.read_buffer_async(buffer).await?;
            v.truncate(len);
            Ok(v)
        }
        let tech_len = n * 6 * technique_count(self.technique_depth) as usize;
        let loss = floats(ctx, self.clamp_loss, &self.loss, n * 4).await?;
        let techniques = floats(ctx, self.technique_depth > 0, &self.techniques, tech_len).await?;
        Ok(FilmSums {
            width: self.width,
            height: self.height,
            passes: self.passes,
            sum,
            sq: sq_aov,
            aov,
            loss,
            technique_depth: self.technique_depth,
            techniques,
        })
    }

    /// Reads the film back.
    #[cfg(not(target_arch = "wasm32"))]
    pub fn read(&self, ctx: &GpuContext) -> Result<FilmImage> {
        Ok(self.read_sums(ctx)?.image())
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
    pad0: u32,
    pad1: u32,
}

impl Resolver {
    pub(crate) fn new(ctx: &GpuContext) -> Result<Self> {
        use crate::gpu::{kernel_pipeline_with, storage_entry, uniform_entry};
        let layout = |out: wgpu::BindGroupLayoutEntry| {
            ctx.device
                .create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
                    label: Some("resolve"),
                    entries: &[uniform_entry(0), storage_entry(1, true), out],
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
            pad0: 0,
            pad1: 0,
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
        let bad = |problem: String| Error::IncompatibleResource {
            resource: "the output buffer",
            problem,
        };
        if !out.usage().contains(wgpu::BufferUsages::STORAGE) {
            return Err(bad("it needs wgpu::BufferUsages::STORAGE".into()));
        }
        if out.size() < need {
            return Err(bad(format!(
                "it holds {} bytes; a {}x{} image needs {need} (16 per pixel)",
                out.size(),
                film.width,
                film.height
            )));
        }
        foreign_resource_guard("the output buffer", || {
            self.run(
                ctx,
                film,
                &self.buffer_layout,
                &self.buffer_pipeline,
                out.as_entire_binding(),
            )
        })
    }

    /// Writes `film`'s mean image into `texture` (2D, the image's size, `Rgba32Float` or
    /// `Rgba16Float`, `STORAGE_BINDING` usage; mip level 0, layer 0).
    pub(crate) fn to_texture(
        &self,
        ctx: &GpuContext,
        film: &Film,
        texture: &wgpu::Texture,
    ) -> Result<()> {
        let bad = |problem: String| Error::IncompatibleResource {
            resource: "the output texture",
            problem,
        };
        let (_, layout, pipeline) = self
            .textures
            .iter()
            .find(|(f, _, _)| *f == texture.format())
            .ok_or_else(|| {
                bad(format!(
                    "format {:?}: use Rgba32Float or Rgba16Float",
                    texture.format()
                ))
            })?;
        if !texture
            .usage()
            .contains(wgpu::TextureUsages::STORAGE_BINDING)
        {
            return Err(bad("it needs wgpu::TextureUsages::STORAGE_BINDING".into()));
        }
        if texture.dimension() != wgpu::TextureDimension::D2
            || (texture.width(), texture.height()) != (film.width, film.height)
        {
            return Err(bad(format!(
                "it is {}x{} ({:?}); the image is a 2D {}x{}",
                texture.width(),
                texture.height(),
                texture.dimension(),
                film.width,
                film.height
            )));
        }
        foreign_resource_guard("the output texture", || {
            self.texture_run(ctx, film, texture, layout, pipeline)
        })
    }

    fn texture_run(
        &self,
        ctx: &GpuContext,
        film: &Film,
        texture: &wgpu::Texture,
        layout: &wgpu::BindGroupLayout,
        pipeline: &wgpu::ComputePipeline,
    ) -> Result<()> {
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

/// Runs `f`, which binds `resource` handed in by the caller: a resource of another device of
/// the same wgpu instance is a validation error (caught by the error scopes), but one of
/// another instance makes wgpu-core panic looking it up. That panic is caught here and
/// returned as [`Error::IncompatibleResource`] (wgpu's panic message is still printed by the
/// panic hook).
fn foreign_resource_guard(resource: &'static str, f: impl FnOnce() -> Result<()>) -> Result<()> {
    match std::panic::catch_unwind(std::panic::AssertUnwindSafe(f)) {
        Ok(r) => r,
        Err(panic) => {
            let msg = panic
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| panic.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_default();
            Err(Error::IncompatibleResource {
                resource,
                problem: format!("it does not belong to this renderer's device (wgpu: {msg})"),
            })
        }
    }
}
