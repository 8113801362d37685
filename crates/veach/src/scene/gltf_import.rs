//! glTF 2.0 import: the container and buffers, validation, node traversal, triangulation,
//! materials, punctual lights and the camera.
//!
//! Nothing here trusts the file. Every length, offset, index and number read from it is checked
//! before it is used (declared buffer lengths before anything is allocated, accessor ranges
//! before anything is read), and each failure is a typed [`Error`] that names the glTF object at
//! fault: `Error::Gltf` for the container, JSON, validation and buffers,
//! `Error::InvalidScene` for content (`mesh 0 "Floor" primitive 0, accessor 2 (POSITION)`),
//! `Error::UnsupportedExtension` for `extensionsRequired`, `Error::Io` for files.
//!
//! The GLB container, the buffers and the JSON pre-checks are done here rather than by
//! `gltf::Gltf::from_slice`, `gltf::import_buffers` and the crate's accessor reader, because
//! those panic on some malformed input (a GLB header length under 12, a POSITION index out of
//! range during validation, bad percent-encoding in a URI) and allocate declared sizes unchecked.

#[path = "gltf_data.rs"]
mod data;

use super::texture::{self, AlphaMode, Texture, TextureRef};
use super::{Camera, CameraSource, Material, PunctualLight, Scene};
use crate::error::{Error, Result};
use data::{Buffers, Container};
use glam::{Mat3, Mat4, Vec3};
use gltf::Semantic;
use gltf::json;
use gltf::json::validation::Checked;
use gltf::mesh::Mode;
use std::collections::{HashMap, HashSet};
use std::path::Path;

/// The extensions Veach implements; any other in `extensionsRequired` is refused, any other in
/// `extensionsUsed` is warned about once.
const SUPPORTED_EXTENSIONS: &[&str] = &[
    "KHR_lights_punctual",
    "KHR_materials_emissive_strength",
    "KHR_materials_ior",
    "KHR_materials_specular",
    "KHR_materials_transmission",
    "KHR_materials_volume",
    "KHR_texture_transform",
];

/// Loads a `.gltf` or `.glb` file; external buffers are resolved relative to its directory.
pub(crate) fn import_path(path: &Path) -> Result<Scene> {
    let bytes = std::fs::read(path).map_err(|source| Error::Io {
        path: path.into(),
        source,
    })?;
    let base = path.parent().unwrap_or_else(|| Path::new(""));
    import(&bytes, Some(base))
}

/// Loads a `.glb`, or `.gltf` JSON whose buffers are data URIs (or the GLB BIN chunk).
pub(crate) fn import_slice(bytes: &[u8]) -> Result<Scene> {
    import(bytes, None)
}

fn import(bytes: &[u8], base: Option<&Path>) -> Result<Scene> {
    let container = Container::split(bytes)?;
    let (document, notes) = parse_document(container.json)?;
    let buffers = Buffers::load(&document, &container, base)?;
    let mut importer = Importer::new(&document, buffers);
    for (key, note) in notes {
        if key.starts_with("schema:") {
            importer.scene.stats.schema_violations.push(note.clone());
        }
        importer.warn(&key, || note);
    }
    importer.run()
}

/// Parses and validates the JSON. Returns the document and warnings `(key, message)` about
/// things that were repaired on the way.
fn parse_document(json_bytes: &[u8]) -> Result<(gltf::Document, Vec<(String, String)>)> {
    let text = std::str::from_utf8(json_bytes).map_err(|e| {
        Error::Gltf(format!(
            "the JSON is not valid UTF-8 (invalid byte at offset {})",
            e.valid_up_to()
        ))
    })?;
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let text = text.trim_end_matches(['\0', ' ', '\t', '\r', '\n']);
    let mut root: json::Root =
        json::deserialize::from_str(text).map_err(|e| Error::Gltf(format!("JSON: {e}")))?;
    if !root.asset.version.starts_with("2.") {
        return Err(Error::Gltf(format!(
            "asset.version is \"{}\"; only glTF 2.x is supported",
            root.asset.version
        )));
    }
    if let Some(ext) = root
        .extensions_required
        .iter()
        .find(|e| !SUPPORTED_EXTENSIONS.contains(&e.as_str()))
    {
        return Err(Error::UnsupportedExtension(ext.clone()));
    }
    // Everything left is implemented here; the gltf crate knows only some of them by name.
    root.extensions_required
        .retain(|e| json::extensions::ENABLED_EXTENSIONS.contains(&e.as_str()));
    let mut notes = check_positions(&mut root)?;
    notes.extend(check_schema(text, &mut root));
    let document = gltf::Document::from_json(root).map_err(|e| match e {
        gltf::Error::Validation(list) => {
            let shown: Vec<String> = list
                .iter()
                .take(8)
                .map(|(path, err)| format!("{path}: {err}"))
                .collect();
            let more = match list.len().saturating_sub(8) {
                0 => String::new(),
                n => format!(" (and {n} more)"),
            };
            Error::Gltf(format!("validation failed: {}{more}", shown.join("; ")))
        }
        other => Error::Gltf(other.to_string()),
    })?;
    Ok((document, notes))
}

/// Breaks of the glTF schema that leave the document readable, each a note (a warning, and a
/// schema violation that `veach info --strict` refuses) with the document repaired where it
/// must be for validation: an empty `scenes` array (every root node is rendered), a `scene`
/// index past the scenes (ignored), an accessor of `count` 0 (it holds nothing).
fn check_schema(text: &str, root: &mut json::Root) -> Vec<(String, String)> {
    let mut notes = Vec::new();
    let raw: Option<json::Value> = json::deserialize::from_str(text).ok();
    let empty_scenes = raw
        .as_ref()
        .and_then(|r| r.get("scenes"))
        .and_then(|s| s.as_array())
        .is_some_and(|a| a.is_empty());
    if empty_scenes {
        notes.push((
            "schema:scenes-empty".to_owned(),
            "glTF schema: `scenes` is an empty array (it must hold at least one scene when \
             present); every root node is rendered"
                .to_owned(),
        ));
    }
    if let Some(i) = root.scene
        && i.value() >= root.scenes.len()
    {
        notes.push((
            "schema:scene-index".to_owned(),
            format!(
                "glTF schema: `scene` is {} but the document has {} scenes; it is ignored",
                i.value(),
                root.scenes.len()
            ),
        ));
        root.scene = None;
    }
    for (a, acc) in root.accessors.iter().enumerate() {
        if acc.count.0 == 0 {
            notes.push((
                format!("schema:accessor-count:{a}"),
                format!("glTF schema: accessor {a} has count 0 (at least 1 is required); it holds no data"),
            ));
        }
    }
    notes
}

/// Every primitive must have a POSITION accessor that exists (the gltf crate's validation
/// indexes it unchecked). A missing `min`/`max`, which the specification requires but nothing
/// here needs, is filled in so validation passes, with a warning.
fn check_positions(root: &mut json::Root) -> Result<Vec<(String, String)>> {
    let mut notes = Vec::new();
    let accessors = &mut root.accessors;
    let count = accessors.len();
    for (m, mesh) in root.meshes.iter().enumerate() {
        for (p, prim) in mesh.primitives.iter().enumerate() {
            let label = || primitive_label(m, mesh.name.as_deref(), p);
            let Some(index) = prim.attributes.get(&Checked::Valid(Semantic::Positions)) else {
                return Err(Error::invalid(
                    label(),
                    "has no POSITION attribute (required)",
                ));
            };
            let a = index.value();
            let Some(acc) = accessors.get_mut(a) else {
                return Err(Error::invalid(
                    format!("{}, accessor {a} (POSITION)", label()),
                    format!("does not exist ({count} accessors)"),
                ));
            };
            if acc.min.is_none() || acc.max.is_none() {
                let zeros = || Some(json::Value::Array(vec![json::Value::from(0.0); 3]));
                acc.min = acc.min.take().or_else(zeros);
                acc.max = acc.max.take().or_else(zeros);
                notes.push((
                    "schema:position-min-max".to_owned(),
                    format!(
                        "accessor {a} (POSITION) lacks the min/max that glTF requires (ignored)"
                    ),
                ));
            }
        }
    }
    Ok(notes)
}

/// `mesh 3 "Floor"` (or `mesh 3` without a name).
fn mesh_label(m: usize, name: Option<&str>) -> String {
    match name {
        Some(name) => format!("mesh {m} \"{name}\""),
        None => format!("mesh {m}"),
    }
}

/// `mesh 3 "Floor" primitive 0`.
fn primitive_label(m: usize, name: Option<&str>, p: usize) -> String {
    format!("{} primitive {p}", mesh_label(m, name))
}

/// The glTF name of a primitive mode.
fn mode_name(mode: Mode) -> &'static str {
    match mode {
        Mode::Points => "POINTS",
        Mode::Lines => "LINES",
        Mode::LineLoop => "LINE_LOOP",
        Mode::LineStrip => "LINE_STRIP",
        Mode::Triangles => "TRIANGLES",
        Mode::TriangleStrip => "TRIANGLE_STRIP",
        Mode::TriangleFan => "TRIANGLE_FAN",
    }
}

/// Triangles of a triangle-list, -strip or -fan index sequence (glTF 2.0 §3.7.2.1), in the
/// file's winding. A list's trailing one or two indices are dropped.
fn triangulate(mode: Mode, idx: &[u32]) -> Vec<[u32; 3]> {
    match mode {
        Mode::Triangles => idx.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect(),
        // p_i = {v_i, v_{i+(1+i%2)}, v_{i+(2-i%2)}}
        Mode::TriangleStrip => idx
            .windows(3)
            .enumerate()
            .map(|(i, w)| {
                if i % 2 == 0 {
                    [w[0], w[1], w[2]]
                } else {
                    [w[0], w[2], w[1]]
                }
            })
            .collect(),
        // p_i = {v_{i+1}, v_{i+2}, v_0}
        Mode::TriangleFan => match idx.split_first() {
            Some((&first, rest)) => rest.windows(2).map(|w| [w[0], w[1], first]).collect(),
            None => Vec::new(),
        },
        _ => Vec::new(),
    }
}

/// The first non-finite vector, as an error naming `what`.
fn check_finite(values: &[Vec3], what: &str) -> Result<()> {
    match values.iter().position(|v| !v.is_finite()) {
        Some(i) => Err(Error::invalid(
            what,
            format!("element {i} is not finite: {}", values[i]),
        )),
        None => Ok(()),
    }
}

/// A primitive's vertex data in its mesh's space, decoded once per primitive.
struct Decoded {
    positions: Vec<Vec3>,
    /// Zero where the primitive has no NORMAL (flat shading: the geometric normal).
    normals: Vec<Vec3>,
    /// Texture coordinates, tangents (given, or generated for a normal texture) and colours.
    attributes: super::VertexAttributes,
    triangles: Vec<[u32; 3]>,
}

/// The import of one validated document.
struct Importer<'d, 'b> {
    doc: &'d gltf::Document,
    buffers: Buffers<'b>,
    scene: Scene,
    /// Warning keys already reported.
    warned: HashSet<String>,
    /// Index of the glTF default material in `scene.materials`, once needed.
    default_material: Option<u32>,
    camera: Option<Camera>,
    decoded: HashMap<(usize, usize), Decoded>,
    /// Node × mesh instances.
    instances: usize,
    /// The first mesh instance whose triangles were all degenerate: its label and count.
    all_degenerate: Option<(String, usize)>,
    /// glTF image index → index in `scene.textures` (None: it could not be decoded).
    images: HashMap<usize, Option<u32>>,
}

impl<'d, 'b> Importer<'d, 'b> {
    fn new(doc: &'d gltf::Document, buffers: Buffers<'b>) -> Self {
        Importer {
            doc,
            buffers,
            scene: Scene::new(),
            warned: HashSet::new(),
            default_material: None,
            camera: None,
            decoded: HashMap::new(),
            instances: 0,
            all_degenerate: None,
            images: HashMap::new(),
        }
    }

    /// Reports an unsupported feature once per `key`: logged and kept in `scene.stats`.
    fn warn(&mut self, key: &str, message: impl FnOnce() -> String) {
        if self.warned.insert(key.to_owned()) {
            let message = message();
            log::warn!("glTF import: {message}");
            self.scene.stats.warnings.push(message);
        }
    }

    fn run(mut self) -> Result<Scene> {
        self.warn_document();
        for m in self.doc.materials() {
            let material = self.material(&m)?;
            self.scene.add_material(material);
        }
        self.traverse()?;
        self.finish()
    }

    /// Warnings about document-level features that are ignored.
    fn warn_document(&mut self) {
        let doc = self.doc;
        for ext in doc.extensions_used() {
            if !SUPPORTED_EXTENSIONS.contains(&ext) {
                self.warn(&format!("extension:{ext}"), || {
                    format!("glTF extension {ext} is not supported; it is ignored")
                });
            }
        }
        if doc.animations().len() > 0 {
            self.warn("animations", || {
                "animations are not supported; the scene is imported at rest".to_owned()
            });
        }
    }

    /// Converts a glTF material (docs/architecture.md, Conventions), warning once per texture kind it uses.
    fn material(&mut self, m: &gltf::Material) -> Result<Material> {
        let label = match (m.index(), m.name()) {
            (Some(i), Some(name)) => format!("material {i} \"{name}\""),
            (Some(i), None) => format!("material {i}"),
            (None, _) => "the default material".to_owned(),
        };
        let pbr = m.pbr_metallic_roughness();
        let specular = m.specular();
        let transmission = m.transmission();
        let volume = m.volume();
        type Slot<'t> = (
            gltf::Texture<'t>,
            u32,
            Option<([[f32; 3]; 2], Option<u32>)>,
            f32,
        );
        fn info(i: Option<gltf::texture::Info<'_>>) -> Option<Slot<'_>> {
            i.map(|i| {
                let t = i.texture_transform().map(|t| {
                    (
                        texture::texture_transform(t.offset(), t.rotation(), t.scale()),
                        t.tex_coord(),
                    )
                });
                (i.texture(), i.tex_coord(), t, 1.0)
            })
        }
        let normal = m.normal_texture().map(|n| {
            let t = n
                .extension_value("KHR_texture_transform")
                .map(transform_from_json);
            (n.texture(), n.tex_coord(), t, n.scale())
        });
        let slots = [
            info(pbr.base_color_texture()),
            info(pbr.metallic_roughness_texture()),
            normal,
            info(m.emissive_texture()),
            info(transmission.as_ref().and_then(|t| t.transmission_texture())),
            info(specular.as_ref().and_then(|s| s.specular_texture())),
            info(specular.as_ref().and_then(|s| s.specular_color_texture())),
        ];
        let mut refs: [Option<TextureRef>; 7] = Default::default();
        for (k, slot) in slots.into_iter().enumerate() {
            if let Some((tex, tex_coord, transform, scale)) = slot {
                refs[k] = self.texture_ref(
                    &tex,
                    tex_coord,
                    transform,
                    scale,
                    texture::SLOTS[k].0,
                    &label,
                );
            }
        }
        let [
            base_tex,
            mr_tex,
            normal_tex,
            emissive_tex,
            transmission_tex,
            specular_tex,
            specular_color_tex,
        ] = refs;
        if volume
            .as_ref()
            .is_some_and(|v| v.thickness_texture().is_some())
        {
            self.warn("texture:thicknessTexture", || {
                format!(
                    "the thicknessTexture of {label} (and of any other material) is ignored: \
                     Veach's volumes refract at their boundary and need no thickness"
                )
            });
        }
        if m.occlusion_texture().is_some() {
            self.scene.stats.occlusion_textures += 1;
        }
        let alpha_mode = match m.alpha_mode() {
            gltf::material::AlphaMode::Opaque => AlphaMode::Opaque,
            gltf::material::AlphaMode::Mask => AlphaMode::Mask(m.alpha_cutoff().unwrap_or(0.5)),
            gltf::material::AlphaMode::Blend => AlphaMode::Blend,
        };
        let [r, g, b, a] = pbr.base_color_factor();
        let material = Material {
            name: m.name().map(str::to_owned),
            base_color: Vec3::new(r, g, b),
            alpha: a,
            alpha_mode,
            textures: texture::MaterialTextures {
                base_color: base_tex,
                metallic_roughness: mr_tex,
                normal: normal_tex,
                emissive: emissive_tex,
                transmission: transmission_tex,
                specular: specular_tex,
                specular_color: specular_color_tex,
            },
            metallic: pbr.metallic_factor(),
            roughness: pbr.roughness_factor(),
            emissive_factor: Vec3::from(m.emissive_factor()),
            emissive_strength: m.emissive_strength().unwrap_or(1.0),
            ior: m.ior().unwrap_or(1.5),
            specular_factor: specular.as_ref().map_or(1.0, |s| s.specular_factor()),
            specular_color: specular
                .as_ref()
                .map_or(Vec3::ONE, |s| Vec3::from(s.specular_color_factor())),
            transmission: transmission
                .as_ref()
                .map_or(0.0, |t| t.transmission_factor()),
            volume: volume.is_some(),
            double_sided: m.double_sided(),
        };
        if let AlphaMode::Mask(cutoff) = material.alpha_mode
            && !cutoff.is_finite()
        {
            return Err(Error::invalid(label, "alphaCutoff must be finite"));
        }
        let scalars = [
            ("baseColorFactor alpha", material.alpha),
            ("metallicFactor", material.metallic),
            ("roughnessFactor", material.roughness),
            ("emissiveStrength", material.emissive_strength),
            ("ior", material.ior),
            ("specularFactor", material.specular_factor),
            ("transmissionFactor", material.transmission),
        ];
        for (name, v) in scalars {
            if !(v.is_finite() && v >= 0.0) {
                return Err(Error::invalid(
                    label,
                    format!("{name} {v} must be finite and non-negative"),
                ));
            }
        }
        let colours = [
            ("baseColorFactor", material.base_color),
            ("emissiveFactor", material.emissive_factor),
            ("specularColorFactor", material.specular_color),
        ];
        for (name, v) in colours {
            if !(v.is_finite() && v.min_element() >= 0.0) {
                return Err(Error::invalid(
                    label,
                    format!("{name} {v} must be finite and non-negative"),
                ));
            }
        }
        Ok(material)
    }

    /// A material's use of `tex` (its `kind`, in material `label`): the image decoded once per
    /// document, the sampler's wrap modes and filter, the coordinate set and transform. An
    /// image that cannot be had or decoded, or a coordinate set beyond TEXCOORD_1, is warned
    /// about (naming it) and the texture left out: its factor is used alone.
    fn texture_ref(
        &mut self,
        tex: &gltf::Texture,
        tex_coord: u32,
        transform: Option<([[f32; 3]; 2], Option<u32>)>,
        scale: f32,
        kind: &str,
        label: &str,
    ) -> Option<TextureRef> {
        let image = tex.source();
        let index = image.index();
        let name = match (image.name(), image.source()) {
            (Some(n), _) => format!("image {index} \"{n}\""),
            (None, gltf::image::Source::Uri { uri, .. }) if !uri.starts_with("data:") => {
                format!("image {index} (\"{uri}\")")
            }
            _ => format!("image {index}"),
        };
        let texture = match self.images.get(&index) {
            Some(t) => *t,
            None => {
                let decoded = self
                    .buffers
                    .image_bytes(&image)
                    .and_then(|bytes| Texture::decode(&name, &bytes));
                let t = match decoded {
                    Ok(t) => {
                        self.scene.textures.push(t);
                        Some(self.scene.textures.len() as u32 - 1)
                    }
                    Err(problem) => {
                        self.warn(&format!("image:{index}"), || {
                            format!("{name} ({kind} of {label}) cannot be used: {problem}; the texture is ignored")
                        });
                        None
                    }
                };
                self.images.insert(index, t);
                t
            }
        }?;
        let (matrix, tex_coord) = match transform {
            Some((m, over)) => (m, over.unwrap_or(tex_coord)),
            None => (texture::IDENTITY, tex_coord),
        };
        if tex_coord > 1 {
            self.warn(&format!("texcoord:{tex_coord}"), || {
                format!("the {kind} of {label} uses TEXCOORD_{tex_coord}; only TEXCOORD_0 and TEXCOORD_1 are supported, so it is ignored")
            });
            return None;
        }
        let sampler = tex.sampler();
        let wrap = |w: gltf::texture::WrappingMode| match w {
            gltf::texture::WrappingMode::Repeat => texture::Wrap::Repeat,
            gltf::texture::WrappingMode::MirroredRepeat => texture::Wrap::MirroredRepeat,
            gltf::texture::WrappingMode::ClampToEdge => texture::Wrap::ClampToEdge,
        };
        let filter = match sampler.mag_filter() {
            Some(gltf::texture::MagFilter::Nearest) => texture::Filter::Nearest,
            _ => texture::Filter::Linear,
        };
        Some(TextureRef {
            texture,
            tex_coord,
            wrap_s: wrap(sampler.wrap_s()),
            wrap_t: wrap(sampler.wrap_t()),
            filter,
            transform: matrix,
            scale,
        })
    }

    fn default_material(&mut self) -> u32 {
        match self.default_material {
            Some(i) => i,
            None => {
                let i = self.scene.add_material(Material::default());
                self.default_material = Some(i);
                i
            }
        }
    }

    /// Depth-first, pre-order traversal of the default scene (else scene 0, else every root
    /// node), composing transforms. An explicit stack and a visited set make cycles and nodes
    /// with two parents errors instead of endless recursion or duplicated geometry.
    fn traverse(&mut self) -> Result<()> {
        let doc = self.doc;
        let nodes: Vec<gltf::Node> = doc.nodes().collect();
        let scene = doc.default_scene().or_else(|| doc.scenes().next());
        let roots: Vec<usize> = match &scene {
            Some(scene) => scene.nodes().map(|n| n.index()).collect(),
            None => {
                let mut is_child = vec![false; nodes.len()];
                for c in nodes.iter().flat_map(|n| n.children()) {
                    if let Some(flag) = is_child.get_mut(c.index()) {
                        *flag = true;
                    }
                }
                (0..nodes.len()).filter(|&i| !is_child[i]).collect()
            }
        };
        // parent[i]: None = not reached yet; Some(None) = a root; Some(Some(p)) = child of p.
        let mut parent: Vec<Option<Option<usize>>> = vec![None; nodes.len()];
        let mut stack: Vec<(usize, Option<usize>, Mat4)> = roots
            .iter()
            .rev()
            .map(|&i| (i, None, Mat4::IDENTITY))
            .collect();
        while let Some((i, from, parent_world)) = stack.pop() {
            let (Some(node), Some(slot)) = (nodes.get(i), parent.get(i).copied()) else {
                return Err(Error::invalid(format!("node {i}"), "does not exist"));
            };
            if let Some(first) = slot {
                return Err(Error::invalid(
                    node_label(node),
                    reached_twice(&parent, i, first, from),
                ));
            }
            parent[i] = Some(from);
            let world = parent_world * Mat4::from_cols_array_2d(&node.transform().matrix());
            if !world.is_finite() {
                return Err(Error::invalid(
                    node_label(node),
                    "its world transform is not finite",
                ));
            }
            self.visit(node, world)?;
            let children: Vec<usize> = node.children().map(|c| c.index()).collect();
            stack.extend(children.iter().rev().map(|&c| (c, Some(i), world)));
        }
        if scene.is_none() {
            // Without scenes every parentless node is a root, so a node not reached from one
            // lies on (or below) a cycle.
            if let Some(i) = parent.iter().position(Option::is_none) {
                return Err(Error::invalid(
                    format!("node {i}"),
                    "is on (or below) a cycle in the node hierarchy: no parentless node leads to it",
                ));
            }
        }
        Ok(())
    }

    /// Imports what a node carries: a mesh instance, a light, a camera.
    fn visit(&mut self, node: &gltf::Node, world: Mat4) -> Result<()> {
        if node.skin().is_some() {
            self.warn("skins", || {
                "skins are not supported; skinned meshes are imported unposed".to_owned()
            });
        }
        if let Some(mesh) = node.mesh() {
            self.add_instance(node, &mesh, world)?;
        }
        if let Some(light) = node.light() {
            self.add_light(node, &light, world)?;
        }
        if let Some(camera) = node.camera() {
            self.add_camera(node, camera.index(), world)?;
        }
        Ok(())
    }

    /// Adds every primitive of `mesh` transformed by `world`: positions by the matrix, normals
    /// by its inverse transpose; a mirroring matrix reverses the winding so the front face stays
    /// counter-clockwise.
    fn add_instance(&mut self, node: &gltf::Node, mesh: &gltf::Mesh, world: Mat4) -> Result<()> {
        let m = mesh.index();
        let linear = Mat3::from_mat4(world);
        let det = linear.determinant();
        let normal_matrix = Some(linear.inverse().transpose())
            .filter(|n| det != 0.0 && n.is_finite())
            // A singular transform flattens every triangle (all are then dropped as
            // degenerate); any finite normal matrix will do.
            .unwrap_or(Mat3::IDENTITY);
        let mirror = det < 0.0;
        let before = self.scene.triangles.len();
        let mut candidates = 0;
        for prim in mesh.primitives() {
            let p = prim.index();
            let material = match prim.material().index() {
                Some(i) => u32::try_from(i).unwrap_or(u32::MAX),
                None => self.default_material(),
            };
            if !self.decoded.contains_key(&(m, p)) {
                let decoded = self.decode(mesh, &prim)?;
                self.decoded.insert((m, p), decoded);
            }
            let Some(d) = self.decoded.get(&(m, p)) else {
                continue;
            };
            let positions: Vec<Vec3> = d
                .positions
                .iter()
                .map(|&v| world.transform_point3(v))
                .collect();
            let what = format!(
                "{} (world space, {})",
                primitive_label(m, mesh.name(), p),
                node_label(node)
            );
            check_finite(&positions, &what)?;
            let normals: Vec<Vec3> = d
                .normals
                .iter()
                .map(|&n| (normal_matrix * n).normalize_or_zero())
                .collect();
            let triangles: Vec<[u32; 3]> = if mirror {
                d.triangles.iter().map(|&[a, b, c]| [a, c, b]).collect()
            } else {
                d.triangles.clone()
            };
            candidates += triangles.len();
            let mut attributes = d.attributes.clone();
            for t in &mut attributes.tangents {
                let xyz = (linear * t.truncate()).normalize_or_zero();
                *t = xyz.extend(if mirror { -t.w } else { t.w });
            }
            self.scene
                .add_mesh_with(&positions, &normals, &attributes, &triangles, material)?;
        }
        self.instances += 1;
        if candidates > 0 && self.scene.triangles.len() == before && self.all_degenerate.is_none() {
            self.all_degenerate = Some((mesh_label(m, mesh.name()), candidates));
        }
        Ok(())
    }

    /// Reads and checks one primitive: mode, POSITION, NORMAL, indices, triangulation.
    fn decode(&mut self, mesh: &gltf::Mesh, prim: &gltf::Primitive) -> Result<Decoded> {
        let label = primitive_label(mesh.index(), mesh.name(), prim.index());
        let mode = prim.mode();
        if !matches!(
            mode,
            Mode::Triangles | Mode::TriangleStrip | Mode::TriangleFan
        ) {
            return Err(Error::invalid(
                label,
                format!(
                    "mode {} is not supported (only TRIANGLES, TRIANGLE_STRIP and TRIANGLE_FAN)",
                    mode_name(mode)
                ),
            ));
        }
        let accessor_label = |acc: &gltf::Accessor, semantic: &str| {
            format!("{label}, accessor {} ({semantic})", acc.index())
        };
        let Some(pos) = prim.get(&Semantic::Positions) else {
            return Err(Error::invalid(
                label,
                "has no POSITION attribute (required)",
            ));
        };
        let what = accessor_label(&pos, "POSITION");
        let positions = self.buffers.read_vec3(&pos, &what)?;
        check_finite(&positions, &what)?;
        let normals = match prim.get(&Semantic::Normals) {
            Some(acc) => {
                let what = accessor_label(&acc, "NORMAL");
                let normals = self.buffers.read_vec3(&acc, &what)?;
                if normals.len() != positions.len() {
                    return Err(Error::invalid(
                        what,
                        format!(
                            "has {} elements but POSITION has {}",
                            normals.len(),
                            positions.len()
                        ),
                    ));
                }
                check_finite(&normals, &what)?;
                normals
            }
            None => Vec::new(),
        };
        let n = positions.len();
        let Ok(n32) = u32::try_from(n) else {
            return Err(Error::invalid(
                accessor_label(&pos, "POSITION"),
                format!("{n} vertices are more than 32-bit indices address"),
            ));
        };
        let indices: Vec<u32> = match prim.indices() {
            Some(acc) => {
                let what = accessor_label(&acc, "indices");
                let indices = self.buffers.read_indices(&acc, &what)?;
                if let Some((k, v)) = indices.iter().enumerate().find(|&(_, &v)| v >= n32) {
                    return Err(Error::invalid(
                        what,
                        format!("index {k} is {v}, out of range for {n} vertices"),
                    ));
                }
                indices
            }
            None => (0..n32).collect(),
        };
        if mode == Mode::Triangles && !indices.len().is_multiple_of(3) {
            self.warn("triangle-remainder", || {
                format!(
                    "{label}: {} indices are not a whole number of triangles; the last {} \
                     ignored",
                    indices.len(),
                    indices.len() % 3
                )
            });
        }
        if prim.morph_targets().next().is_some() {
            self.warn("morph-targets", || {
                format!("morph targets are not supported (first in {label}); ignored")
            });
        }
        use gltf::accessor::Dimensions;
        let attribute = |semantic: Semantic, dims: &[Dimensions], normalized: bool, pad: f32| {
            let Some(acc) = prim.get(&semantic) else {
                return Ok(Vec::new());
            };
            let what = accessor_label(&acc, &semantic.to_string());
            let values = self
                .buffers
                .read_floats(&acc, &what, dims, normalized, pad)?;
            if values.len() != positions.len() {
                return Err(Error::invalid(
                    what,
                    format!(
                        "has {} elements but POSITION has {}",
                        values.len(),
                        positions.len()
                    ),
                ));
            }
            if values.iter().flatten().any(|v| !v.is_finite()) {
                return Err(Error::invalid(what, "a value is not finite"));
            }
            Ok(values)
        };
        let uv = |v: Vec<[f32; 4]>| {
            v.into_iter()
                .map(|[u, v, _, _]| glam::Vec2::new(u, v))
                .collect()
        };
        let mut attributes = super::VertexAttributes {
            uv0: uv(attribute(
                Semantic::TexCoords(0),
                &[Dimensions::Vec2],
                true,
                0.0,
            )?),
            uv1: uv(attribute(
                Semantic::TexCoords(1),
                &[Dimensions::Vec2],
                true,
                0.0,
            )?),
            tangents: attribute(Semantic::Tangents, &[Dimensions::Vec4], false, 1.0)?
                .into_iter()
                .map(glam::Vec4::from_array)
                .collect(),
            colors: attribute(
                Semantic::Colors(0),
                &[Dimensions::Vec3, Dimensions::Vec4],
                true,
                1.0,
            )?
            .into_iter()
            .map(glam::Vec4::from_array)
            .collect(),
        };
        let mut positions = positions;
        let mut normals = normals;
        let mut triangles = triangulate(mode, &indices);
        // A normal texture without TANGENT: MikkTSpace tangents (as the specification asks)
        // on the normal texture's coordinate set, per triangle corner.
        let normal_set = prim
            .material()
            .index()
            .and_then(|i| self.scene.materials.get(i))
            .and_then(|m| m.textures.normal.as_ref())
            .map(|t| t.tex_coord);
        if let Some(set) = normal_set
            && attributes.tangents.is_empty()
        {
            let uvs = if set == 0 {
                &attributes.uv0
            } else {
                &attributes.uv1
            };
            if uvs.is_empty() {
                self.warn("normal-texture-uv", || {
                    format!("{label}: its material's normal texture reads TEXCOORD_{set}, which it lacks; the normal texture is not applied")
                });
            } else {
                (positions, normals, attributes, triangles) =
                    generate_tangents(&positions, &normals, &attributes, &triangles, set);
            }
        }
        if normals.is_empty() {
            // glTF: without NORMAL, flat normals; a zero normal makes the kernels use the
            // triangle's geometric normal.
            normals = vec![Vec3::ZERO; positions.len()];
        }
        Ok(Decoded {
            positions,
            normals,
            attributes,
            triangles,
        })
    }

    /// A `KHR_lights_punctual` light in world space; the light shines down its local −Z.
    fn add_light(
        &mut self,
        node: &gltf::Node,
        light: &gltf::khr_lights_punctual::Light,
        world: Mat4,
    ) -> Result<()> {
        let what = format!("light {} ({})", light.index(), node_label(node));
        let colour = Vec3::from(light.color());
        let strength = light.intensity();
        if !(colour.is_finite() && strength.is_finite())
            || colour.min_element() < 0.0
            || strength < 0.0
        {
            return Err(Error::invalid(
                what,
                format!("colour {colour} and intensity {strength} must be finite and non-negative"),
            ));
        }
        if light.range().is_some() {
            self.warn("light-range", || {
                "KHR_lights_punctual range is ignored: lights fall off with the inverse square \
                 of distance everywhere"
                    .to_owned()
            });
        }
        // Radiometric as it stands (docs/architecture.md, Conventions): no 683 lm/W.
        let intensity = colour * strength;
        let position = world.transform_point3(Vec3::ZERO);
        let direction = world.transform_vector3(Vec3::NEG_Z).normalize_or_zero();
        let needs_direction = || {
            Error::invalid(
                what.clone(),
                "its node transform is singular, so it has no direction",
            )
        };
        use gltf::khr_lights_punctual::Kind;
        let light = match light.kind() {
            Kind::Point => PunctualLight::Point {
                position,
                intensity,
            },
            Kind::Directional if direction == Vec3::ZERO => return Err(needs_direction()),
            Kind::Directional => PunctualLight::Directional {
                direction,
                irradiance: intensity,
            },
            Kind::Spot { .. } if direction == Vec3::ZERO => return Err(needs_direction()),
            Kind::Spot {
                inner_cone_angle,
                outer_cone_angle,
            } => {
                let (mut inner, outer) = (inner_cone_angle, outer_cone_angle);
                let half_pi = std::f32::consts::FRAC_PI_2;
                if !(0.0 <= inner && 0.0 < outer && outer <= half_pi) {
                    return Err(Error::invalid(
                        what,
                        format!(
                            "spot cone angles inner {inner} and outer {outer} must satisfy \
                             0 <= inner < outer <= pi/2"
                        ),
                    ));
                }
                if inner >= outer {
                    // Exporters write inner == outer for a hard-edged cone; keep the
                    // smooth step's interval non-empty.
                    inner = outer * (1.0 - 1e-3);
                    self.warn("spot-cone", || {
                        format!(
                            "{what}: innerConeAngle {inner_cone_angle} is not below \
                             outerConeAngle {outer}; using a hard edge (inner = {inner})"
                        )
                    });
                }
                PunctualLight::Spot {
                    position,
                    direction,
                    intensity,
                    inner_cone: inner,
                    outer_cone: outer,
                }
            }
        };
        self.scene.add_light(light);
        Ok(())
    }

    /// The first perspective camera in traversal order becomes the scene camera.
    fn add_camera(&mut self, node: &gltf::Node, index: usize, world: Mat4) -> Result<()> {
        let what = format!("camera {index} ({})", node_label(node));
        let Some(camera) = self.doc.as_json().cameras.get(index) else {
            return Err(Error::invalid(what, "does not exist"));
        };
        match camera.type_ {
            Checked::Valid(json::camera::Type::Perspective) => {
                let Some(perspective) = camera.perspective.as_ref() else {
                    return Err(Error::invalid(
                        what,
                        "is of type perspective but has no perspective object",
                    ));
                };
                let yfov = perspective.yfov;
                if !(yfov > 0.0 && yfov < std::f32::consts::PI) {
                    return Err(Error::invalid(
                        what,
                        format!("yfov {yfov} must be in (0, pi) radians"),
                    ));
                }
                // The camera frame without the node's scale.
                let (_, rotation, translation) = world.to_scale_rotation_translation();
                let world_from_camera =
                    Mat4::from_rotation_translation(rotation.normalize(), translation);
                if !world_from_camera.is_finite() {
                    return Err(Error::invalid(
                        what,
                        "its node transform is singular, so it has no orientation",
                    ));
                }
                let camera_value = Camera {
                    world_from_camera,
                    yfov,
                    source: CameraSource::Gltf(node.index()),
                };
                if self.camera.is_none() {
                    self.camera = Some(camera_value);
                }
                let name = camera
                    .name
                    .clone()
                    .or_else(|| node.name().map(str::to_owned))
                    .unwrap_or_else(|| format!("camera {index}"));
                self.scene.cameras.push(super::SceneCamera {
                    name,
                    camera: camera_value,
                    aspect_ratio: perspective.aspect_ratio,
                });
            }
            _ => self.warn("orthographic-camera", || {
                format!("{what}: orthographic cameras are not supported; skipped")
            }),
        }
        Ok(())
    }

    fn finish(mut self) -> Result<Scene> {
        if self.scene.triangles.is_empty() && self.scene.lights.is_empty() {
            return Err(match self.all_degenerate {
                Some((mesh, n)) => Error::invalid(
                    mesh,
                    format!(
                        "all {n} of its triangles are degenerate (zero area), and the scene has \
                         no triangles"
                    ),
                ),
                None => Error::invalid(
                    "scene",
                    "no triangles and no punctual lights: nothing to render",
                ),
            });
        }
        self.scene.camera = match self.camera {
            Some(camera) => camera,
            None => {
                let points = self.scene.lights.iter().filter_map(|l| match *l {
                    PunctualLight::Point { position, .. }
                    | PunctualLight::Spot { position, .. } => Some((position, position)),
                    PunctualLight::Directional { .. } => None,
                });
                let (lo, hi) = self
                    .scene
                    .bounds()
                    .into_iter()
                    .chain(points)
                    .reduce(|(lo, hi), (l, h)| (lo.min(l), hi.max(h)))
                    .unwrap_or((Vec3::splat(-1.0), Vec3::splat(1.0)));
                Camera::framing(lo, hi)
            }
        };
        self.scene.stats.mesh_instances = self.instances;
        Ok(self.scene)
    }
}

/// Unwelds a primitive into one vertex per triangle corner and gives each MikkTSpace
/// tangents on texture coordinate set `set` (v flipped to MikkTSpace's v-up convention, so
/// that the bitangent points up the image, the normal texture's +Y); without normals, the
/// corners get their triangle's (flat) normal, as glTF asks where NORMAL is absent.
fn generate_tangents(
    positions: &[Vec3],
    normals: &[Vec3],
    attributes: &super::VertexAttributes,
    triangles: &[[u32; 3]],
    set: u32,
) -> (Vec<Vec3>, Vec<Vec3>, super::VertexAttributes, Vec<[u32; 3]>) {
    let corners: Vec<usize> = triangles.iter().flatten().map(|&i| i as usize).collect();
    // An attribute per corner (none where the primitive has none).
    fn pick<T: Copy>(corners: &[usize], v: &[T]) -> Vec<T> {
        if v.is_empty() {
            Vec::new()
        } else {
            corners.iter().map(|&i| v[i]).collect()
        }
    }
    let p = pick(&corners, positions);
    let n: Vec<Vec3> = if normals.is_empty() {
        p.chunks_exact(3)
            .flat_map(|t| [(t[1] - t[0]).cross(t[2] - t[0]).normalize_or_zero(); 3])
            .collect()
    } else {
        pick(&corners, normals)
    };
    let uv0 = pick(&corners, &attributes.uv0);
    let uv1 = pick(&corners, &attributes.uv1);
    let colors = pick(&corners, &attributes.colors);
    let tangents = texture::mikktspace_tangents(&p, &n, if set == 0 { &uv0 } else { &uv1 });
    let tris = (0..triangles.len() as u32)
        .map(|t| [3 * t, 3 * t + 1, 3 * t + 2])
        .collect();
    (
        p,
        n,
        super::VertexAttributes {
            uv0,
            uv1,
            tangents,
            colors,
        },
        tris,
    )
}

/// `KHR_texture_transform` from its JSON (where the gltf crate does not parse it: on
/// `normalTexture`): the matrix and the texCoord override.
fn transform_from_json(v: &json::Value) -> ([[f32; 3]; 2], Option<u32>) {
    let pair = |key: &str, default: [f32; 2]| {
        v.get(key)
            .and_then(|a| a.as_array())
            .filter(|a| a.len() == 2)
            .map(|a| [0, 1].map(|k| a[k].as_f64().unwrap_or(f64::from(default[k])) as f32))
            .unwrap_or(default)
    };
    let rotation = v.get("rotation").and_then(|r| r.as_f64()).unwrap_or(0.0) as f32;
    let tex_coord = v
        .get("texCoord")
        .and_then(|t| t.as_u64())
        .map(|t| t.min(u64::from(u32::MAX)) as u32);
    (
        texture::texture_transform(
            pair("offset", [0.0, 0.0]),
            rotation,
            pair("scale", [1.0, 1.0]),
        ),
        tex_coord,
    )
}

/// `node 4 "Lamp"` (or `node 4`).
fn node_label(node: &gltf::Node) -> String {
    match node.name() {
        Some(name) => format!("node {} \"{name}\"", node.index()),
        None => format!("node {}", node.index()),
    }
}

/// Why node `i`, first reached from `first` (None: listed as a root), is reached again from
/// `again`: a cycle if `i` is an ancestor of `again`, else a second parent.
fn reached_twice(
    parent: &[Option<Option<usize>>],
    i: usize,
    first: Option<usize>,
    again: Option<usize>,
) -> String {
    let from = |p: Option<usize>| match p {
        Some(p) => format!("node {p}"),
        None => "the scene's root list".to_owned(),
    };
    // Walk up from `again`; the chain of reached nodes is a tree, so it ends within n steps.
    let mut cursor = again;
    for _ in 0..=parent.len() {
        match cursor {
            Some(c) if c == i => {
                return format!(
                    "is reachable twice: the node hierarchy has a cycle (node {i} is an ancestor \
                     of {}, which lists it as a child)",
                    from(again)
                );
            }
            Some(c) => cursor = parent.get(c).copied().flatten().flatten(),
            None => break,
        }
    }
    format!(
        "is reachable twice, from {} and from {}: a node may have only one parent",
        from(first),
        from(again)
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn strips_alternate_winding_and_fans_pivot_on_the_first_vertex() {
        assert_eq!(
            triangulate(Mode::TriangleStrip, &[0, 1, 2, 3, 4]),
            vec![[0, 1, 2], [1, 3, 2], [2, 3, 4]]
        );
        assert_eq!(
            triangulate(Mode::TriangleFan, &[0, 1, 2, 3]),
            vec![[1, 2, 0], [2, 3, 0]]
        );
        assert_eq!(triangulate(Mode::Triangles, &[0, 1, 2, 3]), vec![[0, 1, 2]]);
        assert!(triangulate(Mode::TriangleStrip, &[0, 1]).is_empty());
        assert!(triangulate(Mode::TriangleFan, &[]).is_empty());
    }

    #[test]
    fn reached_twice_tells_a_cycle_from_a_second_parent() {
        // 0 → 1 → 2; 2 lists 0 again: a cycle.
        let parent = vec![Some(None), Some(Some(0)), Some(Some(1))];
        assert!(reached_twice(&parent, 0, None, Some(2)).contains("cycle"));
        // 0 → 2 and 1 → 2: two parents.
        let parent = vec![Some(None), Some(None), Some(Some(0))];
        assert!(reached_twice(&parent, 2, Some(0), Some(1)).contains("only one parent"));
    }
}
