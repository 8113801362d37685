//! The scene on the GPU: one upload, one bind group (group 0) shared by all kernels.

use super::GpuContext;
use super::layout::{GpuLight, GpuMaterial, GpuShadingInfo, light_kind};
use crate::bvh::{Bvh, BvhStats};
use crate::error::Result;
use crate::scene::PunctualLight;
use crate::scene::Scene;
use crate::scene::environment::EnvironmentDistribution;

/// GPU buffers of a scene's geometry and BVH, and the bind group (group 0) over them:
/// binding 0 the BVH (one read-only storage texture of 16-byte texels, [`TEXEL_ROW`] per row:
/// [`bvh_texels`]), 1 where the sections of binding 2 start (a uniform [`GpuShadingInfo`]),
/// 2 what shading reads (a texture laid out the same way: [`shading_texels`]).
pub struct SceneBuffers {
    /// The BVH's nodes and leaf triangles ([`bvh_texels`]).
    pub bvh: wgpu::Texture,
    /// Vertex positions and normals, triangles, materials and lights ([`shading_texels`]).
    pub shading: wgpu::Texture,
    /// Where the sections of `shading` start ([`GpuShadingInfo`], a uniform).
    pub shading_info: wgpu::Buffer,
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
    /// The depth of the 4-wide tree as uploaded, measured (the traversal kernels' stack is
    /// sized on it), not taken from a caller's `bvh_stats`.
    pub(crate) tree_depth: usize,
    /// Bytes uploaded.
    pub bytes: u64,
    /// Of those, the textures' pixels (RGBA8, in the shading texture).
    pub texture_bytes: u64,
    /// A 64-bit FNV-1a hash of everything uploaded (BVH, shading data, textures, lights):
    /// two uploads with the same hash render the same samples.
    pub content_hash: u64,
    /// The radius of the scene's bounding sphere (half the bounding box's diagonal; 0 for an
    /// empty scene): what vertex merging's default radius is a fraction of.
    pub bounding_radius: f32,
    _memory: crate::gpu::MemoryReservation,
}

/// Texels per row of the BVH texture, the shading texture and a batch cast's ray texture (`TEXEL_ROW_SHIFT` in
/// `shaders/shared/scene.wgsl`): WebGPU's least `max_texture_dimension_2d`, so rows fit every
/// adapter; their number is bounded by the adapter's `max_texture_dimension_2d`. Rows hold
/// whole nodes ([`NODE_TEXELS`]) and whole rays (2 texels).
pub const TEXEL_ROW: u32 = 8192;

/// The extent (width, rows) of a texel texture (the BVH's, the shading data's, a batch cast's rays) of `texels`
/// texels, named `what` in errors: one row of exactly the texels when they fit one, else full
/// rows of [`TEXEL_ROW`]; an error naming the limit when the adapter's
/// `max_texture_dimension_2d` cannot hold it (its `available` is the most bytes a texture of
/// that limit holds: that many full rows, or one row of that many texels where the limit is
/// below a row). Packed child refs address 2^[`COUNT_SHIFT`] texels, so at most 32768 rows are
/// used even where the adapter allows more.
pub(crate) fn texel_extent(ctx: &GpuContext, what: &str, texels: usize) -> Result<(u32, u32)> {
    let texels = texels.max(1) as u64;
    let row = u64::from(TEXEL_ROW);
    let (width, rows) = if texels <= row {
        (texels, 1)
    } else {
        (row, texels.div_ceil(row))
    };
    let max = u64::from(ctx.limits.max_texture_dimension_2d).min((1 << COUNT_SHIFT) / row);
    if width > max || rows > max {
        return Err(crate::error::Error::LimitExceeded {
            what: format!("{what} ({texels} texels of 16 bytes, in rows of {TEXEL_ROW})"),
            limit: "max_texture_dimension_2d",
            needed: texels * 16,
            available: if row <= max { max * row * 16 } else { max * 16 },
        });
    }
    Ok((width as u32, rows as u32))
}

/// Texels per node of the 4-wide tree: the compressed boxes of [`crate::bvh::quantize`] and
/// the packed child refs, one 64-byte cache line (`bvh_fetch` in `shaders/shared/scene.wgsl`
/// fetches this many).
pub const NODE_TEXELS: u32 = 4;
pub use crate::bvh::nodes::COUNT_SHIFT;

/// The BVH as the texels of `bvh_texels` in `shaders/shared/scene.wgsl`: the 4-wide nodes
/// ([`NODE_TEXELS`] each: the 3 texels of [`crate::bvh::quantize::quantize`] and the packed
/// refs), then the leaf triangles (3 each), then one texel of padding (a traversal step
/// fetches 4 texels, also at the last triangle). A packed ref is the child's texel address (of
/// the node, or of the leaf's first triangle) with the leaf count shifted by [`COUNT_SHIFT`]
/// (0: interior node); 0 is an empty slot.
pub fn bvh_texels(bvh: &Bvh) -> Vec<[u32; 4]> {
    let tri_base = NODE_TEXELS * bvh.wide.len() as u32;
    let n = NODE_TEXELS as usize * bvh.wide.len() + 3 * bvh.triangles.len() + 1;
    let mut texels = Vec::with_capacity(n);
    for node in &bvh.wide {
        let refs = std::array::from_fn(|c| {
            let (index, count) = node.child(c);
            match count {
                0 => NODE_TEXELS * index,
                _ => (tri_base + 3 * index) | (count << COUNT_SHIFT),
            }
        });
        texels.extend(crate::bvh::quantize::quantize(node));
        texels.push(refs);
    }
    for t in &bvh.triangles {
        texels.extend_from_slice(bytemuck::cast_slice::<_, [u32; 4]>(std::slice::from_ref(t)));
    }
    texels.resize(n, [0; 4]);
    texels
}

/// Sets bit 31 of the triangle index (v0.w) of every leaf triangle whose material is
/// alpha-tested (`ALPHA_TESTED` in `shaders/shared/textures.wgsl`), so that traversal looks
/// up alpha only for those.
fn flag_alpha_triangles(scene: &Scene, bvh: &Bvh, texels: &mut [[u32; 4]]) {
    let tri_base = NODE_TEXELS as usize * bvh.wide.len();
    for k in 0..bvh.triangles.len() {
        let v0 = &mut texels[tri_base + 3 * k];
        let t = v0[3] as usize;
        let m = scene.triangle_materials[t] as usize;
        if scene.materials[m].alpha_mode != crate::scene::AlphaMode::Opaque {
            v0[3] |= 1 << 31;
        }
    }
}

/// What shading reads of `scene` as the texels of `shading_texels` in
/// `shaders/shared/scene.wgsl`, and where its sections start: vertex v's position at texel 2v
/// and its shading normal at 2v + 1 (f32 bits, w 0); triangle t's original-order (i0, i1, i2,
/// material) at `triangles` + t; material m ([`GpuMaterial`]) at `materials` + 4m; light l
/// ([`GpuLight`] of `table`) at `lights` + 4l; then the lights' pick CDF and each triangle's
/// light index, 4 words per texel.
pub fn shading_texels(scene: &Scene, table: &LightTable) -> (Vec<[u32; 4]>, GpuShadingInfo) {
    let bits = |v: glam::Vec3| [v.x.to_bits(), v.y.to_bits(), v.z.to_bits(), 0];
    // A vertex without a normal (a hand-built Scene's shorter `normals`) gets 0, which the
    // shader replaces by the geometric normal.
    let normal = |v: usize| scene.normals.get(v).copied().unwrap_or(glam::Vec3::ZERO);
    let mut texels: Vec<[u32; 4]> = (0..scene.positions.len())
        .flat_map(|v| [bits(scene.positions[v]), bits(normal(v))])
        .collect();
    let triangles = texels.len() as u32;
    texels.extend(
        scene
            .triangles
            .iter()
            .zip(&scene.triangle_materials)
            .map(|(t, &m)| [t[0], t[1], t[2], m]),
    );
    let materials = texels.len() as u32;
    for m in &scene.materials {
        texels.extend_from_slice(bytemuck::cast_slice(&[GpuMaterial::from(m)]));
    }
    let lights = texels.len() as u32;
    texels.extend_from_slice(bytemuck::cast_slice(&table.lights));
    let mut words = |w: &[u32]| {
        let start = texels.len() as u32;
        texels.extend(
            w.chunks(4)
                .map(|c| std::array::from_fn(|k| c.get(k).copied().unwrap_or(0))),
        );
        start
    };
    let light_cdf = words(bytemuck::cast_slice(&table.cdf));
    let triangle_lights = words(&table.triangle_lights);
    let mut environment = u32::MAX;
    if let Some(env) = &table.environment {
        // The map (rgb, w the conditional CDF), then its marginal CDF, 4 words per texel;
        // the light's `triangle` and `emission.x` point at them.
        let map = texels.len() as u32;
        texels.extend(
            env.map
                .iter()
                .zip(&env.distribution.conditional)
                .map(|(c, f)| [c.x.to_bits(), c.y.to_bits(), c.z.to_bits(), f.to_bits()]),
        );
        let marginal = texels.len() as u32;
        texels.extend(
            env.distribution
                .marginal
                .chunks(4)
                .map(|c| std::array::from_fn(|k| c.get(k).map_or(0, |f| f.to_bits()))),
        );
        let l = lights as usize + 4 * env.light as usize;
        texels[l][1] = map;
        texels[l + 3][0] = marginal;
        environment = env.light;
    }
    let mut info = GpuShadingInfo {
        triangles,
        materials,
        lights,
        light_cdf,
        triangle_lights,
        environment,
        ..Default::default()
    };
    if SceneFeatures::of(scene).textures {
        texture_texels(scene, &mut texels, &mut info);
    }
    (texels, info)
}

/// The sections of `shaders/shared/textures.wgsl`, appended to `texels`: per vertex its
/// texture coordinates, tangent and colour (3 texels); per material its first slot record,
/// slot mask and alpha mode, cutoff and alpha (1 texel); the slot records of the textures each
/// material uses (2 texels: texture | flags << 24, scale, the transform); per texture its
/// descriptor (first pixel texel, width, height); then the pixels, RGBA8 4 per texel.
pub fn texture_texels(scene: &Scene, texels: &mut Vec<[u32; 4]>, info: &mut GpuShadingInfo) {
    use crate::scene::texture::{AlphaMode, Filter, SLOTS, Wrap};
    let f = f32::to_bits;
    let a = &scene.attributes;
    info.attributes = texels.len() as u32;
    for v in 0..scene.positions.len() {
        let uv0 = a.uv0.get(v).copied().unwrap_or_default();
        let uv1 = a.uv1.get(v).copied().unwrap_or_default();
        let t = a.tangents.get(v).copied().unwrap_or_default();
        let c = a.colors.get(v).copied().unwrap_or(glam::Vec4::ONE);
        texels.push([f(uv0.x), f(uv0.y), f(uv1.x), f(uv1.y)]);
        texels.push(t.to_array().map(f));
        texels.push(c.to_array().map(f));
    }
    info.material_textures = texels.len() as u32;
    let slots_at = info.material_textures + scene.materials.len() as u32;
    let mut records = Vec::new();
    for m in &scene.materials {
        let slots = m.textures.slots();
        let mask = slots
            .iter()
            .enumerate()
            .filter(|(_, s)| s.is_some())
            .fold(0u32, |acc, (k, _)| acc | 1 << k);
        let (mode, cutoff) = match m.alpha_mode {
            AlphaMode::Opaque => (0, 0.0),
            AlphaMode::Mask(c) => (1, c),
            AlphaMode::Blend => (2, 0.0),
        };
        texels.push([
            slots_at + 2 * (records.len() as u32 / 2),
            mask | (mode << 8),
            f(cutoff),
            f(m.alpha),
        ]);
        for (k, r) in slots.iter().enumerate() {
            let Some(r) = r else { continue };
            let wrap = |w: Wrap| match w {
                Wrap::Repeat => 0u32,
                Wrap::MirroredRepeat => 1,
                Wrap::ClampToEdge => 2,
            };
            let flags = (r.tex_coord & 1)
                | wrap(r.wrap_s) << 1
                | wrap(r.wrap_t) << 3
                | u32::from(r.filter == Filter::Nearest) << 5
                | u32::from(SLOTS[k].1) << 6;
            let t = &r.transform;
            records.push([r.texture | flags << 24, f(r.scale), f(t[0][0]), f(t[0][1])]);
            records.push([f(t[0][2]), f(t[1][0]), f(t[1][1]), f(t[1][2])]);
        }
    }
    info.texture_slots = slots_at;
    texels.extend(records);
    info.textures = texels.len() as u32;
    let mut start = info.textures + scene.textures.len() as u32;
    for t in &scene.textures {
        texels.push([start, t.width, t.height, 0]);
        start += (t.texels.len() as u32).div_ceil(4);
    }
    for t in &scene.textures {
        texels.extend(
            t.texels
                .chunks(4)
                .map(|c| std::array::from_fn(|k| c.get(k).map_or(0, |p| u32::from_le_bytes(*p)))),
        );
    }
}

/// The bytes the textures' pixels take in the shading texture (4 RGBA8 pixels per texel, each
/// texture from a whole texel); 0 for a scene without textures.
pub fn texture_bytes(scene: &Scene) -> u64 {
    scene
        .textures
        .iter()
        .map(|t| (t.texels.len() as u64).div_ceil(4) * 16)
        .sum()
}

/// Uploads `texels` as an rgba32uint texture of extent `(width, rows)` (from [`texel_extent`]),
/// zero-padding the last row, for binding as a read-only storage texture
/// ([`super::storage_texture_entry`]).
pub(crate) fn texel_texture(
    ctx: &GpuContext,
    label: &str,
    mut texels: Vec<[u32; 4]>,
    (width, rows): (u32, u32),
) -> Result<wgpu::Texture> {
    use wgpu::util::DeviceExt;
    texels.resize(width as usize * rows as usize, [0; 4]);
    ctx.scoped(|| {
        ctx.device.create_texture_with_data(
            &ctx.queue,
            &wgpu::TextureDescriptor {
                label: Some(label),
                size: wgpu::Extent3d {
                    width,
                    height: rows,
                    depth_or_array_layers: 1,
                },
                mip_level_count: 1,
                sample_count: 1,
                dimension: wgpu::TextureDimension::D2,
                format: wgpu::TextureFormat::Rgba32Uint,
                usage: wgpu::TextureUsages::STORAGE_BINDING,
                view_formats: &[],
            },
            wgpu::util::TextureDataOrder::LayerMajor,
            bytemuck::cast_slice(&texels),
        )
    })
}

impl SceneBuffers {
    /// The layout of group 0 (the same for every scene).
    pub fn bind_group_layout(ctx: &GpuContext) -> wgpu::BindGroupLayout {
        ctx.device
            .create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
                label: Some("scene"),
                entries: &[
                    super::storage_texture_entry(0),
                    super::uniform_entry(1),
                    super::storage_texture_entry(2),
                ],
            })
    }

    /// Builds the BVH of `scene` and uploads everything.
    pub fn new(ctx: &GpuContext, scene: &Scene) -> Result<Self> {
        let bvh = Self::checked_bvh(scene)?;
        Self::from_bvh(ctx, scene, bvh)
    }

    /// `scene` checked for upload and its BVH built (what [`new`](Self::new) does before
    /// [`from_bvh`](Self::from_bvh)): one build serves several devices.
    pub(crate) fn checked_bvh(scene: &Scene) -> Result<Bvh> {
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
        Ok(bvh)
    }

    /// Uploads `scene` with an already built BVH.
    pub fn from_bvh(ctx: &GpuContext, scene: &Scene, bvh: Bvh) -> Result<Self> {
        let table = LightTable::new(scene);
        let (shading, info) = shading_texels(scene, &table);
        let features = SceneFeatures::of(scene);
        let mut texels = bvh_texels(&bvh);
        if features.alpha {
            flag_alpha_triangles(scene, &bvh, &mut texels);
        }
        let content_hash = fnv1a(
            fnv1a(
                fnv1a(FNV_OFFSET, bytemuck::cast_slice(&texels)),
                bytemuck::cast_slice(&shading),
            ),
            bytemuck::bytes_of(&info),
        );
        let extent = texel_extent(ctx, "the BVH", texels.len())?;
        let shading_extent = texel_extent(ctx, "the shading data", shading.len())?;
        let texture_bytes = |(w, h): (u32, u32)| u64::from(w) * u64::from(h) * 16;
        // Everything below, reserved before any of it is allocated.
        let info_bytes = std::mem::size_of::<GpuShadingInfo>() as u64;
        let need = texture_bytes(extent) + texture_bytes(shading_extent) + info_bytes;
        let memory = ctx.reserve_memory("the scene's buffers", need)?;
        let bvh_texture = texel_texture(ctx, "BVH", texels, extent)?;
        let shading_texture = texel_texture(ctx, "shading data", shading, shading_extent)?;
        let shading_info = ctx.scoped(|| {
            use wgpu::util::DeviceExt;
            ctx.device
                .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                    label: Some("shading info"),
                    contents: bytemuck::bytes_of(&info),
                    usage: wgpu::BufferUsages::UNIFORM,
                })
        })?;
        let layout = Self::bind_group_layout(ctx);
        let view = bvh_texture.create_view(&Default::default());
        let shading_view = shading_texture.create_view(&Default::default());
        let entries = [
            wgpu::BindGroupEntry {
                binding: 0,
                resource: wgpu::BindingResource::TextureView(&view),
            },
            wgpu::BindGroupEntry {
                binding: 1,
                resource: shading_info.as_entire_binding(),
            },
            wgpu::BindGroupEntry {
                binding: 2,
                resource: wgpu::BindingResource::TextureView(&shading_view),
            },
        ];
        let bind_group = ctx.scoped(|| {
            ctx.device.create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some("scene"),
                layout: &layout,
                entries: &entries,
            })
        })?;
        Ok(SceneBuffers {
            bvh: bvh_texture,
            shading: shading_texture,
            shading_info,
            light_count: table.lights.len() as u32,
            features,
            layout,
            bind_group,
            tree_depth: bvh.wide_depth(),
            bvh_stats: bvh.stats,
            bytes: memory.bytes(),
            texture_bytes: self::texture_bytes(scene),
            content_hash,
            bounding_radius: scene
                .bounds()
                .map_or(0.0, |(lo, hi)| (hi - lo).length() * 0.5),
            _memory: memory,
        })
    }
}

/// FNV-1a's 64-bit offset basis.
pub(crate) const FNV_OFFSET: u64 = 0xcbf2_9ce4_8422_2325;

/// Continues the 64-bit FNV-1a hash `h` over `bytes`.
pub(crate) fn fnv1a(h: u64, bytes: &[u8]) -> u64 {
    bytes.iter().fold(h, |h, &b| {
        (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

/// What a scene holds that kernels can be specialised on.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct SceneFeatures {
    /// Some material has a lobe other than Lambert's: metallic, a specular layer
    /// (KHR_materials_specular's factor above 0, the glTF default) or transmission. Without
    /// it every material is diffuse, and the kernels hold no GGX or mirror code.
    pub specular: bool,
    /// Some material transmits (glass).
    pub transmission: bool,
    /// There are punctual (delta) lights.
    pub punctual_lights: bool,
    /// There is an environment light.
    pub environment: bool,
    /// Some material has a texture, or some vertex a colour, or some material alpha: the
    /// shading data holds the sections of `textures.wgsl`.
    pub textures: bool,
    /// Some triangle's material is alpha-tested (MASK or BLEND): traversal tests it.
    pub alpha: bool,
}

impl SceneFeatures {
    /// The features of `scene`.
    pub fn of(scene: &Scene) -> Self {
        let alpha = scene
            .materials
            .iter()
            .any(|m| m.alpha_mode != crate::scene::AlphaMode::Opaque);
        // A texture only scales a factor, so a factor of 0 stays 0 (and NaN counts as on).
        let lambert = |m: &crate::scene::Material| {
            m.metallic <= 0.0 && m.specular_factor <= 0.0 && m.transmission <= 0.0
        };
        SceneFeatures {
            specular: !scene.materials.iter().all(lambert),
            transmission: scene.materials.iter().any(|m| m.is_transmissive()),
            punctual_lights: !scene.lights.is_empty(),
            environment: scene.environment.is_some(),
            textures: alpha
                || !scene.attributes.colors.is_empty()
                || scene.materials.iter().any(|m| m.textures.any()),
            alpha,
        }
    }

    /// The WGSL features (`#if NAME` blocks of the shaders) whose code a scene with these
    /// features does not need: kernels are assembled without them.
    pub fn absent(&self) -> Vec<&'static str> {
        let mut out = Vec::new();
        if !self.specular {
            out.push("HAS_SPECULAR");
        }
        if !self.transmission {
            out.push("HAS_TRANSMISSION");
        }
        if !self.punctual_lights {
            out.push("HAS_PUNCTUAL");
        }
        if !self.environment {
            out.push("HAS_ENVIRONMENT");
        }
        if !self.textures {
            out.push("HAS_TEXTURES");
        }
        if !self.alpha {
            out.push("HAS_ALPHA");
        }
        out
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
    /// The environment light, if the scene has one.
    pub environment: Option<EnvironmentLight>,
}

/// An environment as uploaded: its map (radiance × strength, rows replicated to at least
/// [`crate::scene::environment::MIN_ROWS`]) and the map's sampling distribution.
pub struct EnvironmentLight {
    /// Its index in the light table.
    pub light: u32,
    /// Texels per row.
    pub width: u32,
    /// Rows.
    pub height: u32,
    /// Radiance per texel, row-major from the top.
    pub map: Vec<glam::Vec3>,
    /// Its sampling distribution.
    pub distribution: EnvironmentDistribution,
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
        // The environment: the power that crosses the bounding sphere's disk, π r² ∫ L dω.
        let environment = scene.environment.as_ref().map(|env| {
            let (width, height, map) = env.upload_map();
            let distribution = EnvironmentDistribution::new(width, height, &map);
            let (s, c) = env.rotation_degrees.to_radians().sin_cos();
            let inv = if distribution.luminance_integral > 0.0 {
                (1.0 / distribution.luminance_integral) as f32
            } else {
                0.0
            };
            let light = lights.len() as u32;
            lights.push(GpuLight {
                kind: light_kind::ENVIRONMENT,
                // The map's and the marginal CDF's texels, set by `shading_texels`.
                triangle: 0,
                pick_pdf: 0.0,
                area: radius,
                position: [center.x, center.y, center.z, inv],
                direction: [c, s, f32::from_bits(width), f32::from_bits(height)],
                emission: [0.0; 4],
            });
            let r = f64::from(radius);
            power.push(std::f64::consts::PI * r * r * distribution.mean_integral);
            EnvironmentLight {
                light,
                width,
                height,
                map,
                distribution,
            }
        });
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
            environment,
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
    if let Some(env) = &scene.environment {
        env.validate()?;
    }
    for (i, t) in scene.textures.iter().enumerate() {
        if t.width == 0
            || t.height == 0
            || t.texels.len() as u64 != u64::from(t.width) * u64::from(t.height)
        {
            return Err(Error::invalid(
                format!("texture {i} {:?}", t.name),
                format!("{} texels for {} × {}", t.texels.len(), t.width, t.height),
            ));
        }
    }
    for (i, m) in scene.materials.iter().enumerate() {
        for r in m.textures.slots().into_iter().flatten() {
            if r.texture as usize >= scene.textures.len() || r.tex_coord > 1 {
                return Err(Error::invalid(
                    format!("material {i}"),
                    format!(
                        "a texture slot refers to texture {} on TEXCOORD_{} ({} textures; sets 0 and 1 exist)",
                        r.texture,
                        r.tex_coord,
                        scene.textures.len()
                    ),
                ));
            }
            if !(r.scale.is_finite() && r.transform.iter().flatten().all(|x| x.is_finite())) {
                return Err(Error::invalid(
                    format!("material {i}"),
                    "a texture's scale or transform is not finite",
                ));
            }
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::{Material, procedural::quad};
    use glam::Vec3;

    /// Every section of the shading texture holds what the shaders read there: the vertices'
    /// positions and normals, the triangles, the materials, the lights, the CDF and each
    /// triangle's light, at the texels `GpuShadingInfo` says.
    #[test]
    fn the_shading_texels_hold_each_section_where_the_info_says() {
        let mut scene = Scene::new();
        let wall = scene.add_material(Material::diffuse(Vec3::splat(0.5)));
        let lamp = scene.add_material(Material::emissive(Vec3::ZERO, Vec3::new(1.0, 2.0, 3.0)));
        let (p, t) = quad(Vec3::ZERO, Vec3::X, Vec3::Y);
        scene.add_mesh(&p, &[], &t, wall).unwrap();
        let (p, t) = quad(Vec3::Z, Vec3::X * 0.1, Vec3::Y * 0.1);
        scene.add_mesh(&p, &[], &t, lamp).unwrap();
        let table = LightTable::new(&scene);
        let (texels, info) = shading_texels(&scene, &table);
        let f = |t: [u32; 4]| t.map(f32::from_bits);
        for (v, (p, n)) in scene.positions.iter().zip(&scene.normals).enumerate() {
            assert_eq!(f(texels[2 * v]), [p.x, p.y, p.z, 0.0]);
            assert_eq!(f(texels[2 * v + 1]), [n.x, n.y, n.z, 0.0]);
        }
        for (i, (t, &m)) in scene
            .triangles
            .iter()
            .zip(&scene.triangle_materials)
            .enumerate()
        {
            assert_eq!(texels[info.triangles as usize + i], [t[0], t[1], t[2], m]);
        }
        for (i, m) in scene.materials.iter().enumerate() {
            let at = info.materials as usize + 4 * i;
            let gpu: [[u32; 4]; 4] = bytemuck::cast(GpuMaterial::from(m));
            assert_eq!(texels[at..at + 4], gpu);
        }
        assert_eq!(table.lights.len(), 2);
        for (i, l) in table.lights.iter().enumerate() {
            let at = info.lights as usize + 4 * i;
            let gpu: [[u32; 4]; 4] = bytemuck::cast(*l);
            assert_eq!(texels[at..at + 4], gpu);
        }
        let word = |base: u32, i: usize| texels[base as usize + i / 4][i % 4];
        for (i, c) in table.cdf.iter().enumerate() {
            assert_eq!(word(info.light_cdf, i), c.to_bits());
        }
        for (i, l) in table.triangle_lights.iter().enumerate() {
            assert_eq!(word(info.triangle_lights, i), *l);
        }
        assert_eq!(texels.len() as u32, info.triangle_lights + 1);
        // A hand-built scene's missing normals are 0 (the shader then uses the geometric one).
        let mut short = scene.clone();
        short.normals.truncate(1);
        let (texels, _) = shading_texels(&short, &LightTable::new(&short));
        let n = short.normals[0];
        assert_eq!(f(texels[1]), [n.x, n.y, n.z, 0.0]);
        assert_eq!(texels[3], [0; 4]);
    }
}
