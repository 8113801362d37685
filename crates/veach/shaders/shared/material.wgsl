// Materials (in the shading texture of scene.wgsl): the glTF metallic-roughness model with the extensions
// Veach implements (docs/architecture.md, Conventions). Mirrors GpuMaterial in crates/veach/src/gpu/layout.rs.
struct Material {
    // rgb = baseColorFactor, w = metallicFactor.
    base_color: vec4<f32>,
    // rgb = emitted radiance (emissiveFactor × emissiveStrength), w = 1 if double-sided.
    emission: vec4<f32>,
    // rgb = KHR_materials_specular specularColorFactor, w = specularFactor.
    specular: vec4<f32>,
    // x = roughnessFactor (α = x²; 0 is a delta lobe), y = ior, z = transmissionFactor,
    // w = 1 if thin-walled (transmission without KHR_materials_volume), else 0.
    params: vec4<f32>,
}
