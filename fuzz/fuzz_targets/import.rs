//! Fuzzes the glTF/GLB import path: any bytes must give a `Scene` or a typed `veach::Error`,
//! never a panic, a hang or an allocation the input does not justify. A scene that imports
//! also gets its BVH built (the next stage a hostile file reaches).
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(scene) = veach::Scene::from_gltf_slice(data) {
        let _ = veach::bvh::Bvh::build(&scene.positions, &scene.triangles);
        let _ = scene.emissive_triangles();
    }
});
