//! The wavefront integrator: every method is a fixed plan of dispatches per sub-pass over the
//! same path-state buffers, read top to bottom as a recipe (pbrt-v4's wavefront `Render()`).
//! The stages are shared; methods differ in which subpaths they trace and which shading kernel
//! evaluates which techniques.
//!
//! ```text
//! pt:   camera_generate
//!       repeat max_depth: queue_setup_extend, extend, camera_shade (bpt_shade without
//!                         connections; s = 0 and s = 1),
//!                         queue_setup_shadow, shadow
//!       accumulate
//! lt:   light_generate
//!       repeat max_depth: queue_setup_extend, extend, light_shade, queue_setup_shadow, splat_shadow
//! bpt:  the lt plan (storing light vertices in per-path slots; for the light vertex cache
//!       also counting them), then
//!       camera_generate
//!       repeat max_depth: queue_setup_extend, extend, bpt_shade, queue_setup_shadow, splat_shadow
//!       accumulate
//! vpl:  per pass, the light plan over `vpl.count` light subpaths (storing every non-delta
//!       vertex in one shared set, no camera connections), then per sub-pass:
//!       camera_generate
//!       repeat max_depth: queue_setup_extend, extend, camera_shade (stopping at the first
//!                         non-delta vertex), queue_setup_shadow, shadow
//!       vpl_gather, accumulate
//! ```
//!
//! `extend` is the closest-hit stage, `shadow`/`splat_shadow` the any-hit stage (the first adds
//! to the path's radiance, the second splats at a pixel with atomics). The extension queues
//! ping-pong between two buffers by alternating two bind groups; light and camera subpaths of
//! the same slot pair up for bidirectional connections.

use super::{LightVertices, Method, RenderConfig, RenderStats};
use crate::error::Result;
use crate::film::Film;
use crate::gpu::layout::{GpuFrame, GpuHit, GpuLightVertex, GpuPathState, GpuRay, GpuShadowRay};
use crate::gpu::profile::Profiler;
use crate::gpu::{
    GpuContext, SceneBuffers, Variant, grid_2d, kernel_pipeline_from, stack_size, storage_entry,
    uniform_entry,
};
use crate::scene::Camera;
use std::time::Instant;

const WORKGROUP: u32 = 64;

/// Technique flags of `Frame.techniques` (shaders/shared/bpt.wgsl).
pub(crate) mod technique {
    pub const EMISSION: u32 = 1;
    pub const NEE: u32 = 2;
    pub const CAMERA: u32 = 4;
    pub const CONNECT: u32 = 8;
    pub const NO_MIS: u32 = 16;
    pub const BALANCE: u32 = 32;
    pub const VPL: u32 = 64;
    pub const LIGHT_CAMERA: u32 = 128;
    pub const CACHE: u32 = 65536;
}

/// Bindings of the path-state group (group 1); binding 8 is unused (the dispatch arguments
/// live in group 2).
const PATH_BINDINGS: [u32; 16] = [0, 1, 2, 3, 4, 5, 6, 7, 9, 10, 11, 12, 13, 14, 15, 16];

/// Counter index of the virtual point lights stored (`COUNT_VPLS`, shaders/shared/path.wgsl).
const COUNT_VPLS: u64 = 7;

/// Virtual point light connections (shadow rays) per submission at most: bounds the time of
/// one gather dispatch (about 1-2 s on lavapipe, milliseconds on a discrete GPU).
const VPL_CONNECTIONS_PER_SUBMISSION: u64 = 1 << 22;

/// Counter index of the first virtual point light of the gather chunk (`COUNT_GATHER`).
const COUNT_GATHER: u64 = 8;
/// Virtual point lights per `vpl_gather` dispatch (`VPL_CHUNK` in shaders/shared/path.wgsl,
/// which says why: lavapipe's loop iteration budget per invocation).
const VPL_CHUNK: u32 = 128;
/// Counter index of the traversals that the driver's loop limit cut short (`COUNT_CUT_SHORT`
/// in shaders/shared/path.wgsl; cut_short.wgsl adds to it).
const COUNT_CUT_SHORT: u64 = 9;
/// Bytes of the counters buffer (12 u32).
const COUNTERS_BYTES: u64 = 48;

/// Which part of a method's plan a submission runs.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Phase {
    /// The whole plan of pt, lt or bpt for one sub-pass.
    Full,
    /// vpl: light subpaths depositing virtual point lights.
    VplLights,
    /// vpl: camera subpaths gathering from the pass's virtual point lights (this many).
    VplCamera(u32),
}

/// `Frame.techniques` bits holding the per-technique images' largest path length.
const TECHNIQUE_DEPTH_SHIFT: u32 = 8;

pub(crate) struct Wavefront {
    layout: wgpu::BindGroupLayout,
    args_layout: wgpu::BindGroupLayout,
    camera_generate: wgpu::ComputePipeline,
    light_generate: wgpu::ComputePipeline,
    setup_extend: wgpu::ComputePipeline,
    extend: wgpu::ComputePipeline,
    light_shade: wgpu::ComputePipeline,
    bpt_shade: wgpu::ComputePipeline,
    /// `bpt_shade` without the connections to stored light vertices (pt, vpl).
    camera_shade: wgpu::ComputePipeline,
    setup_shadow: wgpu::ComputePipeline,
    shadow: wgpu::ComputePipeline,
    splat_shadow: wgpu::ComputePipeline,
    accumulate: wgpu::ComputePipeline,
    vpl_gather: wgpu::ComputePipeline,
    vpl_next_chunk: wgpu::ComputePipeline,
}

/// Per-render GPU state: path slots, queues, counters.
struct PathBuffers {
    memory: crate::gpu::MemoryReservation,
    frame: wgpu::Buffer,
    counters: wgpu::Buffer,
    dispatch_args: wgpu::Buffer,
    args_group: wgpu::BindGroup,
    /// [0]: current = queue A, next = queue B; [1]: the reverse.
    bind_groups: [wgpu::BindGroup; 2],
}

/// The state of one render between sample passes.
pub(crate) struct RenderState {
    bufs: PathBuffers,
    in_flight: u32,
    techniques: u32,
    world_from_camera: glam::Mat4,
    tan_half_fov: f32,
    profiler: Option<Profiler>,
    stats: RenderStats,
}

/// How a stage is dispatched.
#[derive(Clone, Copy)]
enum Dispatch {
    Direct(u32, u32),
    Indirect(u64),
    /// `(x, y, chunks)`: `chunks` dispatches of (x, y), each followed by one of
    /// `vpl_next_chunk`, in one compute pass.
    Chunked(u32, u32, u32),
}

impl Wavefront {
    pub(crate) fn new(ctx: &GpuContext, scene: &SceneBuffers) -> Result<Self> {
        let entries: Vec<_> = PATH_BINDINGS
            .iter()
            .map(|&b| {
                if b == 0 {
                    uniform_entry(0)
                } else {
                    storage_entry(b, false)
                }
            })
            .collect();
        let layout = ctx
            .device
            .create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
                label: Some("path state"),
                entries: &entries,
            });
        let args_layout = ctx
            .device
            .create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
                label: Some("dispatch args"),
                entries: &[storage_entry(0, false)],
            });
        let layouts = [&scene.layout, &layout];
        let setup_layouts = [&scene.layout, &layout, &args_layout];
        let f = scene.features;
        let constants = [
            ("HAS_TRANSMISSION", if f.transmission { 1.0 } else { 0.0 }),
            ("HAS_PUNCTUAL", if f.punctual_lights { 1.0 } else { 0.0 }),
        ];
        let float_atomics = ctx.features.contains(wgpu::Features::SHADER_FLOAT32_ATOMIC);
        // Splats use f32 atomics where the adapter has them, else a compare-exchange loop.
        let splat = if float_atomics {
            "splat_f32"
        } else {
            "splat_cas"
        };
        log::info!("splat film: {splat}");
        let aliases = [("splat", splat)];
        let variant = Variant {
            aliases: &aliases,
            sizes: &[stack_size(scene)],
        };
        let k = |name: &str, layouts: &[&wgpu::BindGroupLayout], constants: &[(&str, f64)]| {
            kernel_pipeline_from(ctx, name, layouts, constants, variant)
        };
        Ok(Wavefront {
            camera_generate: k("camera_generate", &layouts, &[])?,
            light_generate: k("light_generate", &layouts, &[])?,
            setup_extend: k("queue_setup_extend", &setup_layouts, &[])?,
            extend: k("extend", &layouts, &[])?,
            light_shade: k("light_shade", &layouts, &constants[..1])?,
            bpt_shade: k("bpt_shade", &layouts, &constants)?,
            camera_shade: k(
                "bpt_shade",
                &layouts,
                &[constants[0], constants[1], ("CONNECTIONS", 0.0)],
            )?,
            setup_shadow: k("queue_setup_shadow", &setup_layouts, &[])?,
            shadow: k("shadow", &layouts, &[])?,
            splat_shadow: k("splat_shadow", &layouts, &[])?,
            accumulate: k("accumulate", &layouts, &[])?,
            vpl_gather: k("vpl_gather", &layouts, &constants[..1])?,
            vpl_next_chunk: k("vpl_next_chunk", &layouts, &[])?,
            layout,
            args_layout,
        })
    }

    /// Shadow rays a path may queue per bounce, and light vertices it may store.
    fn per_path(method: Method, max_depth: u32) -> (u64, u64) {
        match method {
            Method::Pt | Method::Lt | Method::Vpl => (1, 0),
            Method::Bpt => (u64::from(max_depth) + 1, u64::from(max_depth)),
        }
    }

    /// Bytes of the light vertex buffer: per path slot (bpt), or the shared virtual point
    /// light set (vpl: at most max_depth vertices per light subpath).
    fn light_vertex_bytes(config: &RenderConfig, paths: u32) -> u64 {
        let v = std::mem::size_of::<GpuLightVertex>() as u64 * u64::from(config.max_depth);
        match config.method {
            Method::Bpt => v * u64::from(paths),
            Method::Vpl => v * u64::from(config.vpl.count),
            Method::Pt | Method::Lt => 256,
        }
    }

    /// The most paths in flight that the adapter's binding limit allows for `method`.
    pub(crate) fn max_paths(ctx: &GpuContext, method: Method, max_depth: u32) -> u32 {
        let (shadows, vertices) = Self::per_path(method, max_depth);
        let lim = ctx.limits.max_storage_buffer_binding_size;
        let by_shadow = lim / (shadows * std::mem::size_of::<GpuShadowRay>() as u64);
        let by_vertex = if vertices > 0 {
            lim / (vertices * std::mem::size_of::<GpuLightVertex>() as u64)
        } else {
            u64::MAX
        };
        by_shadow.min(by_vertex).min(1 << 20) as u32
    }

    fn buffers(
        &self,
        ctx: &GpuContext,
        film: &Film,
        paths: u32,
        config: &RenderConfig,
    ) -> Result<PathBuffers> {
        let n = u64::from(paths);
        let (shadows, _) = Self::per_path(config.method, config.max_depth);
        let sizes = [
            ("paths", n * std::mem::size_of::<GpuPathState>() as u64),
            ("path rays", n * std::mem::size_of::<GpuRay>() as u64),
            ("path hits", n * std::mem::size_of::<GpuHit>() as u64),
            ("queue A", n * 4),
            ("queue B", n * 4),
            (
                "shadow queue",
                n * shadows * std::mem::size_of::<GpuShadowRay>() as u64,
            ),
            ("light vertices", Self::light_vertex_bytes(config, paths)),
            ("path MIS", n * 16),
            (
                "shadow extra",
                if film.technique_depth > 0 {
                    n * shadows * 16
                } else {
                    256
                },
            ),
        ];
        for (what, bytes) in sizes {
            ctx.check_binding(what, bytes)?;
        }
        let memory = ctx.reserve_memory(
            "the render's path state",
            sizes.iter().map(|(_, b)| (*b).max(16)).sum::<u64>() + 256,
        )?;
        let storage = wgpu::BufferUsages::STORAGE
            | wgpu::BufferUsages::COPY_DST
            | wgpu::BufferUsages::COPY_SRC;
        let make = |label: &str, size: u64, usage| {
            ctx.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some(label),
                size: size.max(16),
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
            let bufs: Vec<wgpu::Buffer> = sizes.iter().map(|(l, s)| make(l, *s, storage)).collect();
            let counters = make("counters", COUNTERS_BYTES, storage);
            let args = make("dispatch args", 32, storage | wgpu::BufferUsages::INDIRECT);
            (frame, bufs, counters, args)
        })?;
        let group = |cur: &wgpu::Buffer, next: &wgpu::Buffer| {
            let res = [
                &frame,
                &bufs[0],
                &bufs[1],
                &bufs[2],
                cur,
                next,
                &bufs[5],
                &counters,
                &film.sum,
                &film.sq,
                &bufs[6],
                &bufs[7],
                &film.splat,
                &bufs[8],
                &film.techniques,
                &film.loss,
            ];
            ctx.device.create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some("path state"),
                layout: &self.layout,
                entries: &res
                    .iter()
                    .zip(PATH_BINDINGS)
                    .map(|(b, i)| wgpu::BindGroupEntry {
                        binding: i,
                        resource: b.as_entire_binding(),
                    })
                    .collect::<Vec<_>>(),
            })
        };
        let bind_groups = ctx.scoped(|| [group(&bufs[3], &bufs[4]), group(&bufs[4], &bufs[3])])?;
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
            counters,
            dispatch_args,
            args_group,
            bind_groups,
        })
    }

    /// Prepares a render: allocates the path state for `config` on `film`.
    pub(crate) fn begin(
        &self,
        ctx: &GpuContext,
        film: &Film,
        camera: &Camera,
        config: &RenderConfig,
    ) -> Result<RenderState> {
        let pixels = config.width * config.height;
        let limit_paths = Self::max_paths(ctx, config.method, config.max_depth);
        let in_flight = config
            .max_paths_in_flight
            .unwrap_or(limit_paths)
            .clamp(1, limit_paths)
            .min(pixels);
        let bufs = self.buffers(ctx, film, in_flight, config)?;
        ctx.queue
            .write_buffer(&bufs.counters, 0, &[0u8; COUNTERS_BYTES as usize]);
        let techniques = match config.method {
            Method::Pt => {
                technique::EMISSION
                    | technique::NEE
                    | if config.balance_heuristic {
                        technique::BALANCE
                    } else {
                        0
                    }
            }
            Method::Lt => technique::CAMERA | technique::LIGHT_CAMERA | technique::NO_MIS,
            Method::Bpt => {
                technique::EMISSION
                    | technique::NEE
                    | technique::CAMERA
                    | technique::CONNECT
                    | if config.balance_heuristic {
                        technique::BALANCE
                    } else {
                        0
                    }
                    | (film.technique_depth << TECHNIQUE_DEPTH_SHIFT)
                    | if config.light_vertices == LightVertices::Cache {
                        technique::CACHE
                    } else {
                        0
                    }
            }
            Method::Vpl => {
                technique::EMISSION | technique::NEE | technique::NO_MIS | technique::VPL
            }
        };
        let profiler = if config.profile {
            Profiler::new(ctx, 4 + 10 * config.max_depth)
        } else {
            None
        };
        Ok(RenderState {
            bufs,
            in_flight,
            techniques,
            world_from_camera: camera.world_from_camera,
            tan_half_fov: (camera.yfov * 0.5).tan(),
            profiler,
            stats: RenderStats::default(),
        })
    }

    /// Renders sample pass `pass` (all pixels once) into `film`.
    pub(crate) fn pass(
        &self,
        ctx: &GpuContext,
        scene: &SceneBuffers,
        film: &mut Film,
        config: &RenderConfig,
        state: &mut RenderState,
        pass: u32,
    ) -> Result<()> {
        let pixels = config.width * config.height;
        let in_flight = state.in_flight;
        let m = state.world_from_camera;
        let frame = |offset: u32, count: u32, light_paths: u32, techniques: u32| GpuFrame {
            world_from_camera: m.to_cols_array_2d(),
            camera_from_world: m.inverse().to_cols_array_2d(),
            width: config.width,
            height: config.height,
            pixel_offset: offset,
            path_count: count,
            pass_index: pass,
            seed: config.seed,
            max_depth: config.max_depth,
            light_count: scene.light_count,
            tan_half_fov: state.tan_half_fov,
            aspect: config.width as f32 / config.height as f32,
            light_paths,
            techniques,
            vpl_clamp: config.vpl.clamp.unwrap_or(f32::MAX),
            pad0: 0,
            pad1: 0,
            pad2: 0,
        };
        let bufs = &state.bufs;
        let profiler = &mut state.profiler;
        let stats = &mut state.stats;
        let mut submit = |f: GpuFrame, phase: Phase, stats: &mut RenderStats| -> Result<()> {
            ctx.queue
                .write_buffer(&bufs.frame, 0, bytemuck::bytes_of(&f));
            let t = Instant::now();
            let count = f.path_count;
            self.submit_sub_pass(ctx, scene, bufs, count, config, phase, profiler.as_mut());
            ctx.wait()?;
            if let Some(p) = profiler.as_mut() {
                p.collect(ctx)?;
            }
            stats.render_s += t.elapsed().as_secs_f64();
            Ok(())
        };
        let (mut light_paths, mut camera_batch, mut vpls) = (pixels, in_flight, None);
        if config.method == Method::Vpl {
            // This pass's virtual point lights: vpl.count light subpaths in batches of the
            // path slots, appending to one shared set.
            light_paths = config.vpl.count;
            ctx.queue
                .write_buffer(&bufs.counters, COUNT_VPLS * 4, &0u32.to_le_bytes());
            let mut offset = 0u32;
            while offset < light_paths {
                let count = (light_paths - offset).min(in_flight);
                let lights = technique::CONNECT | technique::VPL | technique::NO_MIS;
                submit(
                    frame(offset, count, light_paths, lights),
                    Phase::VplLights,
                    stats,
                )?;
                offset += count;
            }
            let c: Vec<u32> = ctx.read_buffer(&bufs.counters)?;
            let stored = c[COUNT_VPLS as usize];
            vpls = Some(stored);
            stats.virtual_point_lights += u64::from(stored);
            // Bound one submission's gather work (at least 64 camera paths, or all the slots
            // when there are fewer: an image of under 64 pixels).
            camera_batch = (VPL_CONNECTIONS_PER_SUBMISSION / u64::from(stored).max(1))
                .max(64)
                .min(u64::from(in_flight)) as u32;
        }
        let phase = vpls.map_or(Phase::Full, Phase::VplCamera);
        let mut offset = 0u32;
        while offset < pixels {
            let count = (pixels - offset).min(camera_batch);
            submit(
                frame(offset, count, light_paths, state.techniques),
                phase,
                stats,
            )?;
            stats.paths += u64::from(count);
            offset += count;
        }
        film.passes = pass + 1;
        Ok(())
    }

    /// The render's counts and timings so far (reads the GPU counters).
    pub(crate) fn stats(&self, ctx: &GpuContext, state: &RenderState) -> Result<RenderStats> {
        let mut stats = state.stats.clone();
        let c: Vec<u32> = ctx.read_buffer(&state.bufs.counters)?;
        stats.extension_rays = u64::from(c[3]);
        stats.shadow_rays = u64::from(c[4]);
        stats.nan_samples_discarded = u64::from(c[5]);
        stats.russian_roulette_kills = u64::from(c[6]);
        stats.traversals_cut_short = u64::from(c[COUNT_CUT_SHORT as usize]);
        stats.paths_in_flight = state.in_flight;
        stats.path_state_bytes = state.bufs.memory.bytes();
        if let Some(p) = &state.profiler {
            stats.stage_seconds = p.totals.iter().map(|(s, t)| (s.to_string(), *t)).collect();
        }
        Ok(stats)
    }

    /// Encodes and submits one sub-pass of `phase` over `count` path slots (the frame's
    /// `path_count`, just written).
    #[allow(clippy::too_many_arguments)]
    fn submit_sub_pass(
        &self,
        ctx: &GpuContext,
        scene: &SceneBuffers,
        bufs: &PathBuffers,
        count: u32,
        config: &RenderConfig,
        phase: Phase,
        mut profiler: Option<&mut Profiler>,
    ) {
        let (gx, gy, _) = grid_2d(ctx, count, WORKGROUP);
        let mut enc = ctx.device.create_command_encoder(&Default::default());
        // Each stage is its own compute pass (timestamped when profiling); wgpu orders them.
        let mut stage = |enc: &mut wgpu::CommandEncoder,
                         name: &'static str,
                         pipeline: &wgpu::ComputePipeline,
                         group: &wgpu::BindGroup,
                         dispatch: Dispatch| {
            let timestamp_writes = profiler.as_mut().and_then(|p| p.writes(name));
            let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                label: Some(name),
                timestamp_writes,
            });
            pass.set_pipeline(pipeline);
            pass.set_bind_group(0, &scene.bind_group, &[]);
            pass.set_bind_group(1, group, &[]);
            pass.set_bind_group(2, &bufs.args_group, &[]);
            match dispatch {
                Dispatch::Direct(x, y) => pass.dispatch_workgroups(x, y, 1),
                Dispatch::Indirect(offset) => {
                    pass.dispatch_workgroups_indirect(&bufs.dispatch_args, offset)
                }
                Dispatch::Chunked(x, y, chunks) => {
                    for _ in 0..chunks {
                        pass.set_pipeline(pipeline);
                        pass.dispatch_workgroups(x, y, 1);
                        pass.set_pipeline(&self.vpl_next_chunk);
                        pass.dispatch_workgroups(1, 1, 1);
                    }
                }
            }
        };
        let bounces = |enc: &mut wgpu::CommandEncoder,
                       stage: &mut dyn FnMut(
            &mut wgpu::CommandEncoder,
            &'static str,
            &wgpu::ComputePipeline,
            &wgpu::BindGroup,
            Dispatch,
        ),
                       shade: (&'static str, &wgpu::ComputePipeline),
                       shadow: (&'static str, &wgpu::ComputePipeline)| {
            for bounce in 0..config.max_depth {
                let g = &bufs.bind_groups[(bounce % 2) as usize];
                stage(
                    enc,
                    "queue_setup_extend",
                    &self.setup_extend,
                    g,
                    Dispatch::Direct(1, 1),
                );
                stage(enc, "extend", &self.extend, g, Dispatch::Indirect(0));
                stage(enc, shade.0, shade.1, g, Dispatch::Indirect(0));
                stage(
                    enc,
                    "queue_setup_shadow",
                    &self.setup_shadow,
                    g,
                    Dispatch::Direct(1, 1),
                );
                stage(enc, shadow.0, shadow.1, g, Dispatch::Indirect(12));
            }
        };
        // Generation appends to queue A, bind group 1's "next" queue; the next-queue counter
        // is cleared first (light generation appends with atomics).
        let gen_group = &bufs.bind_groups[1];
        let lights = match phase {
            Phase::Full => config.method != Method::Pt,
            Phase::VplLights => true,
            Phase::VplCamera(_) => false,
        };
        if lights {
            enc.clear_buffer(&bufs.counters, 4, Some(4));
            if config.method == Method::Bpt && config.light_vertices == LightVertices::Cache {
                // This sub-pass's light vertex cache starts empty.
                enc.clear_buffer(&bufs.counters, COUNT_VPLS * 4, Some(4));
            }
            stage(
                &mut enc,
                "light_generate",
                &self.light_generate,
                gen_group,
                Dispatch::Direct(gx, gy),
            );
            bounces(
                &mut enc,
                &mut stage,
                ("light_shade", &self.light_shade),
                ("splat_shadow", &self.splat_shadow),
            );
        }
        let camera = match phase {
            Phase::Full => config.method != Method::Lt,
            Phase::VplLights => false,
            Phase::VplCamera(_) => true,
        };
        if camera {
            stage(
                &mut enc,
                "camera_generate",
                &self.camera_generate,
                gen_group,
                Dispatch::Direct(gx, gy),
            );
            match config.method {
                Method::Pt => bounces(
                    &mut enc,
                    &mut stage,
                    ("camera_shade", &self.camera_shade),
                    ("shadow", &self.shadow),
                ),
                Method::Vpl => {
                    bounces(
                        &mut enc,
                        &mut stage,
                        ("camera_shade", &self.camera_shade),
                        ("shadow", &self.shadow),
                    );
                    // In chunks of VPL_CHUNK lights, from the first.
                    let vpls = match phase {
                        Phase::VplCamera(vpls) => vpls,
                        _ => 0,
                    };
                    enc.clear_buffer(&bufs.counters, COUNT_GATHER * 4, Some(4));
                    stage(
                        &mut enc,
                        "vpl_gather",
                        &self.vpl_gather,
                        &bufs.bind_groups[0],
                        Dispatch::Chunked(gx, gy, vpls.div_ceil(VPL_CHUNK)),
                    );
                }
                Method::Bpt | Method::Lt => bounces(
                    &mut enc,
                    &mut stage,
                    ("bpt_shade", &self.bpt_shade),
                    ("splat_shadow", &self.splat_shadow),
                ),
            }
            stage(
                &mut enc,
                "accumulate",
                &self.accumulate,
                &bufs.bind_groups[0],
                Dispatch::Direct(gx, gy),
            );
        }
        if let Some(p) = profiler {
            p.resolve(&mut enc);
        }
        ctx.queue.submit([enc.finish()]);
    }
}
