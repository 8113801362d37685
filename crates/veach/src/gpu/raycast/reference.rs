//! The textbook traversal that `veach bench` measures [`RayCaster`](super::RayCaster) against
//! (the `bench-reference` feature): not part of the renderer.

use super::super::{kernel_pipeline_with, storage_buffer, storage_entry};
use super::{CastKind, GpuContext, GpuHit, GpuRay, RayBatch, cast_buffers, cast_layout_entries};
use crate::error::{Error, Result};

/// The textbook traversal that `veach bench` measures [`RayCaster`](super::RayCaster) against in the same run
/// (`shaders/bench/bench_reference_closest.wgsl`): one ray per invocation, the BVH's nodes
/// and triangles in storage buffers, leaf triangles intersected in a loop within the node's
/// iteration. Closest hit only.
pub struct ReferenceCaster {
    ctx: GpuContext,
    layout: wgpu::BindGroupLayout,
    pipeline: wgpu::ComputePipeline,
    empty_group: wgpu::BindGroup,
    nodes: wgpu::Buffer,
    triangles: wgpu::Buffer,
}

impl ReferenceCaster {
    /// Uploads `bvh`'s binary tree as storage buffers and builds the pipeline; `bvh` must come
    /// from [`crate::bvh::Bvh::build_with_binary_tree`].
    pub fn new(ctx: &GpuContext, bvh: &crate::bvh::Bvh) -> Result<Self> {
        if bvh.nodes.is_empty() {
            return Err(Error::InvalidConfig(
                "the textbook kernel needs the binary tree: build with Bvh::build_with_binary_tree"
                    .into(),
            ));
        }
        let mut entries = cast_layout_entries(storage_entry(1, true)).to_vec();
        entries.extend([storage_entry(3, true), storage_entry(4, true)]);
        let layout = ctx
            .device
            .create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
                label: Some("reference cast"),
                entries: &entries,
            });
        // The kernel reads no scene binding; group 0 is an empty layout.
        let empty = ctx
            .device
            .create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
                label: Some("empty"),
                entries: &[],
            });
        let pipeline =
            kernel_pipeline_with(ctx, "bench_reference_closest", &[&empty, &layout], &[])?;
        let empty_group = ctx.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("empty"),
            layout: &empty,
            entries: &[],
        });
        Ok(ReferenceCaster {
            empty_group,
            nodes: storage_buffer(ctx, "reference BVH nodes", &bvh.nodes)?,
            triangles: storage_buffer(ctx, "reference BVH triangles", &bvh.triangles)?,
            ctx: ctx.clone(),
            layout,
            pipeline,
        })
    }

    /// Uploads `rays` for closest-hit casts with the textbook kernel.
    pub fn upload(&self, rays: &[GpuRay]) -> Result<RayBatch> {
        let count = u32::try_from(rays.len())
            .map_err(|_| Error::InvalidConfig(format!("{} rays: too many", rays.len())))?;
        let out_bytes = (u64::from(count) * 16).max(16);
        self.ctx.check_binding("ray output", out_bytes)?;
        let bufs = cast_buffers(&self.ctx, "reference cast", count, count, out_bytes)?;
        let rays = storage_buffer(&self.ctx, "rays", rays)?;
        let mut entries = bufs.entries(rays.as_entire_binding()).to_vec();
        entries.push(wgpu::BindGroupEntry {
            binding: 3,
            resource: self.nodes.as_entire_binding(),
        });
        entries.push(wgpu::BindGroupEntry {
            binding: 4,
            resource: self.triangles.as_entire_binding(),
        });
        let bind_group = self
            .ctx
            .device
            .create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some("reference cast"),
                layout: &self.layout,
                entries: &entries,
            });
        Ok(RayBatch {
            kind: CastKind::Closest,
            flag: None,
            out: bufs.out,
            bind_group,
            grid: bufs.grid,
        })
    }

    /// Records and submits `repeats` casts of `batch` (from [`ReferenceCaster::upload`]), then
    /// waits. Returns the wall time of the submission in seconds.
    pub fn run(&self, batch: &RayBatch, repeats: u32) -> Result<f64> {
        let mut enc = self.ctx.device.create_command_encoder(&Default::default());
        for _ in 0..repeats.max(1) {
            let mut pass = enc.begin_compute_pass(&Default::default());
            pass.set_pipeline(&self.pipeline);
            pass.set_bind_group(0, &self.empty_group, &[]);
            pass.set_bind_group(1, &batch.bind_group, &[]);
            pass.dispatch_workgroups(batch.grid.0, batch.grid.1, 1);
        }
        let start = std::time::Instant::now();
        self.ctx.queue.submit([enc.finish()]);
        self.ctx.wait()?;
        Ok(start.elapsed().as_secs_f64())
    }

    /// Closest hits of `rays`.
    pub fn closest(&self, rays: &[GpuRay]) -> Result<Vec<GpuHit>> {
        let batch = self.upload(rays)?;
        self.run(&batch, 1)?;
        let mut hits: Vec<GpuHit> = self.ctx.read_buffer(&batch.out)?;
        hits.truncate(rays.len());
        Ok(hits)
    }
}
