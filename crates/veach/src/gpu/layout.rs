//! Rust mirrors of the GPU structs. Each is `#[repr(C)]` + `Pod`, uses no `vec3` (its padding
//! would differ between Rust and WGSL), and has the same field names as its WGSL declaration; [`all_layouts`] lists their sizes
//! and offsets so a test can check them against naga's reflection of the WGSL source.

use bytemuck::{Pod, Zeroable};
use glam::Vec3;

pub use crate::bvh::nodes::{GpuBvhNode, GpuTriangle, GpuWideNode, WIDE};

/// A ray (WGSL `Ray`): `origin.w` is t_min, `direction.w` is t_max.
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable, PartialEq)]
pub struct GpuRay {
    /// Origin and t_min.
    pub origin: [f32; 4],
    /// Direction (need not be unit length) and t_max.
    pub direction: [f32; 4],
}

impl GpuRay {
    /// A ray over `[tmin, tmax]`.
    pub fn new(origin: Vec3, direction: Vec3, tmin: f32, tmax: f32) -> Self {
        GpuRay {
            origin: [origin.x, origin.y, origin.z, tmin],
            direction: [direction.x, direction.y, direction.z, tmax],
        }
    }
}

/// A closest-hit result (WGSL `Hit`): `prim` is the original triangle index or
/// [`NO_HIT`]; `b1`, `b2` are the barycentric weights of vertices 1 and 2.
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable, PartialEq)]
pub struct GpuHit {
    /// Ray parameter of the hit.
    pub t: f32,
    /// Original triangle index, or [`NO_HIT`].
    pub prim: u32,
    /// Barycentric weight of vertex 1.
    pub b1: f32,
    /// Barycentric weight of vertex 2.
    pub b2: f32,
}

/// `GpuHit::prim` of a ray that hit nothing.
pub const NO_HIT: u32 = u32::MAX;

/// Parameters of a ray-casting dispatch (WGSL `CastParams`).
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable, PartialEq)]
pub struct GpuCastParams {
    /// Number of rays.
    pub count: u32,
    /// Invocations per row of the 2D dispatch grid (workgroups × workgroup size in x).
    pub row_pitch: u32,
    /// Invocations of a persistent dispatch (each casts rays i, i + stride, ...); unused by
    /// one-ray-per-invocation kernels.
    pub stride: u32,
    /// Unused.
    pub pad1: u32,
}

/// Where the sections of the scene's shading texture start, in texels (`ShadingInfo` in
/// `shaders/shared/scene.wgsl`; [`crate::gpu::scene_buffers::shading_texels`]).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, Pod, Zeroable)]
pub struct GpuShadingInfo {
    /// Triangle 0's (i0, i1, i2, material).
    pub triangles: u32,
    /// Material 0.
    pub materials: u32,
    /// Light 0.
    pub lights: u32,
    /// The lights' pick CDF, 4 per texel.
    pub light_cdf: u32,
    /// Each triangle's light index, 4 per texel.
    pub triangle_lights: u32,
    /// The environment light's index among the lights, or `u32::MAX` without one.
    pub environment: u32,
    /// Material 0's texture entry (1 texel each; `shaders/shared/textures.wgsl`).
    pub material_textures: u32,
    /// The texture slot records (2 texels each).
    pub texture_slots: u32,
    /// Texture 0's descriptor (1 texel each).
    pub textures: u32,
    /// Vertex 0's attributes (3 texels each: texture coordinates, tangent, colour).
    pub attributes: u32,
    /// Padding to 48 bytes.
    pub pad0: u32,
    /// Padding.
    pub pad1: u32,
}

/// A material (WGSL `Material` in `shaders/shared/material.wgsl`).
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable, PartialEq)]
pub struct GpuMaterial {
    /// rgb = baseColorFactor, w = metallicFactor.
    pub base_color: [f32; 4],
    /// rgb = emitted radiance, w = 1 if double-sided.
    pub emission: [f32; 4],
    /// rgb = specularColorFactor, w = specularFactor.
    pub specular: [f32; 4],
    /// x = roughness, y = ior, z = transmission, w = 1 if thin-walled.
    pub params: [f32; 4],
}

impl From<&crate::scene::Material> for GpuMaterial {
    fn from(m: &crate::scene::Material) -> Self {
        let e = m.emission();
        GpuMaterial {
            base_color: [m.base_color.x, m.base_color.y, m.base_color.z, m.metallic],
            emission: [e.x, e.y, e.z, if m.double_sided { 1.0 } else { 0.0 }],
            specular: [
                m.specular_color.x,
                m.specular_color.y,
                m.specular_color.z,
                m.specular_factor,
            ],
            params: [
                m.roughness,
                m.ior,
                m.transmission,
                if m.volume { 0.0 } else { 1.0 },
            ],
        }
    }
}

/// Light kinds of [`GpuLight::kind`].
pub mod light_kind {
    /// An emissive triangle.
    pub const TRIANGLE: u32 = 0;
    /// A point light.
    pub const POINT: u32 = 1;
    /// A spot light.
    pub const SPOT: u32 = 2;
    /// A directional light.
    pub const DIRECTIONAL: u32 = 3;
    /// The environment: `triangle` is the texel of its map (rgb radiance, w the conditional
    /// CDF within the row, [`crate::scene::environment::EnvironmentDistribution`]), `area` the
    /// scene's bounding radius, `position` the bounding sphere's centre with w = 1 / ∫
    /// luminance dω, `direction` = (cos, sin of the rotation, width, height as u32 bits),
    /// `emission.x` the first texel of the marginal CDF (u32 bits, 4 words per texel).
    pub const ENVIRONMENT: u32 = 4;
}

/// A light (WGSL `Light` in `shaders/shared/lights.wgsl`).
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable, PartialEq)]
pub struct GpuLight {
    /// One of [`light_kind`].
    pub kind: u32,
    /// For triangles, the triangle index.
    pub triangle: u32,
    /// Probability of choosing this light (by power).
    pub pick_pdf: f32,
    /// Triangle area, or for directional lights the radius of the scene's bounding sphere.
    pub area: f32,
    /// Position (point, spot) or the bounding sphere's centre (directional); w unused.
    pub position: [f32; 4],
    /// Unit direction the light points / travels along (spot, directional); w = cos of the
    /// outer cone angle (spot).
    pub direction: [f32; 4],
    /// Radiance (triangle), intensity (point, spot) or irradiance (directional); w = cos of the
    /// inner cone angle (spot) or 1 if double-sided (triangle).
    pub emission: [f32; 4],
}

/// Per-frame parameters of the integrators (WGSL `Frame` in `shaders/shared/frame.wgsl`).
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable, PartialEq)]
pub struct GpuFrame {
    /// Camera-to-world matrix, column-major.
    pub world_from_camera: [[f32; 4]; 4],
    /// World-to-camera matrix, column-major.
    pub camera_from_world: [[f32; 4]; 4],
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
    /// First pixel of this sub-pass (row-major index).
    pub pixel_offset: u32,
    /// Paths in this sub-pass.
    pub path_count: u32,
    /// Sample pass index.
    pub pass_index: u32,
    /// Seed of the render.
    pub seed: u32,
    /// Maximum path length in edges.
    pub max_depth: u32,
    /// Number of lights.
    pub light_count: u32,
    /// tan(yfov / 2).
    pub tan_half_fov: f32,
    /// width / height.
    pub aspect: f32,
    /// Light subpaths traced per sample pass over the whole image (the light tracing
    /// estimator's divisor; the pixel count).
    pub light_paths: u32,
    /// Techniques on (bit flags `TECHNIQUE_*`, defined in `integrators::plan::technique`).
    pub techniques: u32,
    /// Virtual point lights: the largest connection term kept (`f32::MAX`: no clamping).
    pub vpl_clamp: f32,
    /// Per-technique images up to this path length (0: none).
    pub technique_depth: u32,
    /// Where light subpaths store their vertices (`LIGHT_STORE_*`).
    pub light_store: u32,
    /// 1 if the film has AOVs, else 0.
    pub aovs: u32,
    /// 1 if the method splats (camera samples wait for the pass's splats), else 0.
    pub fold: u32,
    /// Vertex merging: the pass's merge radius (scene units).
    pub merge_radius: f32,
    /// Vertex merging: the hash grid's bucket count (a power of two ≥ 256; 0 without merging).
    pub grid_cells: u32,
    /// Which half of the queue binding is the current extension queue (the scheduler copies
    /// each bounce's parity here; 1 outside bounces).
    pub queue_parity: u32,
}

/// The wavefront's counters (WGSL `array<atomic<u32>, COUNTERS>`, indexed by the `COUNT_*`
/// constants, which are these fields' positions: `integrators::wavefront`).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, Pod, Zeroable, PartialEq)]
pub struct GpuCounters {
    /// The current extension queue's length.
    pub cur: u32,
    /// The next extension queue's length.
    pub next: u32,
    /// The shadow queue's length.
    pub shadow: u32,
    /// Extension rays traced.
    pub extension_rays: u32,
    /// Shadow rays traced.
    pub shadow_rays: u32,
    /// NaN/Inf samples discarded.
    pub nan_samples: u32,
    /// Paths ended by Russian roulette.
    pub russian_roulette: u32,
    /// Light vertices stored in a count (light vertex cache, virtual point lights).
    pub vpls: u32,
    /// The first virtual point light of the gather's chunk.
    pub gather: u32,
    /// Traversals (and gathers) that the driver's loop limit cut short.
    pub cut_short: u32,
    /// Padding.
    pub pad0: u32,
    /// Padding.
    pub pad1: u32,
}

impl GpuCounters {
    /// The number of counters.
    pub const COUNT: usize = std::mem::size_of::<GpuCounters>() / 4;
}

/// A stored light subpath vertex (WGSL `LightVertex` in `shaders/shared/bpt.wgsl`).
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable, PartialEq)]
pub struct GpuLightVertex {
    /// xyz = position, w = material index (u32 bits).
    pub position: [f32; 4],
    /// xyz = shading normal (on the geometric normal's side), w = dVCM.
    pub normal: [f32; 4],
    /// xyz = geometric normal, w = dVC.
    pub geo_normal: [f32; 4],
    /// xyz = unit direction towards the previous vertex, w = path length in edges from the
    /// light (u32 bits).
    pub wo: [f32; 4],
    /// rgb = throughput of the light subpath up to this vertex, w unused.
    pub throughput: [f32; 4],
}

/// The state of one path in flight (WGSL `PathState` in `shaders/shared/path.wgsl`).
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable, PartialEq)]
pub struct GpuPathState {
    /// rgb = path throughput; w = the product of η² over a camera subpath's refractions,
    /// which Russian roulette divides out (light subpaths: unused).
    pub throughput: [f32; 4],
    /// rgb = radiance gathered so far, w unused.
    pub radiance: [f32; 4],
    /// The pixel (camera subpaths) or slot (light subpaths) of the path.
    pub pixel: u32,
    /// Bounces so far.
    pub bounce: u32,
    /// `PATH_*` flags.
    pub flags: u32,
    /// The random number generator's state.
    pub rng: u32,
}

/// A path slot's MIS quantities and light-subpath bookkeeping (WGSL `PathMis` in
/// `shaders/shared/bpt.wgsl`).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, Pod, Zeroable, PartialEq)]
pub struct GpuPathMis {
    /// dVCM after the subpath's last hit or scatter.
    pub dvcm: f32,
    /// dVC after the subpath's last hit or scatter.
    pub dvc: f32,
    /// Light vertices the slot's light subpath stored.
    pub stored: u32,
    /// `LIGHT_PATH_*` flags of the slot's light subpath.
    pub light_flags: u32,
}

/// A queued shadow ray (WGSL `ShadowRay`): the unoccluded contribution is added to the
/// path's radiance if nothing blocks the ray.
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable, PartialEq)]
pub struct GpuShadowRay {
    /// The ray.
    pub ray: GpuRay,
    /// rgb = contribution, w = path index (u32 bits).
    pub contribution: [f32; 4],
    /// With per-technique images: x = MIS weight, y = technique tag (u32 bits).
    pub extra: [f32; 4],
}

/// A path slot of the wavefront (WGSL `PathSlot` in `shaders/shared/path.wgsl`): the path's
/// state, its next ray and that ray's closest hit, one binding.
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable, PartialEq)]
pub struct GpuPathSlot {
    /// The path's state.
    pub state: GpuPathState,
    /// Its next ray.
    pub ray: GpuRay,
    /// The ray's closest hit.
    pub hit: GpuHit,
}

/// A struct's size and field offsets as Rust lays it out.
#[derive(Clone, Debug)]
pub struct StructLayout {
    /// The WGSL struct name.
    pub wgsl_name: &'static str,
    /// `size_of` the Rust struct.
    pub size: usize,
    /// (field name, byte offset), in declaration order.
    pub fields: Vec<(&'static str, usize)>,
}

macro_rules! layout {
    ($t:ty, $name:literal, [$($f:ident),* $(,)?]) => {
        StructLayout {
            wgsl_name: $name,
            size: std::mem::size_of::<$t>(),
            fields: vec![$((stringify!($f), std::mem::offset_of!($t, $f))),*],
        }
    };
}

/// The layouts of every GPU struct shared between Rust and WGSL.
pub fn all_layouts() -> Vec<StructLayout> {
    vec![
        layout!(GpuBvhNode, "BvhNode", [xs, ys, zs, refs]),
        layout!(GpuTriangle, "Triangle", [v0, v1, v2]),
        layout!(GpuRay, "Ray", [origin, direction]),
        layout!(GpuHit, "Hit", [t, prim, b1, b2]),
        layout!(
            GpuCastParams,
            "CastParams",
            [count, row_pitch, stride, pad1]
        ),
        layout!(
            GpuShadingInfo,
            "ShadingInfo",
            [
                triangles,
                materials,
                lights,
                light_cdf,
                triangle_lights,
                environment,
                material_textures,
                texture_slots,
                textures,
                attributes,
                pad0,
                pad1
            ]
        ),
        layout!(
            GpuMaterial,
            "Material",
            [base_color, emission, specular, params]
        ),
        layout!(
            GpuLight,
            "Light",
            [
                kind, triangle, pick_pdf, area, position, direction, emission
            ]
        ),
        layout!(
            GpuFrame,
            "Frame",
            [
                world_from_camera,
                camera_from_world,
                width,
                height,
                pixel_offset,
                path_count,
                pass_index,
                seed,
                max_depth,
                light_count,
                tan_half_fov,
                aspect,
                light_paths,
                techniques,
                vpl_clamp,
                technique_depth,
                light_store,
                aovs,
                fold,
                merge_radius,
                grid_cells,
                queue_parity
            ]
        ),
        layout!(
            GpuLightVertex,
            "LightVertex",
            [position, normal, geo_normal, wo, throughput]
        ),
        layout!(
            GpuPathState,
            "PathState",
            [throughput, radiance, pixel, bounce, flags, rng]
        ),
        layout!(GpuPathMis, "PathMis", [dvcm, dvc, stored, light_flags]),
        layout!(GpuShadowRay, "ShadowRay", [ray, contribution, extra]),
        layout!(GpuPathSlot, "PathSlot", [state, ray, hit]),
    ]
}
