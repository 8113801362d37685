//! The scene on the GPU: one upload, one bind group (group 0) shared by all kernels.

use super::layout::{GpuLight, GpuMaterial, light_kind};
use super::{GpuContext, storage_buffer, storage_entry};
use crate::bvh::{Bvh, BvhStats};
use crate::error::Result;
use crate::scene::PunctualLight;
use crate::scene::Scene;

/// GPU buffers of a scene's geometry and BVH, and the bind group (group 0) over them:
/// binding 0 BVH nodes, 1 leaf-ordered triangles (9: those past the first binding), 2
/// per-triangle (i0, i1, i2, material),
/// 3 vertex positions, 4 vertex normals, 5 materials, 6 lights, 7 the lights' pick CDF,
/// 8 per-triangle light index.
pub struct SceneBuffers {
    /// BVH nodes.
    pub nodes: wgpu::Buffer,
    /// Leaf-ordered triangles (the first binding's share).
    pub triangles: wgpu::Buffer,
    /// Leaf-ordered triangles past the first binding (a dummy when they fit in one).
    pub triangles_hi: wgpu::Buffer,
    /// Whether the triangles span both bindings (the `SPLIT_TRIANGLES` pipeline constant of
    /// every kernel that traces rays in this scene).
    pub triangles_split: bool,
    /// Per-triangle indices and material.
    pub indices: wgpu::Buffer,
    /// Vertex positions (vec4).
    pub positions: wgpu::Buffer,
    /// Vertex normals (vec4).
    pub normals: wgpu::Buffer,
    /// Materials.
    pub materials: wgpu::Buffer,
    /// Lights.
    pub lights: wgpu::Buffer,
    /// Number of lights.
    pub light_count: u32,
    /// What the scene holds, for kernel specialisation.
    pub features: SceneFeatures,
    /// Layout of group 0.
    pub layout: wgpu::BindGroupLayout,
    /// Group 0.
    pub bind_group: wgpu::BindGroup,
    /// The BVH's statistics.
    pub bvh_stats: BvhStats,
    /// Bytes uploaded.
    pub bytes: u64,
    _memory: crate::gpu::MemoryReservation,
}

/// Scenes with at most this many triangles trace with leaves intersected inline
/// (`INLINE_LEAVES` in `shaders/shared/scene.wgsl`); larger ones one node or one triangle per
/// iteration. Measured on lavapipe: the Cornell box (36 triangles) costs 22% more instructions
/// per vpl pass with one triangle per iteration (callgrind), while a 10k-triangle sphere field
/// casts incoherent rays about 1.5× faster with it; the crossover lies between, and 1024 is
/// an estimate, not a measured optimum.
pub const INLINE_LEAVES_MAX_TRIANGLES: usize = 1024;

impl SceneBuffers {
    /// Whether kernels for this scene use the inline-leaf traversal
    /// ([`INLINE_LEAVES_MAX_TRIANGLES`]).
    pub fn inline_leaves(&self) -> bool {
        self.bvh_stats.triangles <= INLINE_LEAVES_MAX_TRIANGLES
    }

    /// The layout of group 0 (the same for every scene).
    pub fn bind_group_layout(ctx: &GpuContext) -> wgpu::BindGroupLayout {
        ctx.device
            .create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
                label: Some("scene"),
                entries: &(0..10).map(|b| storage_entry(b, true)).collect::<Vec<_>>(),
            })
    }

    /// Builds the BVH of `scene` and uploads everything.
    pub fn new(ctx: &GpuContext, scene: &Scene) -> Result<Self> {
        validate_shading_inputs(scene)?;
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
        let table = LightTable::new(scene);
        // Triangles beyond one storage binding go on in a second one (binding 9); the first
        // then holds a multiple of 16 triangles (768 bytes), so that it has no padding and
        // its arrayLength is the split point (shaders/shared/scene.wgsl).
        let tri_size = std::mem::size_of::<crate::gpu::layout::GpuTriangle>() as u64;
        let per_binding = (ctx.limits.max_storage_buffer_binding_size / (16 * tri_size)) * 16;
        let split = if (bvh.triangles.len() as u64) <= per_binding {
            bvh.triangles.len()
        } else {
            per_binding as usize
        };
        let (lo, hi) = bvh.triangles.split_at(split);
        // Everything below, reserved before any of it is allocated (storage_buffer makes
        // buffers of at least 256 bytes, otherwise of their contents' size).
        let sized = |bytes: usize| (bytes as u64).max(256);
        let need = sized(std::mem::size_of_val(&bvh.nodes[..]))
            + sized(std::mem::size_of_val(lo))
            + sized(std::mem::size_of_val(hi))
            + sized(indices.len() * 16)
            + sized(positions.len() * 16)
            + sized(normals.len() * 16)
            + sized(scene.materials.len() * std::mem::size_of::<GpuMaterial>())
            + sized(std::mem::size_of_val(&table.lights[..]))
            + sized(table.cdf.len() * 4)
            + sized(table.triangle_lights.len() * 4);
        let memory = ctx.reserve_memory("the scene's buffers", need)?;
        let nodes = storage_buffer(ctx, "BVH nodes", &bvh.nodes)?;
        if !hi.is_empty() {
            log::info!(
                "BVH triangles: {} in the first binding, {} in the second",
                lo.len(),
                hi.len()
            );
        }
        let triangles = storage_buffer(ctx, "BVH triangles", lo)?;
        let triangles_hi = storage_buffer(ctx, "BVH triangles past the first binding", hi)?;
        let indices_buf = storage_buffer(ctx, "triangle indices", &indices)?;
        let positions_buf = storage_buffer(ctx, "vertex positions", &positions)?;
        let normals_buf = storage_buffer(ctx, "vertex normals", &normals)?;
        let gpu_materials: Vec<GpuMaterial> =
            scene.materials.iter().map(GpuMaterial::from).collect();
        let materials = storage_buffer(ctx, "materials", &gpu_materials)?;
        let lights = storage_buffer(ctx, "lights", &table.lights)?;
        let light_cdf = storage_buffer(ctx, "light CDF", &table.cdf)?;
        let triangle_lights = storage_buffer(ctx, "triangle lights", &table.triangle_lights)?;
        let all = [
            &nodes,
            &triangles,
            &indices_buf,
            &positions_buf,
            &normals_buf,
            &materials,
            &lights,
            &light_cdf,
            &triangle_lights,
            &triangles_hi,
        ];
        debug_assert_eq!(all.iter().map(|b| b.size()).sum::<u64>(), memory.bytes());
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
            triangles_hi,
            triangles_split: split < bvh.triangles.len(),
            indices: indices_buf,
            positions: positions_buf,
            normals: normals_buf,
            materials,
            lights,
            light_count: table.lights.len() as u32,
            features: SceneFeatures::of(scene),
            layout,
            bind_group,
            bvh_stats: bvh.stats,
            bytes: memory.bytes(),
            _memory: memory,
        })
    }
}

/// What a scene holds that kernels can be specialised on.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct SceneFeatures {
    /// Some material transmits (glass).
    pub transmission: bool,
    /// There are punctual (delta) lights.
    pub punctual_lights: bool,
}

impl SceneFeatures {
    /// The features of `scene`.
    pub fn of(scene: &Scene) -> Self {
        SceneFeatures {
            transmission: scene.materials.iter().any(|m| m.is_transmissive()),
            punctual_lights: !scene.lights.is_empty(),
        }
    }
}

/// The lights of a scene as uploaded: one table of emissive triangles and punctual lights
/// with pick probabilities proportional to their power, the CDF over it, and each
/// triangle's light index.
pub struct LightTable {
    /// Lights.
    pub lights: Vec<GpuLight>,
    /// Inclusive prefix sums of the pick probabilities.
    pub cdf: Vec<f32>,
    /// Per triangle, its light index or `u32::MAX`.
    pub triangle_lights: Vec<u32>,
    /// Total emitted power (mean over RGB), in watts.
    pub total_power: f64,
}

fn mean(v: glam::Vec3) -> f32 {
    (v.x + v.y + v.z) / 3.0
}

impl LightTable {
    /// Builds the table. Power per light (mean over RGB): triangles Le·A·π (×2 double-sided),
    /// point lights 4π·I, spot lights 2π(1 − (cos θi + cos θo)/2)·I, directional lights
    /// π r²·E with r the scene's bounding radius.
    pub fn new(scene: &Scene) -> Self {
        let (lo, hi) = scene
            .bounds()
            .unwrap_or((glam::Vec3::ZERO, glam::Vec3::ZERO));
        let center = (lo + hi) * 0.5;
        let radius = ((hi - lo).length() * 0.5).max(1e-3);
        let mut lights = Vec::new();
        let mut power = Vec::new();
        let mut triangle_lights = vec![u32::MAX; scene.triangles.len()];
        for e in scene.emissive_triangles() {
            let m = &scene.materials[scene.triangle_materials[e.triangle as usize] as usize];
            let le = m.emission();
            triangle_lights[e.triangle as usize] = lights.len() as u32;
            lights.push(GpuLight {
                kind: light_kind::TRIANGLE,
                triangle: e.triangle,
                pick_pdf: 0.0,
                area: e.area,
                position: [0.0; 4],
                direction: [0.0; 4],
                emission: [le.x, le.y, le.z, if m.double_sided { 1.0 } else { 0.0 }],
            });
            power.push(f64::from(mean(e.power)));
        }
        for l in &scene.lights {
            let (gpu, p) = match *l {
                PunctualLight::Point {
                    position,
                    intensity,
                } => (
                    GpuLight {
                        kind: light_kind::POINT,
                        triangle: 0,
                        pick_pdf: 0.0,
                        area: 0.0,
                        position: [position.x, position.y, position.z, 1.0],
                        direction: [0.0; 4],
                        emission: [intensity.x, intensity.y, intensity.z, 0.0],
                    },
                    4.0 * std::f32::consts::PI * mean(intensity),
                ),
                PunctualLight::Spot {
                    position,
                    direction,
                    intensity,
                    inner_cone,
                    outer_cone,
                } => {
                    let (ci, co) = (inner_cone.cos(), outer_cone.cos());
                    (
                        GpuLight {
                            kind: light_kind::SPOT,
                            triangle: 0,
                            pick_pdf: 0.0,
                            area: 0.0,
                            position: [position.x, position.y, position.z, 1.0],
                            direction: [direction.x, direction.y, direction.z, co],
                            emission: [intensity.x, intensity.y, intensity.z, ci],
                        },
                        std::f32::consts::TAU * (1.0 - 0.5 * (ci + co)) * mean(intensity),
                    )
                }
                PunctualLight::Directional {
                    direction,
                    irradiance,
                } => (
                    GpuLight {
                        kind: light_kind::DIRECTIONAL,
                        triangle: 0,
                        pick_pdf: 0.0,
                        area: radius,
                        position: [center.x, center.y, center.z, 1.0],
                        direction: [direction.x, direction.y, direction.z, 0.0],
                        emission: [irradiance.x, irradiance.y, irradiance.z, 0.0],
                    },
                    std::f32::consts::PI * radius * radius * mean(irradiance),
                ),
            };
            lights.push(gpu);
            power.push(f64::from(p.max(0.0)));
        }
        let total: f64 = power.iter().sum();
        let mut cdf = Vec::with_capacity(lights.len());
        let mut acc = 0.0f64;
        for (l, p) in lights.iter_mut().zip(&power) {
            let pdf = if total > 0.0 {
                p / total
            } else {
                1.0 / power.len() as f64
            };
            l.pick_pdf = pdf as f32;
            acc += pdf;
            cdf.push(acc as f32);
        }
        if let Some(last) = cdf.last_mut() {
            *last = 1.0;
        }
        LightTable {
            lights,
            cdf,
            triangle_lights,
            total_power: total,
        }
    }
}

/// Materials and punctual lights (a scene built in code is not checked by the importer): every
/// number finite, colours and emission non-negative, so that no NaN starts on the GPU.
fn validate_shading_inputs(scene: &Scene) -> Result<()> {
    use crate::error::Error;
    use crate::scene::PunctualLight;
    let finite3 = |v: glam::Vec3| v.is_finite();
    for (i, m) in scene.materials.iter().enumerate() {
        let what = || {
            format!(
                "material {i}{}",
                m.name
                    .as_ref()
                    .map(|n| format!(" {n:?}"))
                    .unwrap_or_default()
            )
        };
        let scalars = [
            m.metallic,
            m.roughness,
            m.emissive_strength,
            m.ior,
            m.specular_factor,
            m.transmission,
        ];
        if !scalars.iter().all(|x| x.is_finite())
            || !finite3(m.base_color)
            || !finite3(m.emissive_factor)
            || !finite3(m.specular_color)
        {
            return Err(Error::invalid(what(), "a parameter is NaN or infinite"));
        }
        if m.base_color.min_element() < 0.0
            || m.emission().min_element() < 0.0
            || m.specular_color.min_element() < 0.0
            || !m.emission().is_finite()
        {
            return Err(Error::invalid(
                what(),
                "colours and emitted radiance must be finite and non-negative",
            ));
        }
    }
    for (i, l) in scene.lights.iter().enumerate() {
        let ok = match *l {
            PunctualLight::Point {
                position,
                intensity,
            } => finite3(position) && finite3(intensity) && intensity.min_element() >= 0.0,
            PunctualLight::Spot {
                position,
                direction,
                intensity,
                inner_cone,
                outer_cone,
            } => {
                finite3(position)
                    && finite3(direction)
                    && direction.length_squared() > 0.0
                    && finite3(intensity)
                    && intensity.min_element() >= 0.0
                    && inner_cone.is_finite()
                    && outer_cone.is_finite()
            }
            PunctualLight::Directional {
                direction,
                irradiance,
            } => {
                finite3(direction)
                    && direction.length_squared() > 0.0
                    && finite3(irradiance)
                    && irradiance.min_element() >= 0.0
            }
        };
        if !ok {
            return Err(Error::invalid(
                format!("punctual light {i}"),
                "position, direction and intensity must be finite (intensity non-negative, direction non-zero)",
            ));
        }
    }
    Ok(())
}
