//! The wavefront scheduler: records and submits a method's [`Plan`] over the path-state
//! buffers. It compiles only the kernels of the plans it is asked to run (on first use, then
//! kept), allocates only the buffers a plan needs, and makes no decision of its own about
//! what a method runs: that is the plan's (`pt.rs`, `lt.rs`, `bpt.rs`, `vpl.rs`).
//!
//! A sub-pass is one submission over a batch of path slots: the frame uniform is written,
//! the phase's steps are recorded in order (each stage its own compute pass, timestamped when
//! profiling), and the submission is waited for. Between `Bounces` the current extension
//! queue's half of the queue binding is copied into the frame (`queue_parity`), so the queue
//! appended to in one bounce is read in the next; light and camera subpaths of the same slot
//! pair up for bidirectional connections.

use super::plan::{KERNELS, Kernel, LightStore, PIPELINE_OPTIONS, Phase, Plan, Step};
use super::{Method, RenderConfig, RenderStats, Sampler};
use crate::error::Result;
use crate::film::Film;
use crate::gpu::layout::{
    GpuCounters, GpuFrame, GpuLightVertex, GpuPathMis, GpuPathSlot, GpuShadowRay,
};
use crate::gpu::profile::Profiler;
use crate::gpu::{
    GpuContext, SceneBuffers, SceneFeatures, Variant, assemble_kernel, grid_2d, kernel_pipeline_of,
    storage_entry, uniform_entry,
};
use crate::scene::Camera;
use std::sync::OnceLock;
use web_time::Instant;

/// Invocations per workgroup of the path kernels (`WORKGROUP` in the generated WGSL constants).
pub(crate) const WORKGROUP: u32 = 64;

/// Bindings of the path-state group (group 1); binding 8 is unused (the dispatch arguments
/// live in group 2). Each kernel's layout of the group holds only the bindings its entry
/// point uses (naga's analysis), so a kernel needs as many storage buffers per stage as it
/// uses, not as the group has.
const PATH_BINDINGS: [u32; 16] = [0, 1, 4, 6, 7, 9, 10, 11, 12, 13, 15, 16, 17, 18, 19, 20];

/// Counter indices (`COUNT_*` in the generated WGSL constants): [`GpuCounters`]' fields.
pub(crate) const COUNT_CUR: u64 = 0;
/// The next extension queue's length.
pub(crate) const COUNT_NEXT: u64 = 1;
/// The shadow queue's length.
pub(crate) const COUNT_SHADOW: u64 = 2;
/// Extension rays traced.
pub(crate) const COUNT_EXT_RAYS: u64 = 3;
/// Shadow rays traced.
pub(crate) const COUNT_SHADOW_RAYS: u64 = 4;
/// NaN/Inf samples discarded.
pub(crate) const COUNT_NAN: u64 = 5;
/// Paths ended by Russian roulette.
pub(crate) const COUNT_RR: u64 = 6;
/// Light vertices stored in a count (the light vertex cache, the virtual point lights).
pub(crate) const COUNT_VPLS: u64 = 7;
/// The first virtual point light of the gather's chunk.
pub(crate) const COUNT_GATHER: u64 = 8;
/// Traversals that the driver's loop limit cut short (cut_short.wgsl adds to it).
pub(crate) const COUNT_CUT_SHORT: u64 = 9;

/// Offsets in bytes of the indirect dispatch arguments (`ARGS_*`): extension and shading,
/// then shadow rays.
pub(crate) const ARGS_EXTEND: u64 = 0;
/// The shadow stage's indirect arguments.
pub(crate) const ARGS_SHADOW: u64 = 12;

/// Virtual point light connections (shadow rays) per submission at most: bounds the time of
/// one gather dispatch (about 1-2 s on lavapipe, milliseconds on a discrete GPU).
const VPL_CONNECTIONS_PER_SUBMISSION: u64 = 1 << 22;

/// Virtual point lights per `vpl_gather` dispatch (`VPL_CHUNK` in the generated WGSL
/// constants). lavapipe ends every loop of an invocation once all its loops together have run
/// 65535 iterations (LP_MAX_TGSI_LOOP_ITERATIONS, one budget per shader): a gather over
/// thousands of lights with a traversal loop for each would stop early and silently darken
/// the image. A chunk of 128 connections keeps within the budget for traversals of up to 500
/// iterations.
pub(crate) const VPL_CHUNK: u32 = 128;

/// Every constant the WGSL shares with the host, written into the kernels' `constants`
/// module ([`crate::shader`]): one definition, here and in [`super::plan`].
pub(crate) fn shared_constants() -> Vec<(&'static str, u32)> {
    use super::plan::technique as t;
    vec![
        ("WORKGROUP", WORKGROUP),
        ("COUNT_CUR", COUNT_CUR as u32),
        ("COUNT_NEXT", COUNT_NEXT as u32),
        ("COUNT_SHADOW", COUNT_SHADOW as u32),
        ("COUNT_EXT_RAYS", COUNT_EXT_RAYS as u32),
        ("COUNT_SHADOW_RAYS", COUNT_SHADOW_RAYS as u32),
        ("COUNT_NAN", COUNT_NAN as u32),
        ("COUNT_RR", COUNT_RR as u32),
        ("COUNT_VPLS", COUNT_VPLS as u32),
        ("COUNT_GATHER", COUNT_GATHER as u32),
        ("COUNT_CUT_SHORT", COUNT_CUT_SHORT as u32),
        ("COUNTERS", GpuCounters::COUNT as u32),
        ("ARGS_EXTEND", (ARGS_EXTEND / 4) as u32),
        ("ARGS_SHADOW", (ARGS_SHADOW / 4) as u32),
        ("VPL_CHUNK", VPL_CHUNK),
        ("TECHNIQUE_EMISSION", t::EMISSION),
        ("TECHNIQUE_NEE", t::NEE),
        ("TECHNIQUE_CAMERA", t::CAMERA),
        ("TECHNIQUE_CONNECT", t::CONNECT),
        ("TECHNIQUE_NO_MIS", t::NO_MIS),
        ("TECHNIQUE_BALANCE", t::BALANCE),
        ("TECHNIQUE_LIGHT_CAMERA", t::LIGHT_CAMERA),
        ("TECHNIQUE_CAMERA_AFTER_DELTA", t::CAMERA_AFTER_DELTA),
        ("TECHNIQUE_MERGE", t::MERGE),
        ("LIGHT_STORE_NONE", LightStore::None as u32),
        ("LIGHT_STORE_PER_PATH", LightStore::PerPath as u32),
        ("LIGHT_STORE_CACHE", LightStore::Cache as u32),
        ("LIGHT_STORE_SHARED", LightStore::Shared as u32),
        ("FILM_SUM_WORDS", crate::film::SUM_WORDS),
        ("FILM_SQ_WORDS", crate::film::SQ_WORDS),
        ("FILM_AOV_WORDS", crate::film::AOV_WORDS),
        ("AOV_ALBEDO", crate::film::aov::ALBEDO),
        ("AOV_NORMAL", crate::film::aov::NORMAL),
        ("AOV_DEPTH", crate::film::aov::DEPTH),
    ]
}

/// The plan of `config`'s method.
pub(crate) fn plan_of(config: &RenderConfig) -> Plan {
    let plan = match config.method {
        Method::Pt => super::pt::plan(config),
        Method::Lt => super::lt::plan(config),
        Method::Bpt => super::bpt::plan(config),
        Method::Vpl => super::vpl::plan(config),
        Method::Vcm => super::vcm::plan(config),
        Method::Ppm => super::ppm::plan(config),
    };
    let splats = plan.splats;
    plan.with_splats(splats)
}

pub(crate) struct Wavefront {
    args_layout: wgpu::BindGroupLayout,
    features: SceneFeatures,
    stack_size: (&'static str, u32),
    splat_module: &'static str,
    /// Compiled on first use, one slot per [`KERNELS`] entry and combination of the options
    /// it takes as pipeline constants ([`Specialisation::slot`]).
    pipelines: [OnceLock<KernelPipeline>; (1 << Specialisation::OPTIONS) * KERNELS.len()],
}

/// The render options that kernels take as pipeline constants, so that each is compiled with
/// only the code a render uses: the sampler (`SOBOL`, for the kernels that draw random
/// numbers) and whether the film has AOVs (`AOVS`) and per-technique images
/// (`TECHNIQUE_IMAGES`), for the kernels that write them.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct Specialisation {
    sobol: bool,
    aovs: bool,
    technique_images: bool,
}

impl Specialisation {
    /// How many options there are ([`PIPELINE_OPTIONS`]).
    const OPTIONS: usize = PIPELINE_OPTIONS.len();

    fn of(config: &RenderConfig, film: &Film) -> Self {
        Specialisation {
            sobol: config.sampler == Sampler::Sobol,
            aovs: film.aovs,
            technique_images: film.technique_depth > 0,
        }
    }

    /// Every option ([`PIPELINE_OPTIONS`]): its pipeline constant, whether `kernel` takes it,
    /// and its value.
    fn options(self, kernel: Kernel) -> [(&'static str, bool, bool); Self::OPTIONS] {
        let values = [self.sobol, self.aovs, self.technique_images];
        std::array::from_fn(|i| {
            let (name, takes) = PIPELINE_OPTIONS[i];
            (name, takes(kernel), values[i])
        })
    }

    /// The options `kernel` takes, each with its value.
    fn constants(self, kernel: Kernel) -> Vec<(&'static str, f64)> {
        self.options(kernel)
            .into_iter()
            .filter(|&(_, taken, _)| taken)
            .map(|(name, _, on)| (name, if on { 1.0 } else { 0.0 }))
            .collect()
    }

    /// `kernel`'s pipeline slot: its index in [`KERNELS`], and one bit per option it takes
    /// that is on, so that a kernel is compiled once per combination of its own options.
    fn slot(self, kernel: Kernel) -> usize {
        let bits = self
            .options(kernel)
            .into_iter()
            .enumerate()
            .filter(|&(_, (_, taken, on))| taken && on)
            .fold(0, |bits, (i, _)| bits | 1 << i);
        kernel.index() + bits * KERNELS.len()
    }
}

/// A compiled kernel with the layout of its path-state group.
struct KernelPipeline {
    pipeline: wgpu::ComputePipeline,
    /// Group 1 with only the bindings the kernel uses.
    layout: wgpu::BindGroupLayout,
    /// Those bindings.
    bindings: Vec<u32>,
}

/// Per-render GPU state: path slots, queues, counters.
struct PathBuffers {
    memory: crate::gpu::MemoryReservation,
    frame: wgpu::Buffer,
    /// The words 0 and 1, copied into the frame's `queue_parity` between bounces.
    parity: wgpu::Buffer,
    counters: wgpu::Buffer,
    dispatch_args: wgpu::Buffer,
    args_group: wgpu::BindGroup,
    /// Vertex merging's grid (binding 19; a placeholder without merging) and its bucket
    /// count (0 without merging).
    grid: wgpu::Buffer,
    grid_cells: u32,
    /// Per kernel of the plan ([`Kernel::index`]), its path-state group.
    groups: Vec<Option<wgpu::BindGroup>>,
    /// The options the render's kernels are compiled for.
    spec: Specialisation,
}

impl PathBuffers {
    /// Kernel `k`'s path-state group.
    fn group(&self, k: Kernel) -> &wgpu::BindGroup {
        match &self.groups[k.index()] {
            Some(g) => g,
            // Every kernel a plan records has its groups (Wavefront::buffers).
            None => unreachable!("no bind group for {k:?}"),
        }
    }
}

/// The state of one render between sample passes.
pub(crate) struct RenderState {
    plan: Plan,
    bufs: PathBuffers,
    in_flight: u32,
    world_from_camera: glam::Mat4,
    tan_half_fov: f32,
    /// Vertex merging's first-pass radius (0 without merging).
    merge_r0: f32,
    profiler: Option<Profiler>,
    stats: RenderStats,
}

impl RenderState {
    /// The path slots one submission works on.
    #[cfg_attr(target_arch = "wasm32", allow(dead_code))]
    pub(crate) fn paths_in_flight(&self) -> u32 {
        self.in_flight
    }

    /// Vertex merging's first-pass radius (0 without merging).
    pub(crate) fn merge_r0(&self) -> f32 {
        self.merge_r0
    }

    /// Renders from `camera` from the next pass on.
    pub(crate) fn set_camera(&mut self, camera: &Camera) {
        self.world_from_camera = camera.world_from_camera;
        self.tan_half_fov = (camera.yfov * 0.5).tan();
    }

    /// Zeroes the counters and statistics (the render starts again).
    pub(crate) fn restart(&mut self, ctx: &GpuContext) {
        ctx.queue.write_buffer(
            &self.bufs.counters,
            0,
            bytemuck::bytes_of(&GpuCounters::default()),
        );
        self.stats = RenderStats::default();
        if let Some(p) = self.profiler.as_mut() {
            p.totals.clear();
        }
    }
}

/// A flag that stops a pass in progress ([`crate::ProgressiveRender::cancel_token`]): set
/// from any thread, seen between the pass's submissions.
#[derive(Clone, Debug, Default)]
pub struct CancelToken(std::sync::Arc<std::sync::atomic::AtomicBool>);

impl CancelToken {
    /// Asks the pass in progress (or the next one) to stop.
    pub fn cancel(&self) {
        self.0.store(true, std::sync::atomic::Ordering::Release);
    }

    /// Whether a cancellation is pending.
    pub fn is_cancelled(&self) -> bool {
        self.0.load(std::sync::atomic::Ordering::Acquire)
    }

    /// Takes a pending cancellation (clears it), returning whether there was one.
    pub(crate) fn take(&self) -> bool {
        self.0.swap(false, std::sync::atomic::Ordering::AcqRel)
    }
}

impl Wavefront {
    pub(crate) fn new(ctx: &GpuContext, scene: &SceneBuffers) -> Result<Self> {
        let args_layout = ctx
            .device
            .create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
                label: Some("dispatch args"),
                entries: &[storage_entry(0, false)],
            });
        // Splats use f32 atomics where the adapter has them, else a compare-exchange loop.
        let splat_module = if ctx.features.contains(wgpu::Features::SHADER_FLOAT32_ATOMIC) {
            "splat_f32"
        } else {
            "splat_cas"
        };
        log::info!("splat film: {splat_module}");
        Ok(Wavefront {
            args_layout,
            features: scene.features,
            stack_size: crate::gpu::stack_size(scene),
            splat_module,
            pipelines: std::array::from_fn(|_| OnceLock::new()),
        })
    }

    /// The pipeline of `kernel` with the options `spec`, compiled now if this is its first
    /// use.
    fn pipeline(
        &self,
        ctx: &GpuContext,
        scene: &SceneBuffers,
        kernel: Kernel,
        spec: Specialisation,
    ) -> Result<&KernelPipeline> {
        let slot = &self.pipelines[spec.slot(kernel)];
        if let Some(p) = slot.get() {
            return Ok(p);
        }
        let aliases = [("splat", self.splat_module)];
        let without = self.features.absent();
        let variant = Variant {
            aliases: &aliases,
            sizes: &[self.stack_size],
            without: &without,
        };
        let mut constants = kernel.role_constants().to_vec();
        constants.extend(spec.constants(kernel));
        let assembled = assemble_kernel(ctx, kernel.source(), variant)?;
        let bindings = assembled.group(1);
        if let Some(b) = bindings.iter().find(|b| !PATH_BINDINGS.contains(b)) {
            return Err(crate::Error::Shader {
                name: kernel.source().into(),
                message: format!("binding {b} of group 1 is not a path-state binding"),
            });
        }
        let entries: Vec<_> = bindings
            .iter()
            .map(|&b| {
                if b == 0 {
                    uniform_entry(0)
                } else {
                    storage_entry(b, false)
                }
            })
            .collect();
        let layout = ctx.scoped(|| {
            ctx.device
                .create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
                    label: Some(kernel.label()),
                    entries: &entries,
                })
        })?;
        let layouts: &[&wgpu::BindGroupLayout] = if kernel.sets_up_queue() {
            &[&scene.layout, &layout, &self.args_layout]
        } else {
            &[&scene.layout, &layout]
        };
        let pipeline = kernel_pipeline_of(ctx, assembled, layouts, &constants)?;
        let _ = slot.set(KernelPipeline {
            pipeline,
            layout,
            bindings,
        });
        Ok(slot.get().expect("the pipeline was just set"))
    }

    /// How many pipelines have been compiled so far.
    pub(crate) fn compiled_pipelines(&self) -> usize {
        self.pipelines.iter().filter(|p| p.get().is_some()).count()
    }

    /// The most paths in flight that the adapter's binding limit allows for `plan`.
    fn max_paths(ctx: &GpuContext, plan: &Plan, max_depth: u32) -> u32 {
        let lim = ctx.limits.max_storage_buffer_binding_size;
        let by_shadow =
            lim / (plan.shadow_rays_per_bounce * std::mem::size_of::<GpuShadowRay>() as u64);
        let by_slot = lim / std::mem::size_of::<GpuPathSlot>() as u64;
        let vertices = plan.light_vertices_per_slot(max_depth);
        let by_vertex = if vertices > 0 {
            lim / (vertices * std::mem::size_of::<GpuLightVertex>() as u64)
        } else {
            u64::MAX
        };
        by_shadow.min(by_slot).min(by_vertex).min(1 << 20) as u32
    }

    fn buffers(
        &self,
        ctx: &GpuContext,
        scene: &SceneBuffers,
        film: &Film,
        plan: &Plan,
        paths: u32,
        config: &RenderConfig,
    ) -> Result<PathBuffers> {
        let n = u64::from(paths);
        let shadows = plan.shadow_rays_per_bounce;
        let sizes = [
            ("paths", n * std::mem::size_of::<GpuPathSlot>() as u64),
            ("queues", 2 * n * 4),
            (
                "shadow queue",
                n * shadows * std::mem::size_of::<GpuShadowRay>() as u64,
            ),
            (
                "light vertices",
                plan.light_vertex_bytes(config.max_depth, paths, config.vpl.count),
            ),
            ("path MIS", n * std::mem::size_of::<GpuPathMis>() as u64),
            (
                "light vertex dVM",
                if plan.merges {
                    n * u64::from(config.max_depth) * 4
                } else {
                    0
                },
            ),
            (
                "merge grid",
                if plan.merges {
                    u64::from(grid_cells(paths)) * 4
                } else {
                    0
                },
            ),
            (
                "merge points",
                if plan.merges {
                    n * u64::from(config.max_depth) * 16
                } else {
                    0
                },
            ),
        ];
        for (what, bytes) in sizes {
            ctx.check_binding(what, bytes)?;
        }
        // An unused binding gets a placeholder of 256 bytes (at least one element of its
        // WGSL type).
        let size = |b: u64| b.max(256);
        let total = sizes.iter().map(|(_, b)| size(*b)).sum::<u64>() + 256;
        let memory = ctx
            .reserve_memory("the render's path state", total)
            .map_err(|e| match e {
                crate::Error::OutOfMemory(m) => crate::Error::OutOfMemory(format!(
                    "{m} ({paths} paths in flight, {} bytes each: lower \
                     RenderConfig::max_paths_in_flight)",
                    total / u64::from(paths.max(1))
                )),
                e => e,
            })?;
        let storage = wgpu::BufferUsages::STORAGE
            | wgpu::BufferUsages::COPY_DST
            | wgpu::BufferUsages::COPY_SRC;
        let make = |label: &str, size: u64, usage| {
            ctx.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some(label),
                size,
                usage,
                mapped_at_creation: false,
            })
        };
        let (frame, bufs, counters, dispatch_args) = ctx.scoped(|| {
            let frame = make(
                "frame",
                std::mem::size_of::<GpuFrame>() as u64,
                wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            );
            let bufs: Vec<wgpu::Buffer> = sizes
                .iter()
                .map(|(l, s)| make(l, size(*s), storage))
                .collect();
            let counters = make(
                "counters",
                std::mem::size_of::<GpuCounters>() as u64,
                storage,
            );
            let args = make("dispatch args", 32, storage | wgpu::BufferUsages::INDIRECT);
            (frame, bufs, counters, args)
        })?;
        let parity = ctx.scoped(|| {
            make(
                "queue parity",
                8,
                wgpu::BufferUsages::COPY_SRC | wgpu::BufferUsages::COPY_DST,
            )
        })?;
        ctx.queue
            .write_buffer(&parity, 0, bytemuck::cast_slice(&[0u32, 1u32]));
        let group = |kp: &KernelPipeline, label: &str| {
            let res = [
                &frame,
                &bufs[0],
                &bufs[1],
                &bufs[2],
                &counters,
                &film.sum,
                &film.sq,
                &bufs[3],
                &bufs[4],
                &film.splat,
                &film.techniques,
                &film.loss,
                &film.pass_sample,
                &bufs[5],
                &bufs[6],
                &bufs[7],
            ];
            let entries: Vec<_> = res
                .iter()
                .zip(PATH_BINDINGS)
                .filter(|(_, i)| kp.bindings.contains(i))
                .map(|(b, i)| wgpu::BindGroupEntry {
                    binding: i,
                    resource: b.as_entire_binding(),
                })
                .collect();
            ctx.device.create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some(label),
                layout: &kp.layout,
                entries: &entries,
            })
        };
        let spec = Specialisation::of(config, film);
        let mut groups: Vec<Option<wgpu::BindGroup>> = (0..KERNELS.len()).map(|_| None).collect();
        for k in plan.kernels() {
            let kp = self.pipeline(ctx, scene, k, spec)?;
            groups[k.index()] = Some(ctx.scoped(|| group(kp, k.label()))?);
        }
        let args_group = ctx.scoped(|| {
            ctx.device.create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some("dispatch args"),
                layout: &self.args_layout,
                entries: &[wgpu::BindGroupEntry {
                    binding: 0,
                    resource: dispatch_args.as_entire_binding(),
                }],
            })
        })?;
        Ok(PathBuffers {
            memory,
            frame,
            parity,
            counters,
            dispatch_args,
            args_group,
            grid: bufs[6].clone(),
            grid_cells: if plan.merges { grid_cells(paths) } else { 0 },
            groups,
            spec,
        })
    }

    /// Prepares a render of `plan`: compiles its kernels and allocates its path state on
    /// `film`.
    pub(crate) fn begin(
        &self,
        ctx: &GpuContext,
        scene: &SceneBuffers,
        film: &Film,
        camera: &Camera,
        config: &RenderConfig,
        plan: Plan,
    ) -> Result<RenderState> {
        let spec = Specialisation::of(config, film);
        for k in plan.kernels() {
            self.pipeline(ctx, scene, k, spec)?;
        }
        let pixels = config.width * config.height;
        let limit_paths = Self::max_paths(ctx, &plan, config.max_depth);
        let in_flight = config
            .max_paths_in_flight
            .unwrap_or(limit_paths)
            .clamp(1, limit_paths)
            .min(pixels);
        let bufs = self.buffers(ctx, scene, film, &plan, in_flight, config)?;
        ctx.queue.write_buffer(
            &bufs.counters,
            0,
            bytemuck::bytes_of(&GpuCounters::default()),
        );
        let stages = plan.sub_pass.stages(config.max_depth);
        let stages = stages
            .max(
                plan.per_pass
                    .as_ref()
                    .map_or(0, |p| p.stages(config.max_depth)),
            )
            .max(
                plan.pass_end
                    .as_ref()
                    .map_or(0, |p| p.stages(config.max_depth)),
            );
        let profiler = if config.profile {
            Profiler::new(ctx, stages)
        } else {
            None
        };
        let merge_r0 = if plan.merges {
            config.merge.radius.unwrap_or(
                (scene.bounding_radius * super::MergeOptions::DEFAULT_RADIUS_FRACTION).max(1e-6),
            )
        } else {
            0.0
        };
        Ok(RenderState {
            plan,
            bufs,
            in_flight,
            world_from_camera: camera.world_from_camera,
            tan_half_fov: (camera.yfov * 0.5).tan(),
            merge_r0,
            profiler,
            stats: RenderStats::default(),
        })
    }

    /// Renders sample pass `pass` of the render (all pixels once: its samples are those of
    /// pass index `config.first_pass + pass`) into `film`, one more pass there; `false` if
    /// `cancel` stopped it (seen after every bounce of a sub-pass, and between sub-passes:
    /// the film then holds part of the pass and must be restarted). The cancellation is left
    /// pending: whoever restarts takes it (several devices' passes see one token).
    #[allow(clippy::too_many_arguments)]
    pub(crate) async fn pass(
        &self,
        ctx: &GpuContext,
        scene: &SceneBuffers,
        film: &mut Film,
        config: &RenderConfig,
        state: &mut RenderState,
        pass: u32,
        cancel: Option<&CancelToken>,
    ) -> Result<bool> {
        let pixels = config.width * config.height;
        let in_flight = state.in_flight;
        let m = state.world_from_camera;
        let light_store = state.plan.light_store as u32;
        let merge_radius = config
            .merge
            .radius_of_pass(state.merge_r0, config.first_pass + pass);
        let grid_cells = state.bufs.grid_cells;
        if state.plan.merges {
            state.stats.merge_radius = Some(merge_radius);
        }
        let frame = |offset: u32, count: u32, light_paths: u32, techniques: u32| GpuFrame {
            world_from_camera: m.to_cols_array_2d(),
            camera_from_world: m.inverse().to_cols_array_2d(),
            width: config.width,
            height: config.height,
            pixel_offset: offset,
            path_count: count,
            pass_index: config.first_pass + pass,
            seed: config.seed,
            max_depth: config.max_depth,
            light_count: scene.light_count,
            tan_half_fov: state.tan_half_fov,
            aspect: config.width as f32 / config.height as f32,
            light_paths,
            techniques,
            vpl_clamp: config.vpl.clamp.unwrap_or(f32::MAX),
            technique_depth: film.technique_depth,
            light_store,
            aovs: u32::from(film.aovs),
            fold: u32::from(film.splats),
            merge_radius,
            grid_cells,
            queue_parity: 1,
        };
        let plan = &state.plan;
        let bufs = &state.bufs;
        let profiler = &mut state.profiler;
        let stats = &mut state.stats;
        // One submission of `phase` for frame `f`, waited for; false if cancelled.
        macro_rules! submit {
            ($f:expr, $phase:expr, $chunks:expr) => {{
                let f: GpuFrame = $f;
                if cancel.is_some_and(CancelToken::is_cancelled) {
                    false
                } else {
                    ctx.queue
                        .write_buffer(&bufs.frame, 0, bytemuck::bytes_of(&f));
                    let t = Instant::now();
                    let done = self.record(
                        ctx,
                        scene,
                        bufs,
                        f.path_count,
                        config,
                        $phase,
                        $chunks,
                        profiler.as_mut(),
                        cancel,
                    )?;
                    ctx.wait_async().await?;
                    if let Some(p) = profiler.as_mut() {
                        p.collect(ctx).await?;
                    }
                    stats.render_s += t.elapsed().as_secs_f64();
                    done
                }
            }};
        }
        let (mut light_paths, mut camera_batch, mut chunks) = (pixels, in_flight, 0);
        if let Some(lights) = &plan.per_pass {
            // This pass's shared light vertices: vpl.count light subpaths in batches of the
            // path slots, appending to one set.
            light_paths = config.vpl.count;
            ctx.queue
                .write_buffer(&bufs.counters, COUNT_VPLS * 4, &0u32.to_le_bytes());
            let mut offset = 0u32;
            while offset < light_paths {
                let count = (light_paths - offset).min(in_flight);
                if !submit!(
                    frame(offset, count, light_paths, lights.techniques),
                    lights,
                    0
                ) {
                    return Ok(false);
                }
                offset += count;
            }
            let c = ctx.read_buffer_async::<GpuCounters>(&bufs.counters).await?[0];
            let stored = c.vpls;
            stats.virtual_point_lights += u64::from(stored);
            chunks = stored.div_ceil(VPL_CHUNK);
            // Bound one submission's gather work (at least 64 camera paths, or all the slots
            // when there are fewer: an image of under 64 pixels).
            camera_batch = (VPL_CONNECTIONS_PER_SUBMISSION / u64::from(stored).max(1))
                .max(64)
                .min(u64::from(in_flight)) as u32;
        }
        let phase = &plan.sub_pass;
        let mut offset = 0u32;
        while offset < pixels {
            let count = (pixels - offset).min(camera_batch);
            if !submit!(
                frame(offset, count, light_paths, phase.techniques),
                phase,
                chunks
            ) {
                return Ok(false);
            }
            stats.paths += u64::from(count);
            offset += count;
        }
        if let Some(end) = &plan.pass_end {
            // Over all pixels at once: the splats of the whole pass into the sums.
            if !submit!(frame(0, pixels, light_paths, end.techniques), end, 0) {
                return Ok(false);
            }
        }
        film.passes += 1;
        Ok(true)
    }

    /// The render's counts and timings so far (reads the GPU counters).
    pub(crate) async fn stats(&self, ctx: &GpuContext, state: &RenderState) -> Result<RenderStats> {
        let mut stats = state.stats.clone();
        let c = ctx
            .read_buffer_async::<GpuCounters>(&state.bufs.counters)
            .await?[0];
        stats.extension_rays = u64::from(c.extension_rays);
        stats.shadow_rays = u64::from(c.shadow_rays);
        stats.nan_samples_discarded = u64::from(c.nan_samples);
        stats.russian_roulette_kills = u64::from(c.russian_roulette);
        stats.traversals_cut_short = u64::from(c.cut_short);
        stats.paths_in_flight = state.in_flight;
        stats.path_state_bytes = state.bufs.memory.bytes();
        stats.pipelines = self.compiled_pipelines() as u32;
        stats.cannot_sample = state.plan.cannot_sample;
        if let Some(p) = &state.profiler {
            stats.stage_seconds = p.totals.iter().map(|(s, t)| (s.to_string(), *t)).collect();
        }
        Ok(stats)
    }

    /// Records `phase` over `count` path slots (the frame's `path_count`, just written) and
    /// submits it; `chunks`: the virtual point light gather's chunks. With `cancel` (and no
    /// profiling), each bounce is its own submission, at most two in flight, and `cancel` is
    /// checked after each: `false` if it stopped the phase (its work so far is waited for).
    #[allow(clippy::too_many_arguments)]
    fn record(
        &self,
        ctx: &GpuContext,
        scene: &SceneBuffers,
        bufs: &PathBuffers,
        count: u32,
        config: &RenderConfig,
        phase: &Phase,
        chunks: u32,
        mut profiler: Option<&mut Profiler>,
        cancel: Option<&CancelToken>,
    ) -> Result<bool> {
        let cancel = cancel.filter(|_| profiler.is_none());
        let mut in_flight: Option<wgpu::SubmissionIndex> = None;
        let (gx, gy, _) = grid_2d(ctx, count, WORKGROUP);
        let mut enc = ctx.device.create_command_encoder(&Default::default());
        // The current extension queue's half for the dispatches that follow
        // (`Frame.queue_parity`, a uniform: read once per dispatch, not per invocation).
        let set_parity = |enc: &mut wgpu::CommandEncoder, parity: u32| {
            let at = std::mem::offset_of!(GpuFrame, queue_parity) as u64;
            enc.copy_buffer_to_buffer(&bufs.parity, u64::from(parity) * 4, &bufs.frame, at, 4);
        };
        for step in &phase.steps {
            match *step {
                Step::ClearCounter(c) => enc.clear_buffer(&bufs.counters, c * 4, Some(4)),
                Step::ClearGrid => {
                    enc.clear_buffer(&bufs.grid, 0, Some(u64::from(bufs.grid_cells) * 4))
                }
                Step::Once(k) => {
                    let d = Dispatch::Direct(1, 1);
                    self.stage(ctx, &mut enc, scene, bufs, &mut profiler, k, d)?;
                }
                Step::OverPaths(k) => {
                    let d = Dispatch::Direct(gx, gy);
                    self.stage(ctx, &mut enc, scene, bufs, &mut profiler, k, d)?;
                }
                Step::Bounces {
                    shade,
                    shadow,
                    merge,
                } => {
                    for bounce in 0..config.max_depth {
                        set_parity(&mut enc, bounce % 2);
                        let mut stage =
                            |k, d| self.stage(ctx, &mut enc, scene, bufs, &mut profiler, k, d);
                        stage(Kernel::QueueSetupExtend, Dispatch::Direct(1, 1))?;
                        stage(Kernel::Extend, Dispatch::Indirect(ARGS_EXTEND))?;
                        if let Some(k) = merge {
                            stage(k, Dispatch::Indirect(ARGS_EXTEND))?;
                        }
                        stage(shade, Dispatch::Indirect(ARGS_EXTEND))?;
                        if let Some(k) = shadow {
                            stage(Kernel::QueueSetupShadow, Dispatch::Direct(1, 1))?;
                            stage(k, Dispatch::Indirect(ARGS_SHADOW))?;
                        }
                        if let Some(token) = cancel {
                            // This bounce goes now; the one before must finish first, so at
                            // most two bounces' work is queued when the flag is seen.
                            let next = ctx.device.create_command_encoder(&Default::default());
                            let idx = ctx
                                .queue
                                .submit([std::mem::replace(&mut enc, next).finish()]);
                            if let Some(prev) = in_flight.replace(idx) {
                                ctx.device
                                    .poll(wgpu::PollType::Wait {
                                        submission_index: Some(prev),
                                        timeout: None,
                                    })
                                    .map_err(|e| crate::Error::Gpu(format!("poll: {e}")))?;
                            }
                            if token.is_cancelled() {
                                return Ok(false);
                            }
                        }
                    }
                    // Generation after the bounces appends to half 0 again.
                    set_parity(&mut enc, 1);
                }
                Step::GatherChunks => {
                    // In chunks of VPL_CHUNK lights, from the first, in one compute pass.
                    let next = self.pipeline(ctx, scene, Kernel::VplNextChunk, bufs.spec)?;
                    let next_group = bufs.group(Kernel::VplNextChunk);
                    let d = Dispatch::Chunked(gx, gy, chunks, &next.pipeline, next_group);
                    let k = Kernel::VplGather;
                    self.stage(ctx, &mut enc, scene, bufs, &mut profiler, k, d)?;
                }
            }
        }
        if let Some(p) = profiler {
            p.resolve(&mut enc);
        }
        ctx.queue.submit([enc.finish()]);
        Ok(true)
    }

    /// One stage: its own compute pass (timestamped when profiling) with the scene, kernel
    /// `k`'s path-state group and the dispatch arguments bound, then `k` dispatched.
    #[allow(clippy::too_many_arguments)]
    fn stage(
        &self,
        ctx: &GpuContext,
        enc: &mut wgpu::CommandEncoder,
        scene: &SceneBuffers,
        bufs: &PathBuffers,
        profiler: &mut Option<&mut Profiler>,
        kernel: Kernel,
        dispatch: Dispatch,
    ) -> Result<()> {
        let pipeline = &self.pipeline(ctx, scene, kernel, bufs.spec)?.pipeline;
        let group = bufs.group(kernel);
        let timestamp_writes = profiler.as_mut().and_then(|p| p.writes(kernel.label()));
        let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
            label: Some(kernel.label()),
            timestamp_writes,
        });
        pass.set_bind_group(0, &scene.bind_group, &[]);
        pass.set_bind_group(1, group, &[]);
        pass.set_bind_group(2, &bufs.args_group, &[]);
        pass.set_pipeline(pipeline);
        match dispatch {
            Dispatch::Direct(x, y) => pass.dispatch_workgroups(x, y, 1),
            Dispatch::Indirect(offset) => {
                pass.dispatch_workgroups_indirect(&bufs.dispatch_args, offset)
            }
            Dispatch::Chunked(x, y, chunks, next, next_group) => {
                for _ in 0..chunks {
                    pass.set_pipeline(pipeline);
                    pass.set_bind_group(1, group, &[]);
                    pass.dispatch_workgroups(x, y, 1);
                    pass.set_pipeline(next);
                    pass.set_bind_group(1, next_group, &[]);
                    pass.dispatch_workgroups(1, 1, 1);
                }
            }
        }
        Ok(())
    }
}

/// Vertex merging's bucket count for `paths` path slots: four per slot, as a power of two,
/// at least 256 (one per thread of the prefix sum) and at most 2^22 (16 384 per thread,
/// within lavapipe's loop budget), so that a sub-pass's light vertices (a few per light
/// subpath) share a bucket with few vertices of other cells.
fn grid_cells(paths: u32) -> u32 {
    (paths.next_power_of_two() * 4).clamp(256, 1 << 22)
}

/// How a stage is dispatched.
#[derive(Clone, Copy)]
enum Dispatch<'a> {
    /// (x, y) workgroups.
    Direct(u32, u32),
    /// The indirect arguments at this byte offset of the dispatch-argument buffer.
    Indirect(u64),
    /// `(x, y, chunks, next, its group)`: `chunks` dispatches of (x, y), each followed by
    /// one of `next` with its own path-state group.
    Chunked(
        u32,
        u32,
        u32,
        &'a wgpu::ComputePipeline,
        &'a wgpu::BindGroup,
    ),
}
