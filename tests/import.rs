//! glTF import: the scene assets load as described, transforms and windings are right, and
//! every malformed file of `tests/data/malformed/` fails with the right error variant and a
//! message that names the problem. No GPU needed.
//!
//! The files are written by `python3 assets/scenes/make_scenes.py`.

use glam::Vec3;
use std::f32::consts::PI;
use std::path::PathBuf;
use veach::scene::CameraSource;
use veach::{Error, Material, PunctualLight, Scene};

fn data(name: &str) -> PathBuf {
    PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/data")).join(name)
}

fn cornell_box_path() -> PathBuf {
    PathBuf::from(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../assets/scenes/cornell-box.gltf"
    ))
}

fn load(name: &str) -> Scene {
    Scene::from_gltf(data(name)).unwrap_or_else(|e| panic!("{name}: {e}"))
}

fn malformed(name: &str) -> Error {
    match Scene::from_gltf(data(&format!("malformed/{name}"))) {
        Ok(_) => panic!("{name} loaded, but it is malformed"),
        Err(e) => e,
    }
}

fn read(name: &str) -> Vec<u8> {
    std::fs::read(data(name)).unwrap()
}

/// Asserts the message of `err` contains every needle.
fn assert_mentions(err: &Error, needles: &[&str]) {
    let message = err.to_string();
    for needle in needles {
        assert!(
            message.contains(needle),
            "error message lacks {needle:?}: {message}"
        );
    }
}

/// The `what` and `problem` of an `Error::InvalidScene`.
fn invalid_scene(err: &Error) -> (&str, &str) {
    match err {
        Error::InvalidScene { what, problem } => (what, problem),
        other => panic!("expected Error::InvalidScene, got {other:?}: {other}"),
    }
}

fn gltf_message(err: &Error) -> &str {
    match err {
        Error::Gltf(message) => message,
        other => panic!("expected Error::Gltf, got {other:?}: {other}"),
    }
}

fn close(a: Vec3, b: Vec3) -> bool {
    (a - b).abs().max_element() < 1e-5
}

/// Unnormalised geometric normal (b − a) × (c − a) of triangle `t`.
fn geometric_normal(s: &Scene, t: usize) -> Vec3 {
    let [a, b, c] = s.triangle_positions(t);
    (b - a).cross(c - a)
}

/// The triangle whose vertices are `expected` (in any rotation or order).
fn find_triangle(s: &Scene, expected: [Vec3; 3]) -> usize {
    (0..s.triangles.len())
        .find(|&t| {
            let p = s.triangle_positions(t);
            expected.iter().all(|&e| p.iter().any(|&q| close(q, e)))
        })
        .unwrap_or_else(|| panic!("no triangle {expected:?} in {:?}", s.positions))
}

// ---- malformed input ------------------------------------------------------------------------

#[test]
fn truncated_glb_is_a_gltf_error_saying_truncated() {
    let err = malformed("truncated.glb");
    let message = gltf_message(&err);
    assert!(message.contains("truncated"), "{message}");
    assert!(
        message.contains("820"),
        "names the declared length: {message}"
    );
}

#[test]
fn glb_chunk_length_past_end_of_file_is_rejected() {
    let err = malformed("glb-chunk-past-end.glb");
    let message = gltf_message(&err);
    assert!(message.contains("BIN chunk"), "{message}");
    assert!(message.contains("65536"), "{message}");
    assert!(message.contains("past the end"), "{message}");
}

#[test]
fn accessor_past_its_buffer_view_names_mesh_primitive_accessor_and_semantic() {
    let err = malformed("accessor-past-view.gltf");
    let (what, problem) = invalid_scene(&err);
    assert!(
        what.contains("mesh 0 \"Past\" primitive 0")
            && what.contains("accessor 2")
            && what.contains("POSITION"),
        "{what}"
    );
    assert!(
        problem.contains("past the end of its buffer view"),
        "{problem}"
    );
}

#[test]
fn index_out_of_range_names_the_index_accessor_and_value() {
    let err = malformed("index-out-of-range.gltf");
    let (what, problem) = invalid_scene(&err);
    assert!(
        what.contains("mesh 0 \"Tri\" primitive 0, accessor 2 (indices)"),
        "{what}"
    );
    assert!(
        problem.contains("is 7, out of range for 3 vertices"),
        "{problem}"
    );
}

#[test]
fn nan_position_names_the_position_accessor() {
    let err = malformed("nan-position.gltf");
    let (what, problem) = invalid_scene(&err);
    assert!(what.contains("accessor 0 (POSITION)"), "{what}");
    assert!(problem.contains("element 1 is not finite"), "{problem}");
}

#[test]
fn inf_position_names_the_position_accessor() {
    let err = malformed("inf-position.gltf");
    let (what, problem) = invalid_scene(&err);
    assert!(what.contains("mesh 0 \"Inf\""), "{what}");
    assert!(what.contains("accessor 0 (POSITION)"), "{what}");
    assert!(
        problem.contains("element 2 is not finite") && problem.contains("inf"),
        "{problem}"
    );
}

#[test]
fn zero_area_only_scene_names_the_mesh_and_says_no_triangles() {
    let err = malformed("zero-area-only.gltf");
    let (what, problem) = invalid_scene(&err);
    assert_eq!(what, "mesh 0 \"Flat\"");
    assert!(problem.contains("no triangles"), "{problem}");
    assert!(
        problem.contains("all 2 of its triangles are degenerate"),
        "{problem}"
    );
}

#[test]
fn node_cycle_is_detected_naming_the_node() {
    let err = malformed("node-cycle.gltf");
    let (what, problem) = invalid_scene(&err);
    assert_eq!(what, "node 0 \"A\"");
    assert!(problem.contains("cycle"), "{problem}");
}

#[test]
fn missing_external_buffer_file_is_an_io_error_naming_the_file() {
    match malformed("missing-buffer-file.gltf") {
        Error::Io { path, source } => {
            assert!(
                path.ends_with("malformed/missing.bin"),
                "{}",
                path.display()
            );
            assert_eq!(source.kind(), std::io::ErrorKind::NotFound);
        }
        other => panic!("expected Error::Io, got {other:?}"),
    }
}

#[test]
fn external_buffer_from_a_slice_names_the_uri() {
    let err = Scene::from_gltf_slice(&read("malformed/missing-buffer-file.gltf")).unwrap_err();
    let message = gltf_message(&err);
    assert!(
        message.contains("buffer 0") && message.contains("\"missing.bin\""),
        "{message}"
    );
    assert!(message.contains("no base directory"), "{message}");
}

#[test]
fn bad_base64_names_the_buffer_and_the_bad_character() {
    let err = malformed("bad-base64.gltf");
    let message = gltf_message(&err);
    assert!(message.contains("buffer 0"), "{message}");
    assert!(message.contains("base64"), "{message}");
    assert!(message.contains("'!' at character 4"), "{message}");
}

#[test]
fn draco_required_is_an_unsupported_extension() {
    match malformed("draco-required.gltf") {
        Error::UnsupportedExtension(ext) => assert_eq!(ext, "KHR_draco_mesh_compression"),
        other => panic!("expected Error::UnsupportedExtension, got {other:?}"),
    }
}

#[test]
fn quantization_required_is_an_unsupported_extension() {
    let err = malformed("quantization-required.gltf");
    assert!(matches!(&err, Error::UnsupportedExtension(ext) if ext == "KHR_mesh_quantization"));
    assert_mentions(&err, &["KHR_mesh_quantization"]);
}

#[test]
fn invalid_utf8_json_is_a_gltf_error() {
    let err = malformed("invalid-utf8.gltf");
    let message = gltf_message(&err);
    assert!(message.contains("not valid UTF-8"), "{message}");
}

#[test]
fn empty_file_is_a_gltf_error() {
    let err = malformed("empty.gltf");
    assert!(gltf_message(&err).contains("empty (0 bytes)"), "{err}");
    let err = Scene::from_gltf_slice(&[]).unwrap_err();
    assert!(gltf_message(&err).contains("empty"), "{err}");
}

#[test]
fn huge_declared_buffer_length_is_rejected_before_allocating() {
    let err = malformed("huge-buffer.gltf");
    let message = gltf_message(&err);
    assert!(
        message.contains("buffer 0") && message.contains("byteLength 1000000000000000"),
        "{message}"
    );
    assert!(message.contains("data URI"), "{message}");
}

#[test]
fn points_mode_names_mesh_and_primitive() {
    let err = malformed("points-mode.gltf");
    let (what, problem) = invalid_scene(&err);
    assert_eq!(what, "mesh 0 \"Dots\" primitive 0");
    assert!(
        problem.contains("mode POINTS is not supported"),
        "{problem}"
    );
}

#[test]
fn missing_position_names_mesh_and_primitive() {
    let err = malformed("missing-position.gltf");
    let (what, problem) = invalid_scene(&err);
    assert_eq!(what, "mesh 0 \"NoPosition\" primitive 0");
    assert!(problem.contains("no POSITION"), "{problem}");
}

#[test]
fn every_malformed_file_fails_from_a_path_and_from_a_slice() {
    let dir = data("malformed");
    let mut files: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    files.sort();
    assert!(files.len() >= 17, "{files:?}");
    for file in files {
        let name = file.file_name().unwrap().to_string_lossy().into_owned();
        match Scene::from_gltf(&file) {
            Ok(_) => panic!("{name} loaded"),
            Err(err) => eprintln!("{name}: {err}"),
        }
        let bytes = std::fs::read(&file).unwrap();
        assert!(
            Scene::from_gltf_slice(&bytes).is_err(),
            "{}",
            file.display()
        );
    }
}

#[test]
fn truncations_and_byte_flips_never_panic() {
    // Any outcome but a panic (or an abort from a huge allocation) is fine.
    let glb = read("triangle.glb");
    for len in 0..glb.len() {
        let _ = Scene::from_gltf_slice(&glb[..len]);
    }
    for at in 0..glb.len() {
        for flip in [0x01u8, 0x80, 0xff] {
            let mut bytes = glb.clone();
            bytes[at] ^= flip;
            let _ = Scene::from_gltf_slice(&bytes);
        }
    }
    let gltf = std::fs::read(cornell_box_path()).unwrap();
    for len in (0..gltf.len()).step_by(7) {
        assert!(Scene::from_gltf_slice(&gltf[..len]).is_err());
    }
}

/// Every number of the document, replaced in turn by each of a few hostile values.
fn number_mutations(doc: &serde_json::Value) -> Vec<serde_json::Value> {
    fn paths(v: &serde_json::Value, at: &mut Vec<String>, out: &mut Vec<String>) {
        match v {
            serde_json::Value::Number(_) => out.push(format!("/{}", at.join("/"))),
            serde_json::Value::Array(items) => {
                for (i, item) in items.iter().enumerate() {
                    at.push(i.to_string());
                    paths(item, at, out);
                    at.pop();
                }
            }
            serde_json::Value::Object(map) => {
                for (key, item) in map {
                    at.push(key.replace('~', "~0").replace('/', "~1"));
                    paths(item, at, out);
                    at.pop();
                }
            }
            _ => {}
        }
    }
    let mut pointers = Vec::new();
    paths(doc, &mut Vec::new(), &mut pointers);
    let hostile = [
        serde_json::json!(0),
        serde_json::json!(-1),
        serde_json::json!(3),
        serde_json::json!(1.5),
        serde_json::json!(4294967295u64),
        serde_json::json!(18446744073709551615u64),
        serde_json::json!(1e38),
    ];
    let mut out = Vec::new();
    for pointer in &pointers {
        for value in &hostile {
            let mut mutated = doc.clone();
            if let Some(slot) = mutated.pointer_mut(pointer) {
                *slot = value.clone();
                out.push(mutated);
            }
        }
    }
    out
}

#[test]
fn json_number_mutations_never_panic() {
    for name in [
        "transforms.gltf",
        "lights.gltf",
        "textured.gltf",
        "degenerate.gltf",
    ] {
        let doc: serde_json::Value = serde_json::from_slice(&read(name)).unwrap();
        let mutations = number_mutations(&doc);
        assert!(mutations.len() > 100, "{name}");
        for mutated in mutations {
            let bytes = serde_json::to_vec(&mutated).unwrap();
            let _ = Scene::from_gltf_slice(&bytes);
        }
    }
}

// ---- the Cornell box ------------------------------------------------------------------------

/// The measured light is 130 mm × 105 mm, at 279.6 mm per unit.
const LIGHT_AREA: f32 = 130.0 * 105.0 / (279.6 * 279.6);

fn cornell_box() -> Scene {
    Scene::from_gltf(cornell_box_path()).unwrap()
}

#[test]
fn cornell_box_loads_with_32_triangles_and_diffuse_materials() {
    let s = cornell_box();
    // 5 walls, 5 faces per block, the light: 16 quads.
    assert_eq!(s.triangles.len(), 32);
    assert_eq!(s.stats.degenerate_triangles, 0);
    assert_eq!(s.stats.mesh_instances, 4);
    assert!(s.stats.warnings.is_empty(), "{:?}", s.stats.warnings);
    assert!(s.lights.is_empty());
    let names: Vec<_> = s.materials.iter().map(|m| m.name.as_deref()).collect();
    assert_eq!(
        names,
        [Some("white"), Some("red"), Some("green"), Some("light")]
    );
    let expected = [
        Vec3::new(0.725, 0.71, 0.68),
        Vec3::new(0.63, 0.065, 0.05),
        Vec3::new(0.14, 0.45, 0.091),
        Vec3::splat(0.78),
    ];
    for (m, colour) in s.materials.iter().zip(expected) {
        assert!(close(m.base_color, colour), "{m:?}");
        // Pure Lambert: non-metal, rough, no specular lobe.
        let lambert = Material {
            name: m.name.clone(),
            emissive_factor: m.emissive_factor,
            emissive_strength: m.emissive_strength,
            ..Material::diffuse(m.base_color)
        };
        assert_eq!(*m, lambert);
    }
    let (lo, hi) = s.bounds().unwrap();
    assert!(lo.cmpge(Vec3::splat(-1.0)).all() && hi.cmple(Vec3::splat(1.0)).all());
}

#[test]
fn cornell_box_red_wall_is_left_and_green_wall_right() {
    let s = cornell_box();
    for (t, &m) in s.triangle_materials.iter().enumerate() {
        let xs = s.triangle_positions(t).map(|p| p.x);
        match s.materials[m as usize].name.as_deref() {
            Some("red") => assert!(xs.iter().all(|&x| (x + 555.0 / 2.0 / 279.6).abs() < 1e-5)),
            Some("green") => assert!(xs.iter().all(|&x| (x - 555.0 / 2.0 / 279.6).abs() < 1e-5)),
            _ => {}
        }
    }
}

#[test]
fn cornell_box_windings_agree_with_its_normals() {
    let s = cornell_box();
    for t in 0..s.triangles.len() {
        let n = geometric_normal(&s, t).normalize();
        for &v in &s.triangles[t] {
            let shading = s.normals[v as usize];
            assert!(n.dot(shading) > 0.999, "triangle {t}: {n} vs {shading}");
        }
    }
}

#[test]
fn cornell_box_has_one_downward_emitter_group_of_radiance_17_12_4() {
    let s = cornell_box();
    let emitters = s.emissive_triangles();
    assert_eq!(emitters.len(), 2);
    let ceiling = s.bounds().unwrap().1.y;
    for e in &emitters {
        let t = e.triangle as usize;
        let m = &s.materials[s.triangle_materials[t] as usize];
        assert_eq!(m.name.as_deref(), Some("light"));
        assert!(!m.double_sided);
        assert!(
            close(m.emission(), Vec3::new(17.0, 12.0, 4.0)),
            "{}",
            m.emission()
        );
        assert!(m.emissive_factor.max_element() == 1.0);
        // Facing down (counter-clockwise seen from below), just under the ceiling.
        let n = geometric_normal(&s, t).normalize();
        assert!(close(n, Vec3::NEG_Y), "{n}");
        let y = s.triangle_positions(t)[0].y;
        assert!(y < ceiling && ceiling - y < 0.01, "{y} vs {ceiling}");
    }
}

#[test]
fn cornell_box_emitted_power_is_radiance_times_area_times_pi() {
    let s = cornell_box();
    let emitters = s.emissive_triangles();
    let area: f32 = emitters.iter().map(|e| e.area).sum();
    assert!((area - LIGHT_AREA).abs() < 1e-5 * LIGHT_AREA, "{area}");
    let power: Vec3 = emitters.iter().map(|e| e.power).sum();
    let expected = Vec3::new(17.0, 12.0, 4.0) * LIGHT_AREA * PI;
    assert!(
        (power - expected).abs().max_element() < 1e-4,
        "{power} vs {expected}"
    );
}

#[test]
fn cornell_box_camera_comes_from_the_file() {
    let s = cornell_box();
    assert_eq!(s.camera.source, CameraSource::Gltf(0));
    assert!((s.camera.yfov - 2.0 * (12.5f32 / 35.0).atan()).abs() < 1e-6);
    assert!((s.camera.yfov - 0.686).abs() < 1e-3);
    let eye = Vec3::new(0.0, 0.0, (279.6 + 800.0) / 279.6);
    assert!(close(s.camera.position(), eye), "{}", s.camera.position());
    let forward = s.camera.world_from_camera.transform_vector3(Vec3::NEG_Z);
    assert!(close(forward, Vec3::NEG_Z), "{forward}");
}

#[test]
fn cornell_box_from_a_slice_equals_from_its_path() {
    let bytes = std::fs::read(cornell_box_path()).unwrap();
    let a = Scene::from_gltf_slice(&bytes).unwrap();
    let b = cornell_box();
    assert_eq!(a.positions, b.positions);
    assert_eq!(a.triangles, b.triangles);
    assert_eq!(a.materials, b.materials);
    assert_eq!(a.camera, b.camera);
}

// ---- small valid files ----------------------------------------------------------------------

#[test]
fn triangle_glb_loads_with_the_default_material_and_a_framing_camera() {
    let s = Scene::from_gltf_slice(&read("triangle.glb")).unwrap();
    assert_eq!(s.triangles.len(), 1);
    assert_eq!(s.materials, [Material::default()]);
    assert_eq!(s.camera.source, CameraSource::Default);
    assert!(close(geometric_normal(&s, 0), Vec3::Z));
    assert!(s.stats.warnings.is_empty(), "{:?}", s.stats.warnings);
    let from_path = load("triangle.glb");
    assert_eq!(from_path.positions, s.positions);
}

#[test]
fn external_buffer_resolves_relative_to_the_file() {
    let s = load("triangle-external.gltf");
    assert_eq!(s.triangles.len(), 1);
    assert_eq!(
        s.positions,
        [Vec3::ZERO, Vec3::X, Vec3::Y],
        "same data as the embedded triangle"
    );
}

#[test]
fn transforms_compose_node_matrices_in_world_space() {
    let s = load("transforms.gltf");
    assert_eq!(s.triangles.len(), 3);
    assert_eq!(s.stats.mesh_instances, 3);
    // Mirror: T(3,0,0) S(-1,1,1).
    find_triangle(
        &s,
        [
            Vec3::new(3.0, 0.0, 0.0),
            Vec3::new(2.0, 0.0, 0.0),
            Vec3::new(3.0, 1.0, 0.0),
        ],
    );
    // Child of Parent: T(0,2,0) Rz(90°) · T(1,0,0) S(2).
    find_triangle(
        &s,
        [
            Vec3::new(0.0, 3.0, 0.0),
            Vec3::new(0.0, 5.0, 0.0),
            Vec3::new(-2.0, 3.0, 0.0),
        ],
    );
    find_triangle(
        &s,
        [
            Vec3::new(0.0, 0.0, -1.0),
            Vec3::new(1.0, 0.0, -1.0),
            Vec3::new(0.0, 1.0, -1.0),
        ],
    );
}

#[test]
fn mirrored_instance_winding_is_flipped_to_match_its_normal() {
    let s = load("transforms.gltf");
    let mirror = find_triangle(
        &s,
        [
            Vec3::new(3.0, 0.0, 0.0),
            Vec3::new(2.0, 0.0, 0.0),
            Vec3::new(3.0, 1.0, 0.0),
        ],
    );
    let nested = find_triangle(
        &s,
        [
            Vec3::new(0.0, 3.0, 0.0),
            Vec3::new(0.0, 5.0, 0.0),
            Vec3::new(-2.0, 3.0, 0.0),
        ],
    );
    for t in [mirror, nested] {
        let g = geometric_normal(&s, t).normalize();
        for &v in &s.triangles[t] {
            let n = s.normals[v as usize];
            // The inverse transpose of diag(-1, 1, 1) leaves +Z as it is, and the winding
            // follows it.
            assert!(close(n, Vec3::Z), "triangle {t} normal {n}");
            assert!(close(g, n), "triangle {t}: geometric {g} vs shading {n}");
        }
    }
}

/// A primitive without NORMAL gets no shading normals (zero: the kernels shade with the
/// triangle's geometric normal, flat, as glTF asks), and its geometric normal follows the
/// transformed winding.
#[test]
fn missing_normals_leave_the_flat_geometric_normal() {
    let s = load("transforms.gltf");
    let t = find_triangle(
        &s,
        [
            Vec3::new(0.0, 0.0, -1.0),
            Vec3::new(1.0, 0.0, -1.0),
            Vec3::new(0.0, 1.0, -1.0),
        ],
    );
    for &v in &s.triangles[t] {
        assert_eq!(s.normals[v as usize], Vec3::ZERO);
    }
    assert!(
        close(geometric_normal(&s, t), Vec3::Z),
        "{}",
        geometric_normal(&s, t)
    );
}

#[test]
fn degenerate_triangles_are_dropped_and_counted() {
    // Mesh "Mixed": one good, one zero-area, one repeated-index triangle; mesh "Flat": two
    // degenerate triangles only, which is no error while the scene keeps a triangle.
    let s = load("degenerate.gltf");
    assert_eq!(s.triangles.len(), 1);
    assert_eq!(s.stats.degenerate_triangles, 4);
    assert_eq!(s.stats.mesh_instances, 2);
}

/// A material whose texture's image file (`checker.png`) is missing: one warning naming the
/// image, the texture's slot and the material; the texture is left out.
#[test]
fn a_texture_whose_image_is_missing_yields_exactly_one_warning() {
    let s = load("textured.gltf");
    assert_eq!(s.stats.warnings.len(), 1, "{:?}", s.stats.warnings);
    let warning = &s.stats.warnings[0];
    assert!(warning.contains("checker.png"), "{warning}");
    assert!(s.materials[0].textures.base_color.is_none());
    assert!(warning.contains("baseColorTexture"), "{warning}");
    assert!(warning.contains("material 0 \"wood\""), "{warning}");
    assert_eq!(s.materials.len(), 2);
}

#[test]
fn sparse_accessor_without_a_view_and_a_strip_load() {
    let s = load("sparse.gltf");
    assert_eq!(s.positions, [Vec3::ZERO, Vec3::X, Vec3::Y]);
    assert_eq!(s.triangles, [[0, 1, 2]]);
    assert_eq!(s.normals[0], Vec3::ZERO, "no NORMAL: flat");
}

#[test]
fn punctual_lights_are_transformed_to_world_space() {
    let s = load("lights.gltf");
    assert_eq!(s.lights.len(), 4);
    match s.lights[0] {
        PunctualLight::Point {
            position,
            intensity,
        } => {
            assert!(close(position, Vec3::new(1.0, 2.0, 3.0)));
            assert!(close(intensity, Vec3::new(4.0, 2.0, 1.0)), "no 683 factor");
        }
        other => panic!("{other:?}"),
    }
    match s.lights[1] {
        PunctualLight::Spot {
            position,
            direction,
            intensity,
            inner_cone,
            outer_cone,
        } => {
            assert!(close(position, Vec3::new(0.0, 5.0, 0.0)));
            assert!(close(direction, Vec3::NEG_Y), "{direction}");
            assert!(close(intensity, Vec3::splat(10.0)));
            assert_eq!((inner_cone, outer_cone), (0.1, 0.5));
        }
        other => panic!("{other:?}"),
    }
    match s.lights[2] {
        PunctualLight::Directional {
            direction,
            irradiance,
        } => {
            assert!(
                close(direction, Vec3::NEG_Z),
                "unit despite the scaled parent"
            );
            assert!(close(irradiance, Vec3::new(1.0, 1.0, 2.0)));
        }
        other => panic!("{other:?}"),
    }
    match s.lights[3] {
        PunctualLight::Spot {
            inner_cone,
            outer_cone,
            intensity,
            ..
        } => {
            assert_eq!((inner_cone, outer_cone), (0.0, PI / 4.0));
            assert!(close(intensity, Vec3::ONE));
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn orthographic_camera_is_skipped_with_a_warning() {
    let s = load("lights.gltf");
    assert_eq!(s.camera.source, CameraSource::Default);
    assert_eq!(s.stats.warnings.len(), 1, "{:?}", s.stats.warnings);
    assert!(s.stats.warnings[0].contains("orthographic"));
}

// ---- every shipped scene --------------------------------------------------------------------

#[test]
fn every_shipped_scene_loads_with_emitters_and_a_camera() {
    let dir = PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../assets/scenes"));
    let mut paths: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "gltf"))
        .collect();
    paths.sort();
    assert!(paths.len() >= 7, "{paths:?}");
    // No shipped scene uses anything the importer warns about.
    let expected_warnings: &[&str] = &[];
    for path in &paths {
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        let s = Scene::from_gltf(path).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert!(!s.triangles.is_empty(), "{name}: no triangles");
        let emissive = s.emissive_triangles().len();
        assert!(
            emissive + s.lights.len() > 0,
            "{name}: no emissive triangle and no punctual light"
        );
        assert!(
            matches!(s.camera.source, CameraSource::Gltf(_)),
            "{name}: camera {:?}",
            s.camera.source
        );
        for w in &s.stats.warnings {
            println!("{name}: warning: {w}");
        }
        assert!(
            s.stats
                .warnings
                .iter()
                .all(|w| expected_warnings.iter().any(|e| w.contains(e))),
            "{name}: unexpected warnings {:?}",
            s.stats.warnings
        );
        assert_eq!(s.stats.degenerate_triangles, 0, "{name}");
        println!(
            "{name}: {} triangles, {} emissive, {} punctual lights, {} materials",
            s.triangles.len(),
            emissive,
            s.lights.len(),
            s.materials.len()
        );
        if name == "caustic-point.gltf" {
            assert_eq!(s.lights.len(), 1, "{name}: {:?}", s.lights);
            assert!(
                matches!(s.lights[0], PunctualLight::Point { .. }),
                "{name}: {:?}",
                s.lights[0]
            );
            assert!(
                s.materials.iter().any(|m| m.transmission > 0.0 && m.volume),
                "{name}: no transmissive material"
            );
        }
    }
}

/// The Khronos sample models import without a warning about an ignored feature, their
/// textures decoded (sizes as the images say), each carrying what it exists to test: vertex
/// colours (BoxVertexColors: more than four distinct), five materials sharing one texture
/// (TextureCoordinateTest).
#[test]
fn khronos_sample_models_import_with_their_textures_and_no_warning() {
    use veach_tests::{KHRONOS_ASSETS, khronos_asset};
    for name in KHRONOS_ASSETS {
        let s = Scene::from_gltf(khronos_asset(name)).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert!(
            s.stats.warnings.is_empty(),
            "{name}: {:?}",
            s.stats.warnings
        );
        assert!(!s.triangles.is_empty(), "{name}");
        for t in &s.textures {
            assert_eq!(
                t.texels.len() as u32,
                t.width * t.height,
                "{name}: {}",
                t.name
            );
            assert!(t.width > 1 && t.height > 1, "{name}: {}", t.name);
        }
        let n = s.positions.len();
        match *name {
            "BoxVertexColors" => {
                assert!(s.textures.is_empty());
                assert_eq!(s.attributes.colors.len(), n);
                let distinct: std::collections::HashSet<[u32; 4]> = s
                    .attributes
                    .colors
                    .iter()
                    .map(|c| c.to_array().map(f32::to_bits))
                    .collect();
                assert!(distinct.len() > 4, "{distinct:?}");
            }
            "TextureCoordinateTest" => {
                assert_eq!(s.materials.len(), 5);
                assert_eq!(s.textures.len(), 1);
                let textured = s
                    .materials
                    .iter()
                    .filter(|m| m.textures.base_color.is_some());
                assert_eq!(textured.count(), 4, "the four labelled squares");
                assert_eq!(s.attributes.uv0.len(), n);
            }
            _ => unreachable!(),
        }
    }
}

/// Standard base64 (for the hand-written documents below).
fn base64(bytes: &[u8]) -> String {
    const A: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut out = String::new();
    for c in bytes.chunks(3) {
        let n = (u32::from(c[0]) << 16)
            | (u32::from(*c.get(1).unwrap_or(&0)) << 8)
            | u32::from(*c.get(2).unwrap_or(&0));
        for k in 0..4 {
            if k <= c.len() {
                out.push(A[(n >> (18 - 6 * k) & 63) as usize] as char);
            } else {
                out.push('=');
            }
        }
    }
    out
}

/// A one-triangle document whose material's base colour texture is image `image_uri`.
fn textured_triangle(image_uri: &str) -> String {
    let mut bin = f32_bytes(&[[0.0f32, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]);
    bin.extend(f32_bytes(&[[0.0f32, 1.0], [1.0, 1.0], [0.0, 0.0]]));
    format!(
        r#"{{"asset":{{"version":"2.0"}},"scene":0,"scenes":[{{"nodes":[0]}}],"nodes":[{{"mesh":0}}],
        "meshes":[{{"primitives":[{{"attributes":{{"POSITION":0,"TEXCOORD_0":1}},"material":0}}]}}],
        "materials":[{{"pbrMetallicRoughness":{{"baseColorTexture":{{"index":0}}}}}}],
        "textures":[{{"source":0}}],"images":[{{"uri":"{image_uri}"}}],
        "buffers":[{{"byteLength":60,"uri":"data:application/octet-stream;base64,{}"}}],
        "bufferViews":[{{"buffer":0,"byteOffset":0,"byteLength":36}},{{"buffer":0,"byteOffset":36,"byteLength":24}}],
        "accessors":[{{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3","min":[0,0,0],"max":[1,1,0]}},
                     {{"bufferView":1,"componentType":5126,"count":3,"type":"VEC2"}}]}}"#,
        base64(&bin)
    )
}

/// Images as files next to the document decode (a PNG here: its texels read back, the UVs
/// with them); an image that is not PNG or JPEG (three zero bytes in a data URI, as a
/// KTX2 or WebP image without a PNG fallback would be) is one warning naming the image, and its
/// texture is left out: the factor alone.
#[test]
fn images_load_from_files_and_an_undecodable_one_is_a_warning_naming_it() {
    let dir = std::env::temp_dir().join(format!("veach-images-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let png = image::RgbaImage::from_fn(3, 2, |x, y| {
        image::Rgba([x as u8 * 80, y as u8 * 200, 7, 255])
    });
    png.save(dir.join("tex.png")).unwrap();
    std::fs::write(dir.join("scene.gltf"), textured_triangle("tex.png")).unwrap();
    let s = Scene::from_gltf(dir.join("scene.gltf")).unwrap();
    assert!(s.stats.warnings.is_empty(), "{:?}", s.stats.warnings);
    assert_eq!(s.textures.len(), 1);
    let t = &s.textures[0];
    assert_eq!((t.width, t.height), (3, 2));
    assert_eq!(t.texels[5], [160, 200, 7, 255]);
    assert_eq!(s.attributes.uv0.len(), 3);
    assert!(s.materials[0].textures.base_color.is_some());

    std::fs::write(
        dir.join("bad.gltf"),
        textured_triangle("data:image/webp;base64,AAAA"),
    )
    .unwrap();
    let s = Scene::from_gltf(dir.join("bad.gltf")).unwrap();
    assert_eq!(s.stats.warnings.len(), 1, "{:?}", s.stats.warnings);
    assert!(
        s.stats.warnings[0].contains("image 0"),
        "{}",
        s.stats.warnings[0]
    );
    assert!(s.textures.is_empty() && s.materials[0].textures.base_color.is_none());
    let _ = std::fs::remove_dir_all(&dir);
}

/// A one-triangle document whose top level also holds `extra` (scenes, scene, …); with
/// `zero_accessor` an unused accessor of count 0 besides.
fn schema_doc(extra: &str, zero_accessor: bool) -> String {
    let bin = f32_bytes(&[[0.0f32, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]);
    let zero = if zero_accessor {
        r#",{"bufferView":0,"componentType":5126,"count":0,"type":"VEC3"}"#
    } else {
        ""
    };
    format!(
        r#"{{"asset":{{"version":"2.0"}},{extra}"nodes":[{{"mesh":0}}],
        "meshes":[{{"primitives":[{{"attributes":{{"POSITION":0}}}}]}}],
        "buffers":[{{"byteLength":36,"uri":"data:application/octet-stream;base64,{}"}}],
        "bufferViews":[{{"buffer":0,"byteLength":36}}],
        "accessors":[{{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3","min":[0,0,0],"max":[1,1,0]}}{zero}]}}"#,
        base64(&bin)
    )
}

/// Files that break the schema but can still be read import with one warning naming the
/// violation (and a schema violation listed for `veach info --strict`), never silently: an
/// empty `scenes` array (every root node is used), a `scene` index past the scenes (ignored),
/// an accessor of count 0.
#[test]
fn readable_schema_violations_import_with_one_warning_each() {
    for (extra, zero, needle) in [
        (r#""scenes":[],"#, false, "`scenes` is an empty array"),
        (
            r#""scene":3,"scenes":[{"nodes":[0]}],"#,
            false,
            "`scene` is 3",
        ),
        (
            r#""scene":0,"scenes":[{"nodes":[0]}],"#,
            true,
            "accessor 1 has count 0",
        ),
    ] {
        let doc = schema_doc(extra, zero);
        let s = Scene::from_gltf_slice(doc.as_bytes()).unwrap_or_else(|e| panic!("{needle}: {e}"));
        assert_eq!(s.triangles.len(), 1, "{needle}");
        assert_eq!(
            s.stats.warnings.len(),
            1,
            "{needle}: {:?}",
            s.stats.warnings
        );
        assert!(
            s.stats.warnings[0].contains(needle),
            "{:?}",
            s.stats.warnings
        );
        assert_eq!(s.stats.schema_violations, s.stats.warnings);
    }
    // A valid document has none.
    let s = Scene::from_gltf_slice(
        schema_doc(r#""scene":0,"scenes":[{"nodes":[0]}],"#, false).as_bytes(),
    )
    .unwrap();
    assert!(s.stats.warnings.is_empty() && s.stats.schema_violations.is_empty());
}

/// Little-endian bytes of `values` (a glTF buffer's contents).
fn f32_bytes<const N: usize>(values: &[[f32; N]]) -> Vec<u8> {
    values
        .iter()
        .flatten()
        .flat_map(|x| x.to_le_bytes())
        .collect()
}
