//! The glTF metallic-roughness material with the extensions Veach implements.

use super::texture::{AlphaMode, MaterialTextures};
use glam::Vec3;

/// A glTF 2.0 metallic-roughness material (docs/architecture.md, Conventions): its factors,
/// and the textures that multiply them.
#[derive(Clone, Debug, PartialEq)]
pub struct Material {
    /// Name from the glTF file, if any.
    pub name: Option<String>,
    /// `baseColorFactor` (linear RGB).
    pub base_color: Vec3,
    /// `baseColorFactor`'s alpha (used by `alpha_mode` MASK and BLEND).
    pub alpha: f32,
    /// `alphaMode` (with `alphaCutoff`).
    pub alpha_mode: AlphaMode,
    /// The textures that multiply the factors.
    pub textures: MaterialTextures,
    /// `metallicFactor` in [0, 1].
    pub metallic: f32,
    /// `roughnessFactor` in [0, 1]; α = roughness², and 0 is a delta mirror lobe.
    pub roughness: f32,
    /// `emissiveFactor` (linear RGB).
    pub emissive_factor: Vec3,
    /// `KHR_materials_emissive_strength.emissiveStrength` (1 without the extension).
    pub emissive_strength: f32,
    /// `KHR_materials_ior.ior` (1.5 without the extension).
    pub ior: f32,
    /// `KHR_materials_specular.specularFactor` (1 without the extension).
    pub specular_factor: f32,
    /// `KHR_materials_specular.specularColorFactor` (white without the extension).
    pub specular_color: Vec3,
    /// `KHR_materials_transmission.transmissionFactor` (0 without the extension).
    pub transmission: f32,
    /// True when `KHR_materials_volume` is present: the mesh bounds a refracting solid;
    /// otherwise a transmissive surface is thin-walled.
    pub volume: bool,
    /// `doubleSided`: emission on both faces.
    pub double_sided: bool,
}

impl Default for Material {
    /// The glTF default material: white, fully metallic, fully rough.
    fn default() -> Self {
        Material {
            name: None,
            base_color: Vec3::ONE,
            alpha: 1.0,
            alpha_mode: AlphaMode::Opaque,
            textures: MaterialTextures::default(),
            metallic: 1.0,
            roughness: 1.0,
            emissive_factor: Vec3::ZERO,
            emissive_strength: 1.0,
            ior: 1.5,
            specular_factor: 1.0,
            specular_color: Vec3::ONE,
            transmission: 0.0,
            volume: false,
            double_sided: false,
        }
    }
}

impl Material {
    /// A diffuse (Lambert, non-metal, specularFactor 0) material of the given albedo.
    pub fn diffuse(albedo: Vec3) -> Self {
        Material {
            base_color: albedo,
            metallic: 0.0,
            roughness: 1.0,
            specular_factor: 0.0,
            ..Default::default()
        }
    }

    /// A diffuse material that also emits `radiance`.
    pub fn emissive(albedo: Vec3, radiance: Vec3) -> Self {
        Material {
            emissive_factor: radiance,
            ..Material::diffuse(albedo)
        }
    }

    /// Emitted radiance: `emissiveFactor × emissiveStrength`.
    pub fn emission(&self) -> Vec3 {
        self.emissive_factor * self.emissive_strength
    }

    /// True if this material has a transmissive (glass) lobe.
    pub fn is_transmissive(&self) -> bool {
        self.transmission > 0.0
    }
}
