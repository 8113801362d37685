//! Batch ray casting against a scene: closest hit and any hit. Used by tests (against a CPU
//! reference), by `veach bench`, and as the extension and shadow stages of the integrators.

use super::layout::{GpuCastParams, GpuHit, GpuRay};
use super::{
    GpuContext, SceneBuffers, Variant, grid_2d, kernel_pipeline_from, scene_buffers, stack_size,
    storage_entry, storage_texture_entry, uniform_entry,
};
use crate::error::{Error, Result};
use wgpu::util::DeviceExt;

#[cfg(feature = "bench-reference")]
mod reference;
#[cfg(feature = "bench-reference")]
pub use reference::ReferenceCaster;

/// Invocations per workgroup of the cast kernels (`@workgroup_size` in their WGSL).
pub const CAST_WORKGROUP: u32 = 64;
/// Invocations of a persistent cast dispatch (each casts every `stride`-th ray) on a GPU:
/// enough to fill a large one, few enough that each invocation has several rays, whose summed
/// traversal lengths vary less than one ray's. More for batches of over
/// [`CAST_RAYS_PER_INVOCATION`] rays per invocation.
pub const CAST_PERSISTENT: u32 = 1 << 16;
/// Invocations of a persistent cast dispatch on a CPU adapter (lavapipe), which needs no
/// occupancy: as few as [`CAST_RAYS_PER_INVOCATION`] allows, so that the lanes of a SIMD group,
/// each summing the traversals of more rays, finish closer together. 32 rays per invocation
/// against 16 cast 2^20 incoherent rays at 100k triangles 1.015-1.059x as fast (paired
/// one-thread runs, 3 rounds; 64 rays: 1.017-1.087x).
pub const CAST_PERSISTENT_CPU: u32 = 1 << 12;
/// The most rays one invocation of a persistent cast casts. lavapipe ends all loops of an
/// invocation after 65535 iterations in total (`LP_MAX_TGSI_LOOP_ITERATIONS`), silently: 32
/// rays leave each up to 2000 traversal steps.
pub const CAST_RAYS_PER_INVOCATION: u32 = 32;

/// Invocations of a persistent cast of `count` rays on `ctx`'s adapter.
pub fn persistent_invocations(ctx: &GpuContext, count: u32) -> u32 {
    let fill = if ctx.adapter_info.device_type == wgpu::DeviceType::Cpu {
        CAST_PERSISTENT_CPU
    } else {
        CAST_PERSISTENT
    };
    count.min(fill.max(count.div_ceil(CAST_RAYS_PER_INVOCATION)))
}

/// The value a closest- or any-hit cast writes one slot past its rays' outputs (the hit's
/// `prim`, or the occlusion word) when the driver's loop limit ended an invocation's loop
/// with rays left: lavapipe ends every loop of an invocation once its loops together have
/// run 65535 iterations, which 32 rays of over 2000 traversal steps each reach (`CUT_SHORT`
/// in shaders/shared/cast.wgsl).
pub const CUT_SHORT: u32 = 0xffff_fffe;

/// [`Error::LoopLimit`] if the flag slot of a cast's output holds [`CUT_SHORT`].
fn check_flag(flag: Option<u32>) -> Result<()> {
    match flag {
        Some(CUT_SHORT) => Err(Error::LoopLimit { loops: 1 }),
        _ => Ok(()),
    }
}

/// Which traversal a dispatch runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CastKind {
    /// Closest hit (`cast_closest.wgsl`).
    Closest,
    /// Any hit (`cast_any.wgsl`).
    Any,
    /// Closest hit, then a ray spawned from the hit point (`cast_spawn.wgsl`; rays in pairs).
    Spawn,
}

/// Pipelines for batch ray casting.
pub struct RayCaster {
    ctx: GpuContext,
    layout: wgpu::BindGroupLayout,
    /// The pipelines built so far, by kind and traversal stack size (kernels are specialised
    /// on the depth of the scene's tree, [`crate::bvh::shader_stack_size`], and built on first
    /// use).
    pipelines: std::sync::Mutex<Vec<((CastKind, u32), wgpu::ComputePipeline)>>,
}

/// Rays uploaded once, with their output buffer, ready to be cast repeatedly.
pub struct RayBatch {
    kind: CastKind,
    /// The byte offset of the word that flags a cast cut short ([`CUT_SHORT`]), for the
    /// kinds that have one.
    flag: Option<u64>,
    out: wgpu::Buffer,
    bind_group: wgpu::BindGroup,
    grid: (u32, u32),
}

impl RayBatch {
    /// Checks, after casts of the batch ([`RayCaster::run`]), that none was cut short by the
    /// driver's loop limit: [`Error::LoopLimit`] if one was (the batch's outputs are then
    /// incomplete). Reads one word back; the persistent closest- and any-hit casts of
    /// [`RayCaster`] only (other batches pass).
    pub fn check_complete(&self, ctx: &GpuContext) -> Result<()> {
        let Some(offset) = self.flag else {
            return Ok(());
        };
        let words: Vec<u32> = ctx.read_buffer_range(&self.out, offset, 4)?;
        check_flag(words.first().copied())
    }
}

impl RayCaster {
    /// Creates the caster. Its pipelines are built on first use, for each kind of cast and
    /// each scene depth ([`crate::bvh::shader_stack_size`]).
    pub fn new(ctx: &GpuContext) -> Result<Self> {
        let layout = ctx
            .device
            .create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
                label: Some("cast"),
                entries: &cast_layout_entries(storage_texture_entry(1)),
            });
        Ok(RayCaster {
            pipelines: Default::default(),
            layout,
            ctx: ctx.clone(),
        })
    }

    /// The pipeline of `kind` for `scene`, built on first use.
    fn pipeline(&self, kind: CastKind, scene: &SceneBuffers) -> Result<wgpu::ComputePipeline> {
        let size = stack_size(scene);
        let mut built = self.pipelines.lock().unwrap_or_else(|e| e.into_inner());
        if let Some((_, p)) = built.iter().find(|(k, _)| *k == (kind, size.1)) {
            return Ok(p.clone());
        }
        let name = match kind {
            CastKind::Closest => "cast_closest",
            CastKind::Any => "cast_any",
            CastKind::Spawn => "cast_spawn",
        };
        let layouts = [&scene.layout, &self.layout];
        let variant = Variant {
            aliases: &[],
            sizes: &[size],
            without: &[],
        };
        let p = kernel_pipeline_from(&self.ctx, name, &layouts, &[], variant)?;
        built.push(((kind, size.1), p.clone()));
        Ok(p)
    }

    /// Uploads `rays` for casts of `kind` (for [`CastKind::Spawn`], rays come in pairs: the
    /// primary ray, then one whose direction is the spawned ray's).
    pub fn upload(&self, kind: CastKind, rays: &[GpuRay]) -> Result<RayBatch> {
        let count = match kind {
            CastKind::Spawn => rays.len() / 2,
            _ => rays.len(),
        };
        let count = u32::try_from(count)
            .map_err(|_| Error::InvalidConfig(format!("{} rays: too many", rays.len())))?;
        // Bytes per ray of the output, and for closest and any hit the word of the slot after
        // the rays' that flags a cast cut short (CUT_SHORT): the Hit's prim, the occlusion word.
        let (slot, flag_word) = match kind {
            CastKind::Closest => (16, Some(4)),
            CastKind::Any => (4, Some(0)),
            CastKind::Spawn => (32, None),
        };
        let slots = u64::from(count) + u64::from(flag_word.is_some());
        let out_bytes = (slots * slot).max(16);
        let flag = flag_word.map(|w| u64::from(count) * slot + w);
        self.ctx.check_binding("ray output", out_bytes)?;
        let invocations = match kind {
            CastKind::Closest | CastKind::Any => persistent_invocations(&self.ctx, count),
            _ => count,
        };
        let bufs = cast_buffers(&self.ctx, "cast", count, invocations, out_bytes)?;
        // Two texels per ray (shaders/shared/cast_rays.wgsl).
        let texels: Vec<[u32; 4]> = bytemuck::cast_slice(rays).to_vec();
        let extent = scene_buffers::texel_extent(&self.ctx, "the rays", texels.len())?;
        let ray_texture = scene_buffers::texel_texture(&self.ctx, "rays", texels, extent)?;
        let view = ray_texture.create_view(&Default::default());
        let bind_group = self
            .ctx
            .device
            .create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some("cast"),
                layout: &self.layout,
                entries: &bufs.entries(wgpu::BindingResource::TextureView(&view)),
            });
        let (out, grid) = (bufs.out, bufs.grid);
        Ok(RayBatch {
            kind,
            flag,
            out,
            bind_group,
            grid,
        })
    }

    /// Records and submits `repeats` casts of `batch`, then waits. Returns the wall time of the
    /// submission in seconds.
    pub fn run(&self, scene: &SceneBuffers, batch: &RayBatch, repeats: u32) -> Result<f64> {
        Ok(self.run_timed(scene, batch, repeats)?.0)
    }

    /// [`RayCaster::run`], also returning the GPU time of the casts from timestamp queries
    /// (`None` where the adapter has no TIMESTAMP_QUERY).
    pub fn run_timed(
        &self,
        scene: &SceneBuffers,
        batch: &RayBatch,
        repeats: u32,
    ) -> Result<(f64, Option<f64>)> {
        let pipeline = self.pipeline(batch.kind, scene)?;
        let mut profiler = super::profile::Profiler::new(&self.ctx, repeats.max(1));
        let mut enc = self.ctx.device.create_command_encoder(&Default::default());
        for _ in 0..repeats {
            let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                label: Some("cast"),
                timestamp_writes: profiler.as_mut().and_then(|p| p.writes("cast")),
            });
            pass.set_pipeline(&pipeline);
            pass.set_bind_group(0, &scene.bind_group, &[]);
            pass.set_bind_group(1, &batch.bind_group, &[]);
            pass.dispatch_workgroups(batch.grid.0, batch.grid.1, 1);
        }
        if let Some(p) = &profiler {
            p.resolve(&mut enc);
        }
        let start = std::time::Instant::now();
        self.ctx.queue.submit([enc.finish()]);
        self.ctx.wait()?;
        let wall = start.elapsed().as_secs_f64();
        let gpu = match profiler.as_mut() {
            Some(p) => {
                pollster::block_on(p.collect(&self.ctx))?;
                Some(p.totals.iter().map(|(_, t)| t).sum())
            }
            None => None,
        };
        Ok((wall, gpu))
    }

    /// Closest hits of `rays`. [`Error::LoopLimit`] if the driver's loop limit cut the cast
    /// short (see [`RayBatch::check_complete`]).
    pub fn closest(&self, scene: &SceneBuffers, rays: &[GpuRay]) -> Result<Vec<GpuHit>> {
        let batch = self.upload(CastKind::Closest, rays)?;
        self.run(scene, &batch, 1)?;
        let mut v: Vec<GpuHit> = self.ctx.read_buffer(&batch.out)?;
        check_flag(v.get(rays.len()).map(|h| h.prim))?;
        v.truncate(rays.len());
        Ok(v)
    }

    /// Whether each ray is blocked over its (t_min, t_max). [`Error::LoopLimit`] if the
    /// driver's loop limit cut the cast short.
    pub fn any(&self, scene: &SceneBuffers, rays: &[GpuRay]) -> Result<Vec<bool>> {
        let batch = self.upload(CastKind::Any, rays)?;
        self.run(scene, &batch, 1)?;
        let v: Vec<u32> = self.ctx.read_buffer(&batch.out)?;
        check_flag(v.get(rays.len()).copied())?;
        Ok(v.into_iter().take(rays.len()).map(|o| o != 0).collect())
    }

    /// For each (primary, spawn-direction) pair: the primary hit and the hit of the ray
    /// spawned from it with the offset of `offset_ray_origin` (the self-intersection test).
    pub fn spawn(&self, scene: &SceneBuffers, pairs: &[GpuRay]) -> Result<Vec<[GpuHit; 2]>> {
        let batch = self.upload(CastKind::Spawn, pairs)?;
        self.run(scene, &batch, 1)?;
        let v: Vec<[GpuHit; 2]> = self.ctx.read_buffer(&batch.out)?;
        Ok(v.into_iter().take(pairs.len() / 2).collect())
    }
}

/// Bindings 0–2 of the cast kernels' group 1: parameters, `rays` (a texture for [`RayCaster`],
/// a buffer for the bench's textbook caster), output.
fn cast_layout_entries(rays: wgpu::BindGroupLayoutEntry) -> [wgpu::BindGroupLayoutEntry; 3] {
    [uniform_entry(0), rays, storage_entry(2, false)]
}

/// The buffers of one cast dispatch (bindings 0 and 2 of the cast kernels; the rays, binding 1,
/// are a texture for [`RayCaster`] and a buffer for the bench's textbook caster): its parameters for
/// `invocations` invocations over `count` rays, an output of `out_bytes`, and the dispatch
/// grid.
struct CastBuffers {
    params: wgpu::Buffer,
    out: wgpu::Buffer,
    grid: (u32, u32),
}

impl CastBuffers {
    fn entries<'a>(&'a self, rays: wgpu::BindingResource<'a>) -> [wgpu::BindGroupEntry<'a>; 3] {
        [
            wgpu::BindGroupEntry {
                binding: 0,
                resource: self.params.as_entire_binding(),
            },
            wgpu::BindGroupEntry {
                binding: 1,
                resource: rays,
            },
            wgpu::BindGroupEntry {
                binding: 2,
                resource: self.out.as_entire_binding(),
            },
        ]
    }
}

fn cast_buffers(
    ctx: &GpuContext,
    label: &str,
    count: u32,
    invocations: u32,
    out_bytes: u64,
) -> Result<CastBuffers> {
    let (gx, gy, pitch) = grid_2d(ctx, invocations, CAST_WORKGROUP);
    let params = GpuCastParams {
        count,
        row_pitch: pitch,
        stride: pitch * gy,
        pad1: 0,
    };
    let (params, out) = ctx.scoped(|| {
        let p = ctx
            .device
            .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some(label),
                contents: bytemuck::bytes_of(&params),
                usage: wgpu::BufferUsages::UNIFORM,
            });
        let o = ctx.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some(label),
            size: out_bytes,
            usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC,
            mapped_at_creation: false,
        });
        (p, o)
    })?;
    Ok(CastBuffers {
        params,
        out,
        grid: (gx, gy),
    })
}
