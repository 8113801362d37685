//! Scenes: flattened triangle geometry, materials, emitters and a camera.
//!
//! A [`Scene`] is what every later stage consumes. It comes from a glTF file
//! ([`Scene::from_gltf`], [`Scene::from_gltf_slice`]) or is built in code with
//! [`Scene::new`], [`Scene::add_mesh`], [`Scene::add_material`], [`Scene::add_light`].
//! All geometry is in world space; node transforms are already applied.

pub mod environment;
mod gltf_import;
mod material;
pub mod procedural;
pub mod texture;

pub use environment::Environment;
pub use material::Material;
pub use texture::{AlphaMode, Texture, TextureRef, VertexAttributes};

use crate::error::{Error, Result};
use glam::{Mat4, Vec3};

/// A punctual light from `KHR_lights_punctual`, in world space.
///
/// Intensities are radiometric as they stand (docs/architecture.md, Conventions): point and spot lights give radiant
/// intensity in W/sr per RGB channel, directional lights irradiance in W/m².
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum PunctualLight {
    /// A point light.
    Point {
        /// World-space position.
        position: Vec3,
        /// Radiant intensity (colour × intensity).
        intensity: Vec3,
    },
    /// A spot light; the cone falloff follows the glTF specification's smooth step between the
    /// inner and outer cone angles.
    Spot {
        /// World-space position.
        position: Vec3,
        /// Unit direction the spot points along.
        direction: Vec3,
        /// Radiant intensity on the axis.
        intensity: Vec3,
        /// Inner cone angle in radians (full intensity inside).
        inner_cone: f32,
        /// Outer cone angle in radians (zero outside).
        outer_cone: f32,
    },
    /// A directional light.
    Directional {
        /// Unit direction the light travels along.
        direction: Vec3,
        /// Irradiance on a surface facing the light.
        irradiance: Vec3,
    },
}

/// A pinhole camera.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    /// Camera-to-world transform (the camera looks down its local −Z, +Y up, as in glTF).
    pub world_from_camera: Mat4,
    /// Vertical field of view in radians.
    pub yfov: f32,
    /// Where the camera came from.
    pub source: CameraSource,
}

/// A camera of the glTF file, as `Scene::cameras` lists them.
#[derive(Clone, Debug, PartialEq)]
pub struct SceneCamera {
    /// The camera's name, else its node's, else `camera N`.
    pub name: String,
    /// The camera in world space.
    pub camera: Camera,
    /// Its `aspectRatio`, if the file gives one (renders keep the vertical field of view and
    /// take the image's aspect ratio).
    pub aspect_ratio: Option<f32>,
}

/// Where a scene's camera came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CameraSource {
    /// A camera node of the glTF scene (node index).
    Gltf(usize),
    /// No camera in the file: a default camera framing the scene bounds.
    Default,
    /// Set in code.
    User,
}

impl Camera {
    /// A camera at `eye` looking at `target` with `up`, vertical field of view `yfov` radians.
    pub fn look_at(eye: Vec3, target: Vec3, up: Vec3, yfov: f32) -> Self {
        Camera {
            world_from_camera: Mat4::look_at_rh(eye, target, up).inverse(),
            yfov,
            source: CameraSource::User,
        }
    }

    /// A camera that frames the axis-aligned box `[lo, hi]`, looking along −Z at its centre.
    pub fn framing(lo: Vec3, hi: Vec3) -> Self {
        let center = (lo + hi) * 0.5;
        let radius = ((hi - lo).length() * 0.5).max(1e-6);
        let yfov = 40f32.to_radians();
        let dist = radius / (yfov * 0.5).sin();
        let mut cam = Camera::look_at(center + Vec3::Z * dist, center, Vec3::Y, yfov);
        cam.source = CameraSource::Default;
        cam
    }

    /// The camera position in world space.
    pub fn position(&self) -> Vec3 {
        self.world_from_camera.w_axis.truncate()
    }
}

/// Counts gathered while building a scene (for `veach info` and logs).
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct SceneStats {
    /// Materials with an `occlusionTexture`, which a path tracer does not need (it simulates
    /// the occlusion the texture bakes): imported without it, reported by `veach info`.
    pub occlusion_textures: usize,
    /// Degenerate (zero-area or repeated-index) triangles dropped.
    pub degenerate_triangles: usize,
    /// Mesh instances (node × mesh) imported.
    pub mesh_instances: usize,
    /// Warnings about unsupported features and schema violations, each reported once.
    pub warnings: Vec<String>,
    /// Of those, the breaks of the glTF schema that left the document readable (an empty
    /// `scenes` array, a `scene` index past them, an accessor of `count` 0, POSITION without
    /// min/max): `veach info --strict` refuses a file with any.
    pub schema_violations: Vec<String>,
}

/// An emissive triangle with its emitted power, for light sampling by power.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EmissiveTriangle {
    /// Index into [`Scene::triangles`].
    pub triangle: u32,
    /// Surface area.
    pub area: f32,
    /// Emitted power per RGB channel: radiance × area × π (× 2 if double-sided).
    pub power: Vec3,
}

/// A flattened, world-space triangle scene.
#[derive(Clone, Debug)]
pub struct Scene {
    /// Vertex positions.
    pub positions: Vec<Vec3>,
    /// Unit shading normals, one per vertex; zero where a vertex has none (a glTF primitive
    /// without NORMAL): shading then uses the triangle's geometric normal, flat, as glTF asks.
    pub normals: Vec<Vec3>,
    /// Triangles as vertex indices, counter-clockwise seen from the front.
    pub triangles: Vec<[u32; 3]>,
    /// Material index of each triangle.
    pub triangle_materials: Vec<u32>,
    /// Materials.
    pub materials: Vec<Material>,
    /// Punctual lights.
    pub lights: Vec<PunctualLight>,
    /// The camera: the file's first perspective camera in traversal order, or one framing
    /// the scene.
    pub camera: Camera,
    /// Every perspective camera of the file, in traversal order (`veach render --camera`).
    pub cameras: Vec<SceneCamera>,
    /// Images the materials' textures refer to ([`TextureRef::texture`]).
    pub textures: Vec<Texture>,
    /// Texture coordinates, tangents and colours per vertex (each empty where no mesh has
    /// them, else one per vertex: defaults where a mesh lacks them).
    pub attributes: VertexAttributes,
    /// Light from infinitely far away, if any ([`Environment`]); glTF has none, so it is set
    /// in code or by `veach render --environment`.
    pub environment: Option<Environment>,
    /// Import counts and warnings.
    pub stats: SceneStats,
}

impl Default for Scene {
    fn default() -> Self {
        Self::new()
    }
}

/// Appends `n` vertices' values of one attribute to the scene's `all` (which holds `before`
/// vertices): `values`, or `default` if empty; nothing while no mesh has the attribute.
fn extend_attribute<T: Copy>(all: &mut Vec<T>, before: u32, values: &[T], n: usize, default: T) {
    if all.is_empty() && values.is_empty() {
        return;
    }
    all.resize(before as usize, default);
    if values.is_empty() {
        all.extend(std::iter::repeat_n(default, n));
    } else {
        all.extend_from_slice(values);
    }
}

/// Twice the area of a triangle (the length of the edge cross product).
pub(crate) fn double_area(a: Vec3, b: Vec3, c: Vec3) -> f32 {
    (b - a).cross(c - a).length()
}

impl Scene {
    /// An empty scene with a default camera.
    pub fn new() -> Self {
        Scene {
            positions: Vec::new(),
            normals: Vec::new(),
            triangles: Vec::new(),
            triangle_materials: Vec::new(),
            materials: Vec::new(),
            lights: Vec::new(),
            camera: Camera::framing(Vec3::splat(-1.0), Vec3::splat(1.0)),
            cameras: Vec::new(),
            textures: Vec::new(),
            attributes: VertexAttributes::default(),
            environment: None,
            stats: SceneStats::default(),
        }
    }

    /// Loads a `.gltf` (embedded or external buffers) or `.glb` file.
    pub fn from_gltf(path: impl AsRef<std::path::Path>) -> Result<Self> {
        gltf_import::import_path(path.as_ref())
    }

    /// Loads a glTF document from bytes (`.glb`, or `.gltf` JSON with embedded data-URI buffers).
    pub fn from_gltf_slice(bytes: &[u8]) -> Result<Self> {
        gltf_import::import_slice(bytes)
    }

    /// Adds a material and returns its index.
    pub fn add_material(&mut self, material: Material) -> u32 {
        self.materials.push(material);
        (self.materials.len() - 1) as u32
    }

    /// Adds a punctual light.
    pub fn add_light(&mut self, light: PunctualLight) {
        self.lights.push(light);
    }

    /// Adds a world-space triangle mesh. `normals` may be empty (then area-weighted vertex
    /// normals are generated). Degenerate triangles are dropped and counted in [`Scene::stats`].
    pub fn add_mesh(
        &mut self,
        positions: &[Vec3],
        normals: &[Vec3],
        indices: &[[u32; 3]],
        material: u32,
    ) -> Result<()> {
        self.add_mesh_with(
            positions,
            normals,
            &VertexAttributes::default(),
            indices,
            material,
        )
    }

    /// [`Scene::add_mesh`] with texture coordinates, tangents and colours (each empty or one
    /// per position; tangents need normals). Where another mesh has an attribute this one
    /// lacks, its vertices get the default: (0, 0), a zero tangent (derived in the kernels
    /// from the normal), white.
    pub fn add_mesh_with(
        &mut self,
        positions: &[Vec3],
        normals: &[Vec3],
        attributes: &VertexAttributes,
        indices: &[[u32; 3]],
        material: u32,
    ) -> Result<()> {
        let what = || format!("mesh {}", self.stats.mesh_instances);
        if material as usize >= self.materials.len() {
            return Err(Error::invalid(
                what(),
                format!(
                    "material {material} out of range ({} materials)",
                    self.materials.len()
                ),
            ));
        }
        if !normals.is_empty() && normals.len() != positions.len() {
            return Err(Error::invalid(
                what(),
                format!(
                    "{} normals for {} positions",
                    normals.len(),
                    positions.len()
                ),
            ));
        }
        if let Some(i) = positions.iter().position(|p| !p.is_finite()) {
            return Err(Error::invalid(
                what(),
                format!("position {i} is not finite: {}", positions[i]),
            ));
        }
        if let Some(i) = normals.iter().position(|n| !n.is_finite()) {
            return Err(Error::invalid(
                what(),
                format!("normal {i} is not finite: {}", normals[i]),
            ));
        }
        for (t, tri) in indices.iter().enumerate() {
            if let Some(&i) = tri.iter().find(|&&i| i as usize >= positions.len()) {
                return Err(Error::invalid(
                    what(),
                    format!(
                        "triangle {t} index {i} out of range ({} vertices)",
                        positions.len()
                    ),
                ));
            }
        }
        let counts = [
            ("TEXCOORD_0", attributes.uv0.len()),
            ("TEXCOORD_1", attributes.uv1.len()),
            ("TANGENT", attributes.tangents.len()),
            ("COLOR_0", attributes.colors.len()),
        ];
        for (name, n) in counts {
            if n != 0 && n != positions.len() {
                return Err(Error::invalid(
                    what(),
                    format!("{n} {name} values for {} positions", positions.len()),
                ));
            }
        }
        let finite = attributes
            .uv0
            .iter()
            .chain(&attributes.uv1)
            .all(|v| v.is_finite())
            && attributes
                .tangents
                .iter()
                .chain(&attributes.colors)
                .all(|v| v.is_finite());
        if !finite {
            return Err(Error::invalid(
                what(),
                "a texture coordinate, tangent or colour is not finite",
            ));
        }
        let base = self.positions.len() as u32;
        extend_attribute(
            &mut self.attributes.uv0,
            base,
            &attributes.uv0,
            positions.len(),
            glam::Vec2::ZERO,
        );
        extend_attribute(
            &mut self.attributes.uv1,
            base,
            &attributes.uv1,
            positions.len(),
            glam::Vec2::ZERO,
        );
        extend_attribute(
            &mut self.attributes.tangents,
            base,
            &attributes.tangents,
            positions.len(),
            glam::Vec4::ZERO,
        );
        extend_attribute(
            &mut self.attributes.colors,
            base,
            &attributes.colors,
            positions.len(),
            glam::Vec4::ONE,
        );
        let generated;
        let normals = if normals.is_empty() {
            generated = generate_normals(positions, indices);
            &generated[..]
        } else {
            normals
        };
        self.positions.extend_from_slice(positions);
        // A zero normal stays zero: shading then uses the triangle's geometric normal.
        self.normals.extend(
            normals
                .iter()
                .zip(positions)
                .map(|(n, _)| n.normalize_or_zero()),
        );
        for tri in indices {
            let [a, b, c] = tri.map(|i| positions[i as usize]);
            if tri[0] == tri[1]
                || tri[1] == tri[2]
                || tri[0] == tri[2]
                || double_area(a, b, c) <= 0.0
            {
                self.stats.degenerate_triangles += 1;
                continue;
            }
            self.triangles.push(tri.map(|i| i + base));
            self.triangle_materials.push(material);
        }
        self.stats.mesh_instances += 1;
        Ok(())
    }

    /// Axis-aligned bounds `(lo, hi)` of all triangle vertices; `None` for an empty scene.
    pub fn bounds(&self) -> Option<(Vec3, Vec3)> {
        let mut it = self
            .triangles
            .iter()
            .flatten()
            .map(|&i| self.positions[i as usize]);
        let first = it.next()?;
        Some(it.fold((first, first), |(lo, hi), p| (lo.min(p), hi.max(p))))
    }

    /// The three vertex positions of triangle `t`.
    pub fn triangle_positions(&self, t: usize) -> [Vec3; 3] {
        self.triangles[t].map(|i| self.positions[i as usize])
    }

    /// The emissive triangles with their power (for light sampling by power).
    pub fn emissive_triangles(&self) -> Vec<EmissiveTriangle> {
        self.triangles
            .iter()
            .enumerate()
            .filter_map(|(t, _)| {
                let m = &self.materials[self.triangle_materials[t] as usize];
                let le = m.emission();
                if le.max_element() <= 0.0 {
                    return None;
                }
                let [a, b, c] = self.triangle_positions(t);
                let area = 0.5 * double_area(a, b, c);
                let sides = if m.double_sided { 2.0 } else { 1.0 };
                Some(EmissiveTriangle {
                    triangle: t as u32,
                    area,
                    power: le * area * std::f32::consts::PI * sides,
                })
            })
            .collect()
    }
}

/// Area-weighted vertex normals, falling back to +Z for vertices of only degenerate triangles.
pub(crate) fn generate_normals(positions: &[Vec3], indices: &[[u32; 3]]) -> Vec<Vec3> {
    let mut n = vec![Vec3::ZERO; positions.len()];
    for tri in indices {
        let [a, b, c] = tri.map(|i| positions[i as usize]);
        let face = (b - a).cross(c - a);
        if face.is_finite() {
            for &i in tri {
                n[i as usize] += face;
            }
        }
    }
    n.into_iter()
        .map(|v| {
            let v = v.normalize_or_zero();
            if v == Vec3::ZERO { Vec3::Z } else { v }
        })
        .collect()
}
