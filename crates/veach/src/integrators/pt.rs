//! The wavefront path tracer: a fixed plan of dispatches per sub-pass, read top to bottom as a
//! recipe (pbrt-v4's wavefront `Render()`):
//!
//! ```text
//! camera_generate                      start one camera path per pixel of the sub-pass
//! repeat max_depth times:
//!     queue_setup_extend               current queue ← appended queue; args for extend/shade
//!     extend        (indirect)         closest hit of each queued ray
//!     pt_shade      (indirect)         emission, NEE → shadow queue, BSDF sample → next queue
//!     queue_setup_shadow               args for shadow
//!     shadow        (indirect)         any hit; unoccluded NEE adds to the path's radiance
//! accumulate                           add each path's radiance to its pixel
//! ```
//!
//! The extension queues ping-pong between two buffers by alternating two bind groups.

use super::{Progress, RenderConfig, RenderStats};
use crate::error::Result;
use crate::film::Film;
use crate::gpu::layout::{GpuFrame, GpuHit, GpuPathState, GpuRay, GpuShadowRay};
use crate::gpu::profile::Profiler;
use crate::gpu::{
    GpuContext, SceneBuffers, grid_2d, kernel_pipeline, kernel_pipeline_with, storage_entry,
    uniform_entry,
};
use crate::scene::Camera;
use std::time::Instant;

const WORKGROUP: u32 = 64;

pub(crate) struct PathTracer {
    layout: wgpu::BindGroupLayout,
    args_layout: wgpu::BindGroupLayout,
    generate: wgpu::ComputePipeline,
    setup_extend: wgpu::ComputePipeline,
    extend: wgpu::ComputePipeline,
    shade: wgpu::ComputePipeline,
    setup_shadow: wgpu::ComputePipeline,
    shadow: wgpu::ComputePipeline,
    accumulate: wgpu::ComputePipeline,
}

/// Per-render GPU state: path slots, queues, counters.
struct PathBuffers {
    frame: wgpu::Buffer,
    counters: wgpu::Buffer,
    dispatch_args: wgpu::Buffer,
    args_group: wgpu::BindGroup,
    /// [0]: current = queue A, next = queue B; [1]: the reverse.
    bind_groups: [wgpu::BindGroup; 2],
}

impl PathTracer {
    pub(crate) fn new(ctx: &GpuContext, scene: &SceneBuffers) -> Result<Self> {
        let mut entries = vec![uniform_entry(0)];
        entries.extend(
            (1..=10)
                .filter(|&b| b != 8)
                .map(|b| storage_entry(b, false)),
        );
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
        Ok(PathTracer {
            generate: kernel_pipeline(ctx, "camera_generate", &layouts)?,
            setup_extend: kernel_pipeline(ctx, "queue_setup_extend", &setup_layouts)?,
            extend: kernel_pipeline(ctx, "extend", &layouts)?,
            shade: kernel_pipeline_with(ctx, "pt_shade", &layouts, &constants)?,
            setup_shadow: kernel_pipeline(ctx, "queue_setup_shadow", &setup_layouts)?,
            shadow: kernel_pipeline(ctx, "shadow", &layouts)?,
            accumulate: kernel_pipeline(ctx, "accumulate", &layouts)?,
            layout,
            args_layout,
        })
    }

    fn buffers(&self, ctx: &GpuContext, film: &Film, paths: u32) -> Result<PathBuffers> {
        let n = u64::from(paths);
        let sizes = [
            ("paths", n * std::mem::size_of::<GpuPathState>() as u64),
            ("path rays", n * std::mem::size_of::<GpuRay>() as u64),
            ("path hits", n * std::mem::size_of::<GpuHit>() as u64),
            ("queue A", n * 4),
            ("queue B", n * 4),
            (
                "shadow queue",
                n * std::mem::size_of::<GpuShadowRay>() as u64,
            ),
        ];
        for (what, bytes) in sizes {
            ctx.check_binding(what, bytes)?;
        }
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
            let counters = make("counters", 32, storage);
            let args = make("dispatch args", 32, storage | wgpu::BufferUsages::INDIRECT);
            (frame, bufs, counters, args)
        })?;
        let group = |cur: &wgpu::Buffer, next: &wgpu::Buffer| {
            let res = [
                &frame, &bufs[0], &bufs[1], &bufs[2], cur, next, &bufs[5], &counters, &film.sum,
                &film.sq,
            ];
            ctx.device.create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some("path state"),
                layout: &self.layout,
                entries: &res
                    .iter()
                    .zip([0u32, 1, 2, 3, 4, 5, 6, 7, 9, 10])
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
            frame,
            counters,
            dispatch_args,
            args_group,
            bind_groups,
        })
    }

    #[allow(clippy::too_many_arguments)]
    pub(crate) fn render(
        &self,
        ctx: &GpuContext,
        scene: &SceneBuffers,
        camera: &Camera,
        film: &Film,
        config: &RenderConfig,
        start: Instant,
        progress: &mut dyn FnMut(&Progress) -> bool,
    ) -> Result<RenderStats> {
        let pixels = config.width * config.height;
        let limit_paths = (ctx.limits.max_storage_buffer_binding_size
            / std::mem::size_of::<GpuShadowRay>() as u64)
            .min(1 << 20) as u32;
        let in_flight = config
            .max_paths_in_flight
            .unwrap_or(limit_paths)
            .clamp(1, limit_paths)
            .min(pixels);
        let bufs = self.buffers(ctx, film, in_flight)?;
        ctx.queue.write_buffer(&bufs.counters, 0, &[0u8; 32]);
        let m = camera.world_from_camera.to_cols_array_2d();
        let mut stats = RenderStats::default();
        let passes_total = if config.time_budget.is_some() && config.spp == 0 {
            u32::MAX
        } else {
            config.spp
        };
        let mut profiler = if config.profile {
            Profiler::new(ctx, 2 + 5 * config.max_depth)
        } else {
            None
        };
        let mut pass = 0u32;
        'passes: while pass < passes_total {
            let mut offset = 0u32;
            while offset < pixels {
                let count = (pixels - offset).min(in_flight);
                let frame = GpuFrame {
                    world_from_camera: m,
                    width: config.width,
                    height: config.height,
                    pixel_offset: offset,
                    path_count: count,
                    pass_index: pass,
                    seed: config.seed,
                    max_depth: config.max_depth,
                    light_count: scene.light_count,
                    tan_half_fov: (camera.yfov * 0.5).tan(),
                    aspect: config.width as f32 / config.height as f32,
                    pad0: 0,
                    pad1: 0,
                };
                ctx.queue
                    .write_buffer(&bufs.frame, 0, bytemuck::bytes_of(&frame));
                let t = Instant::now();
                self.submit_sub_pass(
                    ctx,
                    scene,
                    &bufs,
                    count,
                    config.max_depth,
                    profiler.as_mut(),
                );
                ctx.wait()?;
                if let Some(p) = profiler.as_mut() {
                    p.collect(ctx)?;
                }
                stats.render_s += t.elapsed().as_secs_f64();
                stats.paths += u64::from(count);
                offset += count;
            }
            pass += 1;
            let p = Progress {
                passes_done: pass,
                passes_total,
                elapsed: start.elapsed(),
            };
            if !progress(&p) {
                stats.cancelled = true;
                break 'passes;
            }
            if config.time_budget.is_some_and(|b| start.elapsed() >= b) {
                break;
            }
        }
        let c: Vec<u32> = ctx.read_buffer(&bufs.counters)?;
        stats.extension_rays = u64::from(c[3]);
        stats.shadow_rays = u64::from(c[4]);
        stats.nan_samples_discarded = u64::from(c[5]);
        stats.russian_roulette_kills = u64::from(c[6]);
        if let Some(p) = profiler {
            stats.stage_seconds = p
                .totals
                .into_iter()
                .map(|(s, t)| (s.to_string(), t))
                .collect();
        }
        Ok(stats)
    }

    fn submit_sub_pass(
        &self,
        ctx: &GpuContext,
        scene: &SceneBuffers,
        bufs: &PathBuffers,
        count: u32,
        max_depth: u32,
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
            }
        };
        // Generation appends to queue A, which is bind group 1's "next" queue.
        stage(
            &mut enc,
            "camera_generate",
            &self.generate,
            &bufs.bind_groups[1],
            Dispatch::Direct(gx, gy),
        );
        for bounce in 0..max_depth {
            let g = &bufs.bind_groups[(bounce % 2) as usize];
            stage(
                &mut enc,
                "queue_setup_extend",
                &self.setup_extend,
                g,
                Dispatch::Direct(1, 1),
            );
            stage(&mut enc, "extend", &self.extend, g, Dispatch::Indirect(0));
            stage(&mut enc, "pt_shade", &self.shade, g, Dispatch::Indirect(0));
            stage(
                &mut enc,
                "queue_setup_shadow",
                &self.setup_shadow,
                g,
                Dispatch::Direct(1, 1),
            );
            stage(&mut enc, "shadow", &self.shadow, g, Dispatch::Indirect(12));
        }
        stage(
            &mut enc,
            "accumulate",
            &self.accumulate,
            &bufs.bind_groups[0],
            Dispatch::Direct(gx, gy),
        );
        if let Some(p) = profiler {
            p.resolve(&mut enc);
        }
        ctx.queue.submit([enc.finish()]);
    }
}

/// How a stage is dispatched.
#[derive(Clone, Copy)]
enum Dispatch {
    Direct(u32, u32),
    Indirect(u64),
}
