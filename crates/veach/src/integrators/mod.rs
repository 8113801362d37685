//! Rendering methods. Each is a set of techniques built from the same wavefront stages
//! (docs/architecture.md): start subpaths, extend them, connect them. Each method's
//! plan — its techniques, per-path state and ordered stages — is written in its own file
//! (`pt.rs`, `lt.rs`, `bpt.rs`, `vpl.rs`, `vcm.rs`, `ppm.rs`) and run by one scheduler
//! (`wavefront.rs`).
//!
//! - [`Method::Pt`]: path tracing — camera subpaths with emission hits (s = 0) and next-event
//!   estimation (s = 1), combined by MIS (power heuristic).
//! - [`Method::Lt`]: light tracing — light subpaths connected to the camera (t = 1), splatted.
//! - [`Method::Bpt`]: bidirectional path tracing — every (s, t), combined by MIS (power or
//!   balance heuristic) through the recursive quantities of Georgiev et al. 2012.
//! - [`Method::Vpl`]: virtual point lights (instant radiosity) — per pass, the vertices of
//!   [`VplOptions::count`] light subpaths become lights shared by every pixel; each camera
//!   path's first non-delta vertex connects to all of them (t = 2, no MIS), with direct light
//!   by light sampling (s = 1) and emission seen directly or through delta bounces (s = 0).
//!   The connection term can be clamped ([`VplOptions::clamp`]); the energy clamping removes
//!   is measured ([`RenderStats::vpl_clamped_energy`], [`FilmImage::clamp_loss`]).
//! - [`Method::Vcm`]: vertex connection and merging — bpt's every (s, t) plus vertex merging
//!   (camera vertices gather the light vertices within a shrinking radius from a hash grid
//!   built on the GPU), all combined by MIS ([`MergeOptions`]).
//! - [`Method::Ppm`]: progressive photon mapping — merging alone, at each camera path's first
//!   non-delta vertex, with emission seen directly or through delta bounces.

mod bpt;
mod lt;
pub(crate) mod plan;
mod ppm;
mod pt;
mod vcm;
mod vpl;
pub(crate) mod wavefront;

use crate::error::{Error, Result};
use crate::film::{Film, FilmImage, Resolver};
use crate::gpu::{GpuContext, SceneBuffers};
use crate::scene::{Camera, Scene};
use std::sync::Arc;
pub use wavefront::CancelToken;
use web_time::{Duration, Instant};

/// A rendering method.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Method {
    /// Path tracing with next-event estimation and MIS.
    Pt,
    /// Light tracing: light subpaths connected to the camera.
    Lt,
    /// Bidirectional path tracing with MIS over all (s, t).
    Bpt,
    /// Virtual point lights (instant radiosity), optionally clamped.
    Vpl,
    /// Vertex connection and merging: bpt's techniques and vertex merging, MIS over all.
    Vcm,
    /// Progressive photon mapping: vertex merging at the first non-delta camera vertex.
    Ppm,
}

impl Method {
    /// Every method, in the order the CLI lists them.
    pub const ALL: [Method; 6] = [
        Method::Pt,
        Method::Lt,
        Method::Bpt,
        Method::Vpl,
        Method::Vcm,
        Method::Ppm,
    ];

    /// Whether the method merges vertices (its estimate is biased, consistent: the bias
    /// vanishes as the merge radius shrinks over passes).
    pub fn merges(self) -> bool {
        matches!(self, Method::Vcm | Method::Ppm)
    }
}

impl std::str::FromStr for Method {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        match s {
            "pt" => Ok(Method::Pt),
            "lt" => Ok(Method::Lt),
            "bpt" => Ok(Method::Bpt),
            "vpl" => Ok(Method::Vpl),
            "vcm" => Ok(Method::Vcm),
            "ppm" => Ok(Method::Ppm),
            other => Err(Error::InvalidConfig(format!(
                "unknown method {other:?}: the methods are pt, lt, bpt, vpl, vcm, ppm"
            ))),
        }
    }
}

impl std::fmt::Display for Method {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Method::Pt => "pt",
            Method::Lt => "lt",
            Method::Bpt => "bpt",
            Method::Vpl => "vpl",
            Method::Vcm => "vcm",
            Method::Ppm => "ppm",
        })
    }
}

/// Options of [`Method::Vpl`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VplOptions {
    /// Light subpaths traced per pass; all their non-delta vertices become the pass's virtual
    /// point lights, shared by every pixel. Each pass draws a new set.
    pub count: u32,
    /// Clamp the connection term (the largest rgb component of f · G · f) to this value:
    /// removes the splotches near corners at the price of a bias, which the render measures.
    /// `None`: unclamped, an unbiased estimator.
    pub clamp: Option<f32>,
    /// Also connect the light subpaths' vertices reached through a delta bounce to the camera
    /// (t = 1, splatted): the caustics L S+ D E (a mirror's or a glass sphere's reflection of
    /// the light on a diffuse surface seen directly), which no other technique of vpl
    /// samples. On by default: without it unclamped vpl misses that light entirely; it costs a
    /// shadow-ray stage per bounce of the light subpaths, whose queue holds only vertices after
    /// a delta bounce (empty in a scene without mirrors or glass).
    pub caustics: bool,
}

impl Default for VplOptions {
    fn default() -> Self {
        VplOptions {
            count: 2048,
            clamp: None,
            caustics: true,
        }
    }
}

/// Options of the methods that merge vertices ([`Method::Vcm`], [`Method::Ppm`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MergeOptions {
    /// The merge radius of the first pass, r_0, in scene units; `None`:
    /// [`MergeOptions::DEFAULT_RADIUS_FRACTION`] of the scene's bounding-sphere radius.
    pub radius: Option<f32>,
    /// The radius of pass i (from 1) is r_0 · i^((α−1)/2) (Knaus and Zwicker 2011): in (0, 1];
    /// 1 keeps it constant (a biased, not consistent, estimate).
    pub alpha: f32,
}

impl MergeOptions {
    /// The default first-pass radius as a fraction of the scene's bounding-sphere radius.
    pub const DEFAULT_RADIUS_FRACTION: f32 = 0.01;

    /// The radius of pass `pass` (from 0) for a first-pass radius `r0`.
    pub fn radius_of_pass(&self, r0: f32, pass: u32) -> f32 {
        let i = f64::from(pass) + 1.0;
        (f64::from(r0) * i.powf((f64::from(self.alpha) - 1.0) * 0.5)) as f32
    }
}

impl Default for MergeOptions {
    fn default() -> Self {
        MergeOptions {
            radius: None,
            alpha: 0.75,
        }
    }
}

/// How [`Method::Bpt`] pairs camera vertices with stored light vertices.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum LightVertices {
    /// Each camera subpath is paired with one light subpath, whose vertices are stored in the
    /// pair's slot, and every camera vertex connects to all of them (Veach's BPT).
    PerPath,
    /// A light vertex cache (after Davidovič et al. 2014): every camera vertex connects to
    /// about as many light vertices as a light subpath stores on average, each a uniformly
    /// chosen vertex of a uniformly chosen light subpath of the sub-pass (so the image also
    /// depends on the paths in flight, which set the sub-passes). The default:
    /// on the Cornell box it has the same error per sample with 14% fewer shadow rays and 10%
    /// fewer instructions per path on lavapipe (see docs/performance.md).
    #[default]
    Cache,
}

impl std::str::FromStr for LightVertices {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        match s {
            "per-path" => Ok(LightVertices::PerPath),
            "cache" => Ok(LightVertices::Cache),
            other => Err(Error::InvalidConfig(format!(
                "unknown light vertex pairing {other:?}: use per-path or cache"
            ))),
        }
    }
}

impl std::fmt::Display for LightVertices {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            LightVertices::PerPath => "per-path",
            LightVertices::Cache => "cache",
        })
    }
}

/// Where a path's random numbers come from.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Sampler {
    /// Independent pseudo-random numbers (PCG32 streams): every sample pass is independent of
    /// the others, so a pixel's variance across passes ([`FilmImage::variance`]) estimates
    /// its error without bias.
    Independent,
    /// Randomised quasi-Monte Carlo: the passes of a pixel (or light subpath slot) are the
    /// points of an Owen-scrambled Sobol sequence, each draw of a path a dimension with its
    /// own scramble, so that the first 2^k passes stratify every decision of a path and each
    /// 2-D draw (pixel jitter, point on a light, BSDF direction) over 2^k cells. Still
    /// unbiased, with less error where the integrand is smooth (see docs/performance.md);
    /// but the passes of a pixel are correlated, so [`FilmImage::variance`] then usually
    /// overestimates the error of the mean (it is no estimate of it: where stratification
    /// gains nothing, an Owen-scrambled net's variance may reach about twice Monte Carlo's).
    /// Renders of different seeds are independent of one another. The default.
    #[default]
    Sobol,
}

impl std::str::FromStr for Sampler {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        match s {
            "independent" => Ok(Sampler::Independent),
            "sobol" => Ok(Sampler::Sobol),
            other => Err(Error::InvalidConfig(format!(
                "unknown sampler {other:?}: use independent or sobol"
            ))),
        }
    }
}

impl std::fmt::Display for Sampler {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Sampler::Independent => "independent",
            Sampler::Sobol => "sobol",
        })
    }
}

/// What to render.
#[derive(Clone, Debug)]
pub struct RenderConfig {
    /// The method.
    pub method: Method,
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
    /// Samples per pixel (an upper bound when `time_budget` is set).
    pub spp: u32,
    /// Stop after this much wall-clock time (checked between submissions).
    pub time_budget: Option<Duration>,
    /// Maximum path length in edges (direct light is 2).
    pub max_depth: u32,
    /// Seed: the same seed gives the same image on the same adapter, bit for bit for pt and
    /// vpl; lt, bpt and vcm splat onto the film with f32 atomic adds, and vcm and ppm merge
    /// light vertices in the order of the grid's atomic appends, both of which can vary
    /// between runs, so their images agree only to rounding.
    pub seed: u32,
    /// Paths in flight per submission; `None` picks it from the adapter's limits (at most 2^20).
    pub max_paths_in_flight: Option<u32>,
    /// MIS with the balance heuristic instead of the power heuristic (pt and bpt).
    pub balance_heuristic: bool,
    /// For [`Method::Bpt`]: also record each technique (s, t) of path length ≤ this, MIS
    /// weighted and unweighted, into [`FilmImage::techniques`] (0: off; at most 8).
    pub technique_depth: u32,
    /// Time each GPU stage with timestamp queries (where available) into
    /// [`RenderStats::stage_seconds`].
    pub profile: bool,
    /// Options of [`Method::Vpl`].
    pub vpl: VplOptions,
    /// Options of [`Method::Vcm`] and [`Method::Ppm`].
    pub merge: MergeOptions,
    /// For [`Method::Bpt`]: which light vertices a camera vertex connects to.
    pub light_vertices: LightVertices,
    /// Also accumulate the AOVs (albedo, normal, depth: [`crate::film::Aovs`]) into
    /// [`FilmImage::aovs`]; every method but [`Method::Lt`], which has no camera subpaths.
    pub aovs: bool,
    /// The index of the render's first sample pass: pass `first_pass + i` draws the same
    /// random numbers in every render of the same scene and settings, so renders of disjoint
    /// pass ranges (on other machines) add up to one render of all of them
    /// ([`crate::partial::PartialFilm`]). 0 for a render on its own.
    pub first_pass: u32,
    /// Where the paths' random numbers come from.
    pub sampler: Sampler,
}

impl Default for RenderConfig {
    fn default() -> Self {
        RenderConfig {
            method: Method::Pt,
            width: 256,
            height: 256,
            spp: 16,
            time_budget: None,
            max_depth: 10,
            seed: 0,
            max_paths_in_flight: None,
            profile: false,
            balance_heuristic: false,
            technique_depth: 0,
            vpl: VplOptions::default(),
            merge: MergeOptions::default(),
            light_vertices: LightVertices::default(),
            aovs: false,
            first_pass: 0,
            sampler: Sampler::default(),
        }
    }
}

impl RenderConfig {
    fn validate(&self) -> Result<()> {
        if self.width == 0 || self.height == 0 {
            return Err(Error::InvalidConfig(format!(
                "image size {}x{}: width and height must be at least 1",
                self.width, self.height
            )));
        }
        if u64::from(self.width) * u64::from(self.height) > u64::from(u32::MAX / 2) {
            return Err(Error::InvalidConfig(format!(
                "image size {}x{} is too large",
                self.width, self.height
            )));
        }
        if self.max_depth == 0 {
            return Err(Error::InvalidConfig("max depth must be at least 1".into()));
        }
        if self.technique_depth > 8 {
            return Err(Error::InvalidConfig(format!(
                "technique images up to path length {}: at most 8",
                self.technique_depth
            )));
        }
        if self.technique_depth > 0 && self.method != Method::Bpt {
            return Err(Error::InvalidConfig(
                "per-technique images need the bpt method".into(),
            ));
        }
        if self.vpl.count == 0 {
            return Err(Error::InvalidConfig(
                "virtual point lights: at least 1 light subpath per pass".into(),
            ));
        }
        if let Some(c) = self.vpl.clamp
            && !(c.is_finite() && c > 0.0)
        {
            return Err(Error::InvalidConfig(format!(
                "virtual point light clamp {c}: must be a positive finite number"
            )));
        }
        if let Some(r) = self.merge.radius
            && !(r.is_finite() && r > 0.0)
        {
            return Err(Error::InvalidConfig(format!(
                "merge radius {r}: must be a positive finite number"
            )));
        }
        if !(self.merge.alpha > 0.0 && self.merge.alpha <= 1.0) {
            return Err(Error::InvalidConfig(format!(
                "merge radius exponent alpha {}: must be in (0, 1]",
                self.merge.alpha
            )));
        }
        if self.aovs && self.method == Method::Lt {
            return Err(Error::InvalidConfig(
                "AOVs need camera subpaths: light tracing has none (use pt, bpt or vpl)".into(),
            ));
        }
        if self.first_pass.checked_add(self.spp).is_none() {
            return Err(Error::InvalidConfig(format!(
                "passes {}..{}+{}: the last pass index must fit in 32 bits",
                self.first_pass, self.first_pass, self.spp
            )));
        }
        if self.spp == 0 && self.time_budget.is_none() {
            return Err(Error::InvalidConfig("spp must be at least 1".into()));
        }
        Ok(())
    }
}

/// Progress of a render, passed to the progress callback between submissions.
#[derive(Clone, Copy, Debug)]
pub struct Progress {
    /// Sample passes completed.
    pub passes_done: u32,
    /// Passes planned (`spp`), or `u32::MAX` for a time budget without a pass limit.
    pub passes_total: u32,
    /// Wall-clock time so far.
    pub elapsed: Duration,
}

/// Counts and timings of a render.
#[derive(Clone, Debug, Default)]
pub struct RenderStats {
    /// Wall-clock seconds of the whole render call.
    pub wall_s: f64,
    /// Seconds from submission to completion of the GPU work, summed over submissions; on a
    /// renderer of several devices, the wall-clock seconds of their passes (which overlap).
    pub render_s: f64,
    /// Camera paths traced.
    pub paths: u64,
    /// Extension (closest-hit) rays traced.
    pub extension_rays: u64,
    /// Shadow (any-hit) rays traced.
    pub shadow_rays: u64,
    /// Samples with a NaN/Inf component discarded before reaching the film.
    pub nan_samples_discarded: u64,
    /// Paths ended by Russian roulette.
    pub russian_roulette_kills: u64,
    /// Ray traversals (and virtual point light gathers) that the driver's loop limit cut
    /// short ([`Error::LoopLimit`]): always 0 in a render that returns its image.
    pub traversals_cut_short: u64,
    /// Virtual point lights stored, summed over passes ([`Method::Vpl`]).
    pub virtual_point_lights: u64,
    /// [`Method::Vpl`] with clamping: the energy clamping removed, as a fraction of the
    /// unclamped estimate (summed over the image and its rgb channels); 0 otherwise.
    pub vpl_clamped_energy: f64,
    /// [`Method::Vcm`] and [`Method::Ppm`]: the merge radius of the last pass rendered
    /// (scene units); `None` for the other methods.
    pub merge_radius: Option<f32>,
    /// Whether the render was cancelled by the progress callback.
    pub cancelled: bool,
    /// GPU seconds per stage (kernel name), when profiling was asked for and is available.
    pub stage_seconds: Vec<(String, f64)>,
    /// Paths in flight: the path slots one submission works on (bounded by the adapter's
    /// storage-binding limit and 2^20), summed over the devices of a renderer of several.
    pub paths_in_flight: u32,
    /// GPU bytes of the per-render path state (slots, queues, rays, hits, light vertices,
    /// shadow rays): divided by `paths_in_flight`, the memory each path in flight costs.
    pub path_state_bytes: u64,
    /// GPU bytes of the film (sums, squares, and the splat, clamp-loss and technique buffers
    /// where the method has them).
    pub film_bytes: u64,
    /// GPU bytes of the scene (BVH and shading data, textures and environment included).
    pub scene_bytes: u64,
    /// Of those, the textures' pixels.
    pub texture_bytes: u64,
    /// The light paths the method cannot sample, which its image is missing (Heckbert's
    /// notation: L light, E camera, S delta vertex, D non-delta vertex).
    pub cannot_sample: &'static str,
    /// Compute pipelines the renderer has compiled so far: those of the methods it has run
    /// (a kernel is compiled on its first use), summed over its devices.
    pub pipelines: u32,
}

/// The result of a render.
#[derive(Clone, Debug)]
pub struct RenderOutput {
    /// The image and its per-pixel variance.
    pub film: FilmImage,
    /// Counts and timings.
    pub stats: RenderStats,
}

/// A scene uploaded to a GPU with the pipelines to render it.
///
/// Cheap to clone: clones share the upload and the compiled pipelines. `Send + Sync`: renders
/// from several threads share the device's queue, one submission at a time.
#[derive(Clone)]
pub struct Renderer {
    inner: Arc<RendererInner>,
}

struct RendererInner {
    ctx: GpuContext,
    scene: SceneBuffers,
    camera: Camera,
    wavefront: wavefront::Wavefront,
    /// Built on the first resolve into a caller's buffer or texture.
    resolver: std::sync::OnceLock<Resolver>,
    /// The same scene on other devices, which render their share of each render's passes
    /// ([`Renderer::on_devices`]); none for a renderer of one device.
    helpers: Vec<Renderer>,
}

/// How a render's work is laid out on the hardware ([`Renderer::for_plan`]). Every plan runs
/// the same kernels on the same samples: a pass's samples depend on its index alone, so
/// images agree between plans to the rounding of the splats' atomics (bit for bit for pt).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum ExecutionPlan {
    /// [`Cpu`](Self::Cpu) on a CPU adapter (lavapipe), [`Wavefront`](Self::Wavefront) on a
    /// GPU.
    #[default]
    Auto,
    /// One device runs the wavefront kernels over all its path slots, pass after pass: what
    /// a GPU wants.
    Wavefront,
    /// One device per core (`std::thread::available_parallelism`), each rendering every
    /// n-th sample pass from a thread of its own, their films added. On lavapipe with
    /// `LP_NUM_THREADS=0` (set it before the first device is made; the `veach` command does)
    /// each device executes its dispatches on its own queue thread: lavapipe's thread pool
    /// hands every dispatch to its workers and waits for them, which costs more than a
    /// wavefront stage's work at the sizes a CPU renders (on 2 cores a 64×64 pt pass is 1.5×
    /// faster inline on one core than pooled on two).
    Cpu,
}

impl ExecutionPlan {
    /// The plan [`Auto`](Self::Auto) stands for on `ctx`'s adapter (other plans stay).
    pub fn resolve(self, ctx: &GpuContext) -> ExecutionPlan {
        match self {
            ExecutionPlan::Auto if ctx.adapter_info.device_type == wgpu::DeviceType::Cpu => {
                ExecutionPlan::Cpu
            }
            ExecutionPlan::Auto => ExecutionPlan::Wavefront,
            p => p,
        }
    }
}

impl std::fmt::Display for ExecutionPlan {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            ExecutionPlan::Auto => "auto",
            ExecutionPlan::Wavefront => "wavefront",
            ExecutionPlan::Cpu => "cpu",
        })
    }
}

impl std::str::FromStr for ExecutionPlan {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        match s.to_ascii_lowercase().as_str() {
            "auto" => Ok(ExecutionPlan::Auto),
            "wavefront" => Ok(ExecutionPlan::Wavefront),
            "cpu" => Ok(ExecutionPlan::Cpu),
            other => Err(Error::InvalidConfig(format!(
                "unknown execution plan {other:?}: expected auto, wavefront or cpu"
            ))),
        }
    }
}

impl Renderer {
    /// Uploads `scene` (building its BVH). The pipelines, specialised on what the scene
    /// holds, are compiled when a render first needs them: only those of the methods run.
    // On the web wgpu's handles are neither Send nor Sync (one thread): the Arc only shares.
    #[cfg_attr(target_arch = "wasm32", allow(clippy::arc_with_non_send_sync))]
    pub fn new(ctx: &GpuContext, scene: &Scene) -> Result<Self> {
        let bvh = SceneBuffers::checked_bvh(scene)?;
        Self::with_helpers(ctx, scene, bvh, Vec::new())
    }

    /// The renderer of `scene` with its BVH `bvh` on `ctx`, and `helpers` on other devices.
    #[cfg_attr(target_arch = "wasm32", allow(clippy::arc_with_non_send_sync))]
    fn with_helpers(
        ctx: &GpuContext,
        scene: &Scene,
        bvh: crate::bvh::Bvh,
        helpers: Vec<Renderer>,
    ) -> Result<Self> {
        ctx.guard(|| {
            let buffers = SceneBuffers::from_bvh(ctx, scene, bvh)?;
            let wavefront = wavefront::Wavefront::new(ctx, &buffers)?;
            Ok(Renderer {
                inner: Arc::new(RendererInner {
                    ctx: ctx.clone(),
                    scene: buffers,
                    camera: scene.camera,
                    wavefront,
                    resolver: std::sync::OnceLock::new(),
                    helpers,
                }),
            })
        })
    }

    /// Uploads `scene` to `ctx` and to each of `others` (devices alike: the same adapter and
    /// limits): every render of the renderer then runs its sample passes on all of them at
    /// once, the devices taking the next pass indices in turn (`ctx` first; pass
    /// `first_pass + k` on device `k mod n` while every round runs on all of them), each
    /// device from a thread of its own, and adds their films
    /// (exact fixed-point sums). The image is the one device's render of the same passes:
    /// bit for bit where samples reach the film through camera paths alone (pt), to the
    /// rounding of the splats' atomics otherwise. [`ProgressiveRender::run_pass`] runs one
    /// pass on each device; [`ProgressiveRender::resolve_to_buffer`] and
    /// [`resolve_to_texture`](ProgressiveRender::resolve_to_texture) need a renderer of one
    /// device. Not on the web (no threads).
    #[cfg(not(target_arch = "wasm32"))]
    pub fn on_devices(ctx: &GpuContext, others: &[GpuContext], scene: &Scene) -> Result<Self> {
        // One BVH build for every device.
        let bvh = SceneBuffers::checked_bvh(scene)?;
        let helpers = others
            .iter()
            .map(|c| Self::with_helpers(c, scene, bvh.clone(), Vec::new()))
            .collect::<Result<Vec<_>>>()?;
        Self::with_helpers(ctx, scene, bvh, helpers)
    }

    /// A renderer for `plan` on `ctx`'s adapter ([`ExecutionPlan::resolve`]): for
    /// [`ExecutionPlan::Cpu`], `ctx` and one more device on the same adapter per further core
    /// ([`on_devices`](Self::on_devices)); else [`new`](Self::new).
    #[cfg(not(target_arch = "wasm32"))]
    pub fn for_plan(ctx: &GpuContext, plan: ExecutionPlan, scene: &Scene) -> Result<Self> {
        match plan.resolve(ctx) {
            ExecutionPlan::Cpu => {
                let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
                let options = crate::gpu::ContextOptions {
                    backends: Some(wgpu::Backends::from(ctx.adapter_info.backend)),
                    adapter_name: Some(ctx.adapter_info.name.clone()),
                };
                let others = (1..cores)
                    .map(|_| GpuContext::with_options(&options))
                    .collect::<Result<Vec<_>>>()?;
                Self::on_devices(ctx, &others, scene)
            }
            _ => Self::new(ctx, scene),
        }
    }

    /// The devices a render runs on (1, or 1 + the others of [`on_devices`](Self::on_devices)).
    pub fn devices(&self) -> usize {
        1 + self.inner.helpers.len()
    }

    fn resolver(&self) -> Result<&Resolver> {
        let slot = &self.inner.resolver;
        if let Some(r) = slot.get() {
            return Ok(r);
        }
        let _ = slot.set(Resolver::new(&self.inner.ctx)?);
        Ok(slot.get().expect("the resolver was just set"))
    }

    /// The GPU context.
    pub fn context(&self) -> &GpuContext {
        &self.inner.ctx
    }

    /// The uploaded scene.
    pub fn scene_buffers(&self) -> &SceneBuffers {
        &self.inner.scene
    }

    /// The scene's camera (renders start from it; [`ProgressiveRender::set_camera`] moves a
    /// render's own).
    pub fn camera(&self) -> &Camera {
        &self.inner.camera
    }

    /// A hash of what a render from `camera` renders: the uploaded scene
    /// ([`SceneBuffers::content_hash`]) and the camera.
    pub fn scene_hash(&self, camera: &Camera) -> u64 {
        let mut words: Vec<u32> = camera
            .world_from_camera
            .to_cols_array()
            .map(f32::to_bits)
            .to_vec();
        words.push(camera.yfov.to_bits());
        crate::gpu::scene_buffers::fnv1a(
            self.inner.scene.content_hash,
            bytemuck::cast_slice(&words),
        )
    }

    /// Uploads `scene` like [`new`](Self::new), and waits for the upload's error scopes
    /// without blocking: on the web, where [`new`](Self::new)'s errors reach only a later
    /// call, this reports them itself.
    pub async fn new_async(ctx: &GpuContext, scene: &Scene) -> Result<Self> {
        ctx.guard_async(async { Self::new(ctx, scene) }).await
    }

    /// Renders without progress reporting.
    #[cfg(not(target_arch = "wasm32"))]
    pub fn render(&self, config: &RenderConfig) -> Result<RenderOutput> {
        self.render_with_progress(config, &mut |_| true)
    }

    /// Renders, calling `progress` after each sample pass; returning `false` from it cancels
    /// the render, which then returns what it has (with `stats.cancelled` set).
    #[cfg(not(target_arch = "wasm32"))]
    pub fn render_with_progress(
        &self,
        config: &RenderConfig,
        progress: &mut dyn FnMut(&Progress) -> bool,
    ) -> Result<RenderOutput> {
        pollster::block_on(self.render_async(config, progress))
    }

    /// [`render_with_progress`](Self::render_with_progress) without blocking: each pass is
    /// awaited ([`ProgressiveRender::run_pass_async`]).
    pub async fn render_async(
        &self,
        config: &RenderConfig,
        progress: &mut dyn FnMut(&Progress) -> bool,
    ) -> Result<RenderOutput> {
        let mut render = self.progressive(config)?;
        let passes_total = if config.time_budget.is_some() && config.spp == 0 {
            u32::MAX
        } else {
            config.spp
        };
        let mut cancelled = false;
        'passes: while render.passes() < passes_total {
            let before = render.passes();
            render
                .run_passes_async(passes_total - render.passes())
                .await?;
            // One call per pass, a round of several devices' passes included.
            for passes_done in before + 1..=render.passes() {
                let p = Progress {
                    passes_done,
                    passes_total,
                    elapsed: render.elapsed(),
                };
                if !progress(&p) {
                    cancelled = true;
                    break 'passes;
                }
            }
            if config.time_budget.is_some_and(|b| render.elapsed() >= b) {
                break;
            }
        }
        let mut out = render.read_async().await?;
        out.stats.cancelled = cancelled;
        Ok(out)
    }

    /// Starts a progressive render of `config` from the scene's camera: run sample passes
    /// one at a time with [`ProgressiveRender::run_pass`] and read the image whenever you
    /// like (`spp` and `time_budget` are not used: the caller decides when to stop). The
    /// render holds a clone of this renderer, so it can live on its own (in an
    /// application's state, on another thread).
    pub fn progressive(&self, config: &RenderConfig) -> Result<ProgressiveRender> {
        config.validate()?;
        let camera = self.inner.camera;
        let first = Lane::new(self, config, &camera, None)?;
        let in_flight = Some(first.state.paths_in_flight());
        let mut lanes = vec![first];
        for h in &self.inner.helpers {
            lanes.push(Lane::new(h, config, &camera, in_flight)?);
        }
        Ok(ProgressiveRender {
            config: config.clone(),
            camera,
            lanes,
            passes: 0,
            devices_s: 0.0,
            start: Instant::now(),
            cancel: None,
        })
    }
}

/// One device's share of a render: its renderer, film and path state.
struct Lane {
    renderer: Renderer,
    film: Film,
    state: wavefront::RenderState,
}

impl Lane {
    /// The lane of `config` on `renderer`'s device. `in_flight`: the path slots of the
    /// render's first device, which the others must take, as the light vertex cache and
    /// merging share light vertices within a sub-pass (so that the samples are the same; an
    /// error where a device holds fewer).
    fn new(
        renderer: &Renderer,
        config: &RenderConfig,
        camera: &Camera,
        in_flight: Option<u32>,
    ) -> Result<Lane> {
        let r = &renderer.inner;
        r.ctx.guard(|| {
            let film = Self::film(r, config)?;
            let state = Self::begin(r, &film, config, camera, in_flight)?;
            Ok(Lane {
                renderer: renderer.clone(),
                film,
                state,
            })
        })
    }

    /// What [`set_config`](ProgressiveRender::set_config) puts in place of this lane's film
    /// (`None`: this one fits, to be cleared) and path state, made without changing the lane.
    fn remake(
        &self,
        config: &RenderConfig,
        camera: &Camera,
        in_flight: Option<u32>,
    ) -> Result<(Option<Film>, wavefront::RenderState)> {
        let r = &self.renderer.inner;
        r.ctx.guard(|| {
            let plan = wavefront::plan_of(config);
            let (w, h) = (config.width, config.height);
            let (splats, loss) = (plan.splats, plan.clamp_loss);
            let film = if self
                .film
                .fits(w, h, config.technique_depth, splats, loss, config.aovs)
            {
                None
            } else {
                Some(Self::film(r, config)?)
            };
            let on = film.as_ref().unwrap_or(&self.film);
            let state = Self::begin(r, on, config, camera, in_flight)?;
            Ok((film, state))
        })
    }

    /// A film for `config` on `r`'s device, with the buffers its method's plan needs.
    fn film(r: &RendererInner, config: &RenderConfig) -> Result<Film> {
        let plan = wavefront::plan_of(config);
        Film::new(
            &r.ctx,
            config.width,
            config.height,
            config.technique_depth,
            plan.splats,
            plan.clamp_loss,
            config.aovs,
        )
    }

    /// The path state of `config` on `film`, with `in_flight` path slots where given.
    fn begin(
        r: &RendererInner,
        film: &Film,
        config: &RenderConfig,
        camera: &Camera,
        in_flight: Option<u32>,
    ) -> Result<wavefront::RenderState> {
        let config = &RenderConfig {
            max_paths_in_flight: in_flight.or(config.max_paths_in_flight),
            ..config.clone()
        };
        let plan = wavefront::plan_of(config);
        let state = r
            .wavefront
            .begin(&r.ctx, &r.scene, film, camera, config, plan)?;
        match in_flight {
            Some(n) if state.paths_in_flight() != n => Err(Error::InvalidConfig(format!(
                "{} holds {} paths in flight where the render's first device holds {n}: the devices of a render must be alike",
                r.ctx.adapter_info.name,
                state.paths_in_flight()
            ))),
            _ => Ok(state),
        }
    }

    /// Renders pass `pass` of `config` (awaiting its submissions).
    async fn pass(
        &mut self,
        config: &RenderConfig,
        pass: u32,
        cancel: Option<&CancelToken>,
    ) -> Result<bool> {
        let r = self.renderer.inner.clone();
        r.ctx
            .guard_async(r.wavefront.pass(
                &r.ctx,
                &r.scene,
                &mut self.film,
                config,
                &mut self.state,
                pass,
                cancel,
            ))
            .await
    }

    /// The film and counters back to zero.
    fn clear(&mut self) -> Result<()> {
        let ctx = &self.renderer.inner.ctx;
        ctx.guard(|| {
            self.film.clear(ctx);
            self.state.restart(ctx);
            Ok(())
        })
    }
}

impl RenderStats {
    /// Adds another device's statistics of the same render: counts and memory add up
    /// (`render_s`, the devices having run at once, is the caller's).
    fn absorb(&mut self, o: &RenderStats) {
        self.paths += o.paths;
        self.extension_rays += o.extension_rays;
        self.shadow_rays += o.shadow_rays;
        self.nan_samples_discarded += o.nan_samples_discarded;
        self.russian_roulette_kills += o.russian_roulette_kills;
        self.traversals_cut_short += o.traversals_cut_short;
        self.virtual_point_lights += o.virtual_point_lights;
        for (stage, t) in &o.stage_seconds {
            match self.stage_seconds.iter_mut().find(|(s, _)| s == stage) {
                Some((_, mine)) => *mine += t,
                None => self.stage_seconds.push((stage.clone(), *t)),
            }
        }
        self.paths_in_flight += o.paths_in_flight;
        self.path_state_bytes += o.path_state_bytes;
        self.pipelines += o.pipelines;
    }
}

/// A render in progress (from [`Renderer::progressive`]): each [`run_pass`](Self::run_pass)
/// adds one sample per pixel (one per device of a renderer of several);
/// [`read`](Self::read) returns the image so far. It owns what it
/// needs (a clone of its [`Renderer`]), and can be steered: [`set_camera`](Self::set_camera),
/// [`set_method`](Self::set_method), [`resize`](Self::resize) and
/// [`set_config`](Self::set_config) restart the accumulation without uploading the scene
/// again; [`cancel_token`](Self::cancel_token) stops a pass in progress from another thread.
/// `Send`: it can be moved to a render thread.
pub struct ProgressiveRender {
    config: RenderConfig,
    camera: Camera,
    /// Each device's film and path state, the renderer's own device first.
    lanes: Vec<Lane>,
    /// Sample passes rendered, on all devices together.
    passes: u32,
    /// Wall-clock seconds in passes, with several devices (their passes overlap).
    devices_s: f64,
    start: Instant,
    cancel: Option<wavefront::CancelToken>,
}

impl ProgressiveRender {
    /// Sample passes rendered so far.
    pub fn passes(&self) -> u32 {
        self.passes
    }

    /// Wall-clock time since the render started (or last restarted).
    pub fn elapsed(&self) -> Duration {
        self.start.elapsed()
    }

    /// The configuration being rendered.
    pub fn config(&self) -> &RenderConfig {
        &self.config
    }

    /// The camera being rendered from.
    pub fn camera(&self) -> &Camera {
        &self.camera
    }

    /// A token that stops the pass in progress when cancelled, from any thread: the render
    /// sees it between submissions, each at most one bounce of a batch of paths (so within
    /// the time of two bounces' work; a render with profiling on sees it between batches).
    /// [`run_pass`](Self::run_pass) then returns `Ok(false)`, with the accumulation
    /// restarted (a pass cut short leaves the film inconsistent). A cancellation is used up
    /// by the pass it stops.
    pub fn cancel_token(&mut self) -> CancelToken {
        self.cancel.get_or_insert_with(CancelToken::default).clone()
    }

    /// Renders one more sample pass over the whole image (split into bounded submissions),
    /// one on each device of a renderer of several ([`Renderer::on_devices`]): `Ok(true)`
    /// when it completed, `Ok(false)` when [`cancel_token`](Self::cancel_token) stopped it
    /// (the accumulation is then restarted: zero passes).
    #[cfg(not(target_arch = "wasm32"))]
    pub fn run_pass(&mut self) -> Result<bool> {
        pollster::block_on(self.run_pass_async())
    }

    /// [`run_pass`](Self::run_pass) without blocking: the pass's submissions are awaited
    /// ([`GpuContext::wait_async`]), which is how a pass runs on the web. With several
    /// devices (native only) it blocks while their threads render.
    pub async fn run_pass_async(&mut self) -> Result<bool> {
        self.run_passes_async(u32::MAX).await
    }

    /// Like [`run_pass`](Self::run_pass), on at most `most` of the devices (at least one):
    /// `min(most, devices)` more passes.
    #[cfg(not(target_arch = "wasm32"))]
    pub fn run_passes(&mut self, most: u32) -> Result<bool> {
        pollster::block_on(self.run_passes_async(most))
    }

    /// [`run_passes`](Self::run_passes) without blocking.
    #[cfg_attr(target_arch = "wasm32", allow(unused_variables))]
    pub async fn run_passes_async(&mut self, most: u32) -> Result<bool> {
        #[cfg(not(target_arch = "wasm32"))]
        if self.lanes.len() > 1 && most > 1 {
            let count = (most as usize).min(self.lanes.len());
            return self.run_on_devices(count);
        }
        let t = Instant::now();
        let done = self.lanes[0]
            .pass(&self.config, self.passes, self.cancel.as_ref())
            .await?;
        if self.lanes.len() > 1 {
            self.devices_s += t.elapsed().as_secs_f64();
        }
        self.passed(done, 1)
    }

    /// Passes `passes ..` on the first `count` devices at once, each from its own thread
    /// (the first from this one).
    #[cfg(not(target_arch = "wasm32"))]
    fn run_on_devices(&mut self, count: usize) -> Result<bool> {
        let base = self.passes;
        let t = Instant::now();
        let (config, cancel) = (&self.config, self.cancel.as_ref());
        let (first, others) = self.lanes.split_first_mut().expect("a render has a device");
        let results: Vec<Result<bool>> = std::thread::scope(|s| {
            let threads: Vec<_> = others
                .iter_mut()
                .take(count - 1)
                .zip(base + 1..)
                .map(|(lane, pass)| {
                    s.spawn(move || pollster::block_on(lane.pass(config, pass, cancel)))
                })
                .collect();
            let mut results = vec![pollster::block_on(first.pass(config, base, cancel))];
            results.extend(threads.into_iter().map(|t| {
                t.join()
                    .unwrap_or_else(|_| Err(Error::Gpu("a device's render thread panicked".into())))
            }));
            results
        });
        self.devices_s += t.elapsed().as_secs_f64();
        let mut done = true;
        let mut error = None;
        for r in results {
            match r {
                Ok(d) => done &= d,
                Err(e) => {
                    error.get_or_insert(e);
                }
            }
        }
        if let Some(e) = error {
            // The other devices may have added their pass: start again, so that the films
            // and the count of passes agree.
            let _ = self.passed(false, 0);
            return Err(e);
        }
        self.passed(done, count as u32)
    }

    /// Counts `count` passes that completed, or takes the cancellation that stopped one and
    /// restarts.
    fn passed(&mut self, done: bool, count: u32) -> Result<bool> {
        if done {
            self.passes += count;
        } else {
            if let Some(c) = &self.cancel {
                c.take();
            }
            self.restart()?;
        }
        Ok(done)
    }

    /// Discards every pass rendered: the film and the statistics start again from zero.
    pub fn restart(&mut self) -> Result<()> {
        for lane in &mut self.lanes {
            lane.clear()?;
        }
        self.passes = 0;
        self.devices_s = 0.0;
        self.start = Instant::now();
        Ok(())
    }

    /// Renders from `camera` from now on, restarting the accumulation; nothing is uploaded
    /// or allocated again.
    pub fn set_camera(&mut self, camera: Camera) -> Result<()> {
        self.camera = camera;
        for lane in &mut self.lanes {
            lane.state.set_camera(&camera);
        }
        self.restart()
    }

    /// Renders `config` from now on (its `spp` and `time_budget` unused), restarting the
    /// accumulation. The scene is not uploaded again and compiled pipelines are kept; each
    /// device's film is reused where it fits (same size and outputs), the path state is
    /// allocated again for the new plan. On an error the render is left as it was.
    pub fn set_config(&mut self, config: RenderConfig) -> Result<()> {
        config.validate()?;
        // Everything is made before anything is replaced.
        let mut made = Vec::with_capacity(self.lanes.len());
        for lane in &self.lanes {
            let in_flight = made
                .first()
                .map(|(_, s): &(_, wavefront::RenderState)| s.paths_in_flight());
            made.push(lane.remake(&config, &self.camera, in_flight)?);
        }
        for (lane, (film, state)) in self.lanes.iter_mut().zip(made) {
            match film {
                Some(f) => lane.film = f,
                None => lane.clear()?,
            }
            lane.state = state;
        }
        self.config = config;
        self.passes = 0;
        self.devices_s = 0.0;
        self.start = Instant::now();
        Ok(())
    }

    /// Renders with `method` from now on ([`set_config`](Self::set_config)).
    pub fn set_method(&mut self, method: Method) -> Result<()> {
        self.set_config(RenderConfig {
            method,
            ..self.config.clone()
        })
    }

    /// Renders a `width` × `height` image from now on ([`set_config`](Self::set_config)).
    pub fn resize(&mut self, width: u32, height: u32) -> Result<()> {
        self.set_config(RenderConfig {
            width,
            height,
            ..self.config.clone()
        })
    }

    /// The film's sums so far (for a [`crate::partial::PartialFilm`]; rendering can go on
    /// after).
    #[cfg(not(target_arch = "wasm32"))]
    pub fn read_sums(&self) -> Result<crate::film::FilmSums> {
        pollster::block_on(self.read_sums_async())
    }

    /// [`read_sums`](Self::read_sums) without blocking.
    pub async fn read_sums_async(&self) -> Result<crate::film::FilmSums> {
        let mut sums: Option<crate::film::FilmSums> = None;
        for lane in &self.lanes {
            let ctx = &lane.renderer.inner.ctx;
            let s = ctx.guard_async(lane.film.read_sums_async(ctx)).await?;
            match &mut sums {
                Some(all) => all.add(&s)?,
                None => sums = Some(s),
            }
        }
        Ok(sums.expect("a render has a device"))
    }

    /// The sums so far as a partial film of passes `config.first_pass ..`, with this render's
    /// merge key ([`crate::partial::render_key`]).
    #[cfg(not(target_arch = "wasm32"))]
    pub fn partial_film(&self) -> Result<crate::partial::PartialFilm> {
        let key = crate::partial::render_key(
            self.lanes[0].renderer.scene_hash(&self.camera),
            &self.config,
            self.lanes[0].state.paths_in_flight(),
        );
        crate::partial::PartialFilm::new(key, self.config.first_pass, self.read_sums()?)
    }

    /// The image and statistics so far (reads the film back; rendering can go on after).
    #[cfg(not(target_arch = "wasm32"))]
    pub fn read(&self) -> Result<RenderOutput> {
        pollster::block_on(self.read_async())
    }

    /// [`read`](Self::read) without blocking.
    pub async fn read_async(&self) -> Result<RenderOutput> {
        let film = self.read_sums_async().await?.image();
        let mut stats = RenderStats::default();
        for (i, lane) in self.lanes.iter().enumerate() {
            let r = &lane.renderer.inner;
            let s = r
                .ctx
                .guard_async(r.wavefront.stats(&r.ctx, &lane.state))
                .await?;
            if i == 0 {
                stats = s;
            } else {
                stats.absorb(&s);
            }
            stats.film_bytes += lane.film.bytes();
            stats.scene_bytes += r.scene.bytes;
            stats.texture_bytes += r.scene.texture_bytes;
        }
        if self.lanes.len() > 1 {
            // The devices rendered at once: the time is the passes' wall clock.
            stats.render_s = self.devices_s;
        }
        if stats.merge_radius.is_some() && self.passes > 0 {
            // The radius of the render's last pass, whichever device ran it.
            stats.merge_radius = Some(self.config.merge.radius_of_pass(
                self.lanes[0].state.merge_r0(),
                self.config.first_pass + self.passes - 1,
            ));
        }
        if stats.traversals_cut_short > 0 {
            return Err(Error::LoopLimit {
                loops: stats.traversals_cut_short,
            });
        }
        let (mut kept, mut lost) = (0.0f64, 0.0f64);
        for (m, l) in film.mean.pixels.iter().zip(&film.clamp_loss.pixels) {
            for c in 0..3 {
                kept += f64::from(m[c]);
                lost += f64::from(l[c]);
            }
        }
        if lost > 0.0 {
            stats.vpl_clamped_energy = lost / (kept + lost);
        }
        stats.wall_s = self.start.elapsed().as_secs_f64();
        Ok(RenderOutput { film, stats })
    }

    /// Writes the image so far into `buffer` on the GPU, without a CPU round trip: `width ×
    /// height` `vec4<f32>` (linear rgb, a = 1), row-major from the top-left. The buffer needs
    /// `wgpu::BufferUsages::STORAGE` and 16 bytes per pixel, and must belong to this
    /// renderer's device: otherwise [`Error::IncompatibleResource`] says which. The work is
    /// submitted, not waited for: later submissions on the queue see the result.
    pub fn resolve_to_buffer(&self, buffer: &wgpu::Buffer) -> Result<()> {
        let lane = self.one_device("resolve_to_buffer")?;
        let r = &lane.renderer;
        r.inner
            .ctx
            .guard(|| r.resolver()?.to_buffer(&r.inner.ctx, &lane.film, buffer))
            .map_err(|e| e.into_resource_error("the output buffer"))
    }

    /// Writes the image so far (linear rgb, a = 1) into a 2D `Rgba32Float` or `Rgba16Float`
    /// texture of the image's size with `wgpu::TextureUsages::STORAGE_BINDING`, of this
    /// renderer's device, on the GPU, for display (else [`Error::IncompatibleResource`]).
    /// Submitted, not waited for.
    pub fn resolve_to_texture(&self, texture: &wgpu::Texture) -> Result<()> {
        let lane = self.one_device("resolve_to_texture")?;
        let r = &lane.renderer;
        r.inner
            .ctx
            .guard(|| r.resolver()?.to_texture(&r.inner.ctx, &lane.film, texture))
            .map_err(|e| e.into_resource_error("the output texture"))
    }

    /// The one device's lane, or an error for `what` (a GPU-side resolve) on a render of
    /// several devices, whose film is spread over them.
    fn one_device(&self, what: &str) -> Result<&Lane> {
        match &self.lanes[..] {
            [lane] => Ok(lane),
            lanes => Err(Error::InvalidConfig(format!(
                "{what} needs a renderer of one device; this one renders on {} (Renderer::on_devices): read() the image instead",
                lanes.len()
            ))),
        }
    }

    /// Ends the render and returns its result.
    #[cfg(not(target_arch = "wasm32"))]
    pub fn finish(self) -> Result<RenderOutput> {
        self.read()
    }
}
