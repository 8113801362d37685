//! Environment light: radiance arriving from infinitely far away, as an equirectangular
//! (latitude-longitude) map or a constant colour.
//!
//! The mapping (docs/architecture.md, Conventions): +Y is up, and a direction d, taken in the
//! map's own frame (the world turned back by [`Environment::rotation_degrees`] about +Y), has
//! u = 0.5 + atan2(d.x, −d.z) / 2π and v = acos(d.y) / π, with (0, 0) the top-left corner of
//! the image; the centre of the map is −Z, where a default glTF camera looks. Each texel is
//! constant over its cell (nearest lookup), so the importance sampling below is exact: texel
//! (i, j) is chosen with probability ∝ luminance × solid angle of its cell, and a direction
//! uniformly in solid angle within the cell, which makes the solid-angle pdf luminance / ∫
//! luminance dω, piecewise constant.

use crate::error::{Error, Result};
use glam::Vec3;
use std::path::Path;

/// Rows a map is given at least for its sampling distribution: a constant colour or a very
/// short map is replicated to this many rows (the same radiance function), so that the
/// distribution follows the sphere's sin θ.
pub const MIN_ROWS: u32 = 32;

/// The luminance weights of the sampling distribution (Rec. 709), the same in WGSL
/// (`env_luminance` in `shaders/shared/lights.wgsl`).
pub const LUMINANCE: [f32; 3] = [0.2126, 0.7152, 0.0722];

/// Luminance of a linear RGB radiance.
pub fn luminance(c: Vec3) -> f32 {
    LUMINANCE[0] * c.x + LUMINANCE[1] * c.y + LUMINANCE[2] * c.z
}

/// Radiance from every direction not blocked by the scene.
#[derive(Clone, Debug, PartialEq)]
pub struct Environment {
    /// Map width in texels.
    pub width: u32,
    /// Map height in texels.
    pub height: u32,
    /// Linear RGB radiance (W/(m² sr)) per texel, row-major, the top row (+Y) first.
    pub radiance: Vec<Vec3>,
    /// Multiplier of the radiance.
    pub strength: f32,
    /// Rotation of the map about +Y, in degrees (counter-clockwise seen from above): the
    /// map's direction d is seen in the world at R_y(rotation) d.
    pub rotation_degrees: f32,
    /// Where the map came from (a file name, or "constant"), for `veach info` and errors.
    pub source: String,
}

impl Environment {
    /// The same radiance from every direction.
    pub fn constant(radiance: Vec3) -> Self {
        Environment {
            width: 1,
            height: 1,
            radiance: vec![radiance],
            strength: 1.0,
            rotation_degrees: 0.0,
            source: "constant".into(),
        }
    }

    /// A map of `width` × `height` texels, checked: finite, non-negative radiance of the
    /// right count.
    pub fn from_pixels(width: u32, height: u32, radiance: Vec<Vec3>) -> Result<Self> {
        let env = Environment {
            width,
            height,
            radiance,
            strength: 1.0,
            rotation_degrees: 0.0,
            source: "pixels".into(),
        };
        env.validate()?;
        Ok(env)
    }

    /// Loads an equirectangular map from an OpenEXR (`.exr`, linear) or Radiance HDR (`.hdr`)
    /// file.
    pub fn from_file(path: impl AsRef<Path>) -> Result<Self> {
        let path = path.as_ref();
        let ext = path
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase);
        let image_error = |message: String| Error::Image {
            path: path.into(),
            message,
        };
        let (width, height, radiance) = match ext.as_deref() {
            Some("exr") => {
                let img = crate::image::Image::load_exr(path)?;
                let px = img.pixels.iter().map(|p| Vec3::from_array(*p)).collect();
                (img.width, img.height, px)
            }
            Some("hdr") => {
                let file = std::fs::File::open(path).map_err(|source| Error::Io {
                    path: path.into(),
                    source,
                })?;
                let decoder = image::codecs::hdr::HdrDecoder::new(std::io::BufReader::new(file))
                    .map_err(|e| image_error(e.to_string()))?;
                let img = image::DynamicImage::from_decoder(decoder)
                    .map_err(|e| image_error(e.to_string()))?
                    .into_rgb32f();
                let (w, h) = img.dimensions();
                let px = img.pixels().map(|p| Vec3::from_array(p.0)).collect();
                (w, h, px)
            }
            _ => {
                return Err(image_error(
                    "an environment map must be an .exr or .hdr file".into(),
                ));
            }
        };
        let mut env = Environment::from_pixels(width, height, radiance)
            .map_err(|e| image_error(e.to_string()))?;
        env.source = path.display().to_string();
        Ok(env)
    }

    /// Checks the map: a size that matches its texels and finite, non-negative radiance,
    /// strength and rotation.
    pub fn validate(&self) -> Result<()> {
        let what = || format!("environment {}", self.source);
        if self.width == 0 || self.height == 0 {
            return Err(Error::invalid(what(), "the map has no texels"));
        }
        if self.radiance.len() as u64 != u64::from(self.width) * u64::from(self.height) {
            return Err(Error::invalid(
                what(),
                format!(
                    "{} texels for a map of {} × {}",
                    self.radiance.len(),
                    self.width,
                    self.height
                ),
            ));
        }
        if !(self.strength.is_finite() && self.strength >= 0.0) {
            return Err(Error::invalid(
                what(),
                format!(
                    "strength {}: must be finite and non-negative",
                    self.strength
                ),
            ));
        }
        if !self.rotation_degrees.is_finite() {
            return Err(Error::invalid(what(), "the rotation is not finite"));
        }
        if let Some(i) = self
            .radiance
            .iter()
            .position(|c| !c.is_finite() || c.min_element() < 0.0)
        {
            return Err(Error::invalid(
                what(),
                format!(
                    "texel ({}, {}) is {:?}: radiance must be finite and non-negative",
                    i as u32 % self.width,
                    i as u32 / self.width,
                    self.radiance[i]
                ),
            ));
        }
        Ok(())
    }

    /// The map's own direction of world direction `d` (turned back by the rotation).
    pub fn to_map(&self, d: Vec3) -> Vec3 {
        let (s, c) = self.rotation_degrees.to_radians().sin_cos();
        Vec3::new(c * d.x - s * d.z, d.y, s * d.x + c * d.z)
    }

    /// The world direction of the map's direction `m`.
    pub fn to_world(&self, m: Vec3) -> Vec3 {
        let (s, c) = self.rotation_degrees.to_radians().sin_cos();
        Vec3::new(c * m.x + s * m.z, m.y, -s * m.x + c * m.z)
    }

    /// The (u, v) image coordinates of world direction `d` (unit).
    pub fn uv(&self, d: Vec3) -> (f32, f32) {
        let m = self.to_map(d);
        let u = 0.5 + m.x.atan2(-m.z) / std::f32::consts::TAU;
        let v = m.y.clamp(-1.0, 1.0).acos() / std::f32::consts::PI;
        (u, v)
    }

    /// Radiance (with the strength) arriving from world direction `d` (unit), by the nearest
    /// texel: what the kernels see.
    pub fn radiance_towards(&self, d: Vec3) -> Vec3 {
        let (u, v) = self.uv(d);
        let i = ((u * self.width as f32) as u32).min(self.width - 1);
        let j = ((v * self.height as f32) as u32).min(self.height - 1);
        self.radiance[(j * self.width + i) as usize] * self.strength
    }

    /// The map as uploaded: the radiance times the strength, rows replicated to at least
    /// [`MIN_ROWS`] (an integer factor, so the same function of direction).
    pub fn upload_map(&self) -> (u32, u32, Vec<Vec3>) {
        let rep = MIN_ROWS.div_ceil(self.height).max(1);
        let h = self.height * rep;
        let w = self.width;
        let mut out = Vec::with_capacity((w * h) as usize);
        for j in 0..h {
            let row = (j / rep) * w;
            out.extend((0..w).map(|i| self.radiance[(row + i) as usize] * self.strength));
        }
        (w, h, out)
    }
}

/// The sampling distribution of an uploaded map ([`Environment::upload_map`]): per row its
/// inclusive conditional CDF over the row's texels, the inclusive marginal CDF over rows, the
/// integral of luminance over the sphere and of mean RGB radiance (for the light's power).
#[derive(Clone, Debug)]
pub struct EnvironmentDistribution {
    /// Per texel (row-major), the conditional CDF within its row.
    pub conditional: Vec<f32>,
    /// Per row, the marginal CDF.
    pub marginal: Vec<f32>,
    /// ∫ luminance dω over the sphere (the pdf is luminance / this).
    pub luminance_integral: f64,
    /// ∫ mean(rgb) dω over the sphere.
    pub mean_integral: f64,
}

/// The solid angle of a cell of row j of a map of `w` × `h` texels.
pub fn cell_solid_angle(j: u32, w: u32, h: u32) -> f64 {
    let pi = std::f64::consts::PI;
    let c0 = (pi * f64::from(j) / f64::from(h)).cos();
    let c1 = (pi * f64::from(j + 1) / f64::from(h)).cos();
    2.0 * pi / f64::from(w) * (c0 - c1)
}

/// Inclusive CDF of `weights`, every entry from the last non-zero weight on exactly 1 (so a
/// search for the first entry above u ∈ [0, 1) never picks a cell of zero weight); uniform
/// when all are zero.
fn cdf(weights: &[f64]) -> Vec<f32> {
    let total: f64 = weights.iter().sum();
    if total <= 0.0 {
        let n = weights.len() as f64;
        return (1..=weights.len()).map(|k| (k as f64 / n) as f32).collect();
    }
    let last = weights.iter().rposition(|&w| w > 0.0).unwrap_or(0);
    let mut acc = 0.0;
    weights
        .iter()
        .enumerate()
        .map(|(k, w)| {
            acc += w;
            if k >= last { 1.0 } else { (acc / total) as f32 }
        })
        .collect()
}

impl EnvironmentDistribution {
    /// The distribution of a map of `w` × `h` texels of radiance `map`.
    pub fn new(w: u32, h: u32, map: &[Vec3]) -> Self {
        let mut conditional = Vec::with_capacity(map.len());
        let mut rows = Vec::with_capacity(h as usize);
        let (mut lum, mut mean) = (0.0, 0.0);
        for j in 0..h {
            let dw = cell_solid_angle(j, w, h);
            let row = &map[(j * w) as usize..((j + 1) * w) as usize];
            let weights: Vec<f64> = row.iter().map(|&c| f64::from(luminance(c))).collect();
            let sum: f64 = weights.iter().sum();
            conditional.extend(cdf(&weights));
            rows.push(sum * dw);
            lum += sum * dw;
            mean += row
                .iter()
                .map(|c| f64::from(c.x + c.y + c.z) / 3.0)
                .sum::<f64>()
                * dw;
        }
        EnvironmentDistribution {
            conditional,
            marginal: cdf(&rows),
            luminance_integral: lum,
            mean_integral: mean,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The mapping's anchors: −Z is the map's centre, +Y its top row, +X a quarter to the
    /// right; a rotation of 90° turns the centre to −X.
    #[test]
    fn the_mapping_puts_minus_z_at_the_centre_and_up_at_the_top() {
        let env = Environment::constant(Vec3::ONE);
        let close =
            |a: (f32, f32), b: (f32, f32)| (a.0 - b.0).abs() < 1e-6 && (a.1 - b.1).abs() < 1e-6;
        assert!(close(env.uv(-Vec3::Z), (0.5, 0.5)));
        assert!(close(env.uv(Vec3::X), (0.75, 0.5)));
        assert!(env.uv(Vec3::Y).1 < 1e-6);
        let mut turned = env.clone();
        turned.rotation_degrees = 90.0;
        assert!(close(turned.uv(-Vec3::X), (0.5, 0.5)));
        let d = Vec3::new(0.3, 0.5, -0.8).normalize();
        assert!((turned.to_world(turned.to_map(d)) - d).length() < 1e-6);
    }

    /// The cells' solid angles cover the sphere, and the CDFs end at exactly 1 from the last
    /// texel of non-zero weight on.
    #[test]
    fn the_distribution_covers_the_sphere() {
        let (w, h) = (8, 4);
        let total: f64 = (0..h)
            .map(|j| cell_solid_angle(j, w, h) * f64::from(w))
            .sum();
        assert!((total - 4.0 * std::f64::consts::PI).abs() < 1e-9);
        let mut map = vec![Vec3::ZERO; (w * h) as usize];
        map[9] = Vec3::ONE;
        let d = EnvironmentDistribution::new(w, h, &map);
        assert_eq!(d.marginal, vec![0.0, 1.0, 1.0, 1.0]);
        assert_eq!(
            d.conditional[8..16],
            [0.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0]
        );
        let dw = cell_solid_angle(1, w, h);
        assert!((d.luminance_integral - dw).abs() < 1e-6);
    }

    /// A map written as OpenEXR and as Radiance HDR reads back texel for texel (HDR to its
    /// shared-exponent precision), top row first; other extensions are refused.
    #[test]
    fn maps_load_from_exr_and_hdr_files() {
        let dir = std::env::temp_dir().join(format!("veach-env-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let (w, h) = (6u32, 3u32);
        let px: Vec<[f32; 3]> = (0..w * h)
            .map(|k| [k as f32 * 0.5, 1.0 + (k % 3) as f32, 0.25 * (k / w) as f32])
            .collect();
        let mut img = crate::image::Image::new(w, h);
        img.pixels = px.clone();
        let exr = dir.join("map.exr");
        img.save_exr(&exr).unwrap();
        let env = Environment::from_file(&exr).unwrap();
        assert_eq!((env.width, env.height), (w, h));
        for (a, b) in env.radiance.iter().zip(&px) {
            assert_eq!(a.to_array(), *b);
        }
        let hdr = dir.join("map.hdr");
        let rgb: Vec<image::Rgb<f32>> = px.iter().map(|p| image::Rgb(*p)).collect();
        image::codecs::hdr::HdrEncoder::new(std::fs::File::create(&hdr).unwrap())
            .encode(&rgb, w as usize, h as usize)
            .unwrap();
        let env = Environment::from_file(&hdr).unwrap();
        for (a, b) in env.radiance.iter().zip(&px) {
            for c in 0..3 {
                assert!(
                    (a[c] - b[c]).abs() <= 0.01 * b[c].abs().max(0.1),
                    "{a} vs {b:?}"
                );
            }
        }
        assert!(Environment::from_file(dir.join("map.png")).is_err());
        let _ = std::fs::remove_dir_all(&dir);
    }
}
