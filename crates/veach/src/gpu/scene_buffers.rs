//! The scene on the GPU: one upload, one bind group (group 0) shared by all kernels.

use super::layout::GpuMaterial;
use super::{GpuContext, storage_buffer, storage_entry};
use crate::bvh::{Bvh, BvhStats};
use crate::error::Result;
use crate::scene::Scene;

/// GPU buffers of a scene's geometry and BVH, and the bind group (group 0) over them:
/// binding 0 BVH nodes, 1 leaf-ordered triangles, 2 per-triangle (i0, i1, i2, material),
/// 3 vertex positions, 4 vertex normals, 5 materials.
pub struct SceneBuffers {
    /// BVH nodes.
    pub nodes: wgpu::Buffer,
    /// Leaf-ordered triangles.
    pub triangles: wgpu::Buffer,
    /// Per-triangle indices and material.
    pub indices: wgpu::Buffer,
    /// Vertex positions (vec4).
    pub positions: wgpu::Buffer,
    /// Vertex normals (vec4).
    pub normals: wgpu::Buffer,
    /// Materials.
    pub materials: wgpu::Buffer,
    /// Layout of group 0.
    pub layout: wgpu::BindGroupLayout,
    /// Group 0.
    pub bind_group: wgpu::BindGroup,
    /// The BVH's statistics.
    pub bvh_stats: BvhStats,
    /// Bytes uploaded.
    pub bytes: u64,
}

impl SceneBuffers {
    /// The layout of group 0 (the same for every scene).
    pub fn bind_group_layout(ctx: &GpuContext) -> wgpu::BindGroupLayout {
        ctx.device
            .create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
                label: Some("scene"),
                entries: &(0..6).map(|b| storage_entry(b, true)).collect::<Vec<_>>(),
            })
    }

    /// Builds the BVH of `scene` and uploads everything.
    pub fn new(ctx: &GpuContext, scene: &Scene) -> Result<Self> {
        let bvh = Bvh::build(&scene.positions, &scene.triangles);
        log::info!(
            "BVH: {} triangles, {} nodes, depth {}, SAH cost {:.1}, built in {:.3} s",
            bvh.stats.triangles,
            bvh.stats.nodes,
            bvh.stats.depth,
            bvh.stats.sah_cost,
            bvh.stats.build_seconds
        );
        Self::from_bvh(ctx, scene, bvh)
    }

    /// Uploads `scene` with an already built BVH.
    pub fn from_bvh(ctx: &GpuContext, scene: &Scene, bvh: Bvh) -> Result<Self> {
        let indices: Vec<[u32; 4]> = scene
            .triangles
            .iter()
            .zip(&scene.triangle_materials)
            .map(|(t, &m)| [t[0], t[1], t[2], m])
            .collect();
        let positions: Vec<[f32; 4]> = scene
            .positions
            .iter()
            .map(|p| [p.x, p.y, p.z, 1.0])
            .collect();
        let normals: Vec<[f32; 4]> = scene.normals.iter().map(|n| [n.x, n.y, n.z, 0.0]).collect();
        let nodes = storage_buffer(ctx, "BVH nodes", &bvh.nodes)?;
        let triangles = storage_buffer(ctx, "BVH triangles", &bvh.triangles)?;
        let indices_buf = storage_buffer(ctx, "triangle indices", &indices)?;
        let positions_buf = storage_buffer(ctx, "vertex positions", &positions)?;
        let normals_buf = storage_buffer(ctx, "vertex normals", &normals)?;
        let gpu_materials: Vec<GpuMaterial> =
            scene.materials.iter().map(GpuMaterial::from).collect();
        let materials = storage_buffer(ctx, "materials", &gpu_materials)?;
        let all = [
            &nodes,
            &triangles,
            &indices_buf,
            &positions_buf,
            &normals_buf,
            &materials,
        ];
        let bytes = all.iter().map(|b| b.size()).sum();
        let layout = Self::bind_group_layout(ctx);
        let bind_group = ctx.scoped(|| {
            ctx.device.create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some("scene"),
                layout: &layout,
                entries: &all
                    .iter()
                    .enumerate()
                    .map(|(i, b)| wgpu::BindGroupEntry {
                        binding: i as u32,
                        resource: b.as_entire_binding(),
                    })
                    .collect::<Vec<_>>(),
            })
        })?;
        Ok(SceneBuffers {
            nodes,
            triangles,
            indices: indices_buf,
            positions: positions_buf,
            normals: normals_buf,
            materials,
            layout,
            bind_group,
            bvh_stats: bvh.stats,
            bytes,
        })
    }
}
