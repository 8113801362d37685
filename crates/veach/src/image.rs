//! Images: linear f32 RGB, saved as EXR (linear) or PNG (exposure + sRGB curve), and the
//! error metrics used by tests and `veach converge`.

use crate::error::{Error, Result};
use std::path::Path;

/// A linear RGB image, row-major from the top-left.
#[derive(Clone, Debug, PartialEq)]
pub struct Image {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// Pixels.
    pub pixels: Vec<[f32; 3]>,
}

fn srgb_encode(x: f32) -> f32 {
    if x <= 0.003_130_8 {
        12.92 * x
    } else {
        1.055 * x.powf(1.0 / 2.4) - 0.055
    }
}

impl Image {
    /// A black image.
    pub fn new(width: u32, height: u32) -> Self {
        Image {
            width,
            height,
            pixels: vec![[0.0; 3]; width as usize * height as usize],
        }
    }

    /// The pixel at (x, y).
    pub fn get(&self, x: u32, y: u32) -> [f32; 3] {
        self.pixels[(y * self.width + x) as usize]
    }

    /// Mean over all pixels and channels.
    pub fn mean(&self) -> f64 {
        let s: f64 = self
            .pixels
            .iter()
            .map(|p| f64::from(p[0]) + f64::from(p[1]) + f64::from(p[2]))
            .sum();
        s / (3.0 * self.pixels.len().max(1) as f64)
    }

    /// Per-channel means.
    pub fn channel_means(&self) -> [f64; 3] {
        let mut s = [0.0f64; 3];
        for p in &self.pixels {
            for c in 0..3 {
                s[c] += f64::from(p[c]);
            }
        }
        s.map(|v| v / self.pixels.len().max(1) as f64)
    }

    /// Number of pixels with a NaN or infinite channel.
    pub fn non_finite_pixels(&self) -> usize {
        self.pixels
            .iter()
            .filter(|p| p.iter().any(|c| !c.is_finite()))
            .count()
    }

    fn check_same_size(&self, other: &Image) -> Result<()> {
        if self.width != other.width || self.height != other.height {
            return Err(Error::InvalidConfig(format!(
                "image sizes differ: {}x{} vs {}x{}",
                self.width, self.height, other.width, other.height
            )));
        }
        Ok(())
    }

    /// Mean squared error against `reference` over all channels.
    pub fn mse(&self, reference: &Image) -> Result<f64> {
        self.check_same_size(reference)?;
        let s: f64 = self
            .pixels
            .iter()
            .zip(&reference.pixels)
            .flat_map(|(a, b)| (0..3).map(move |c| (f64::from(a[c]) - f64::from(b[c])).powi(2)))
            .sum();
        Ok(s / (3.0 * self.pixels.len().max(1) as f64))
    }

    /// Root mean squared error against `reference`.
    pub fn rmse(&self, reference: &Image) -> Result<f64> {
        Ok(self.mse(reference)?.sqrt())
    }

    /// Relative MSE: mean of (a − b)² / (b² + 0.01) over all channels (the 0.01 keeps dark
    /// pixels from dominating, as in the rendering literature).
    pub fn relmse(&self, reference: &Image) -> Result<f64> {
        self.check_same_size(reference)?;
        let s: f64 = self
            .pixels
            .iter()
            .zip(&reference.pixels)
            .flat_map(|(a, b)| {
                (0..3).map(move |c| {
                    let (x, y) = (f64::from(a[c]), f64::from(b[c]));
                    (x - y).powi(2) / (y * y + 0.01)
                })
            })
            .sum();
        Ok(s / (3.0 * self.pixels.len().max(1) as f64))
    }

    /// Saves by extension: `.exr` (linear f32 RGB) or `.png` (×`exposure`, sRGB curve, 8 bit).
    pub fn save(&self, path: impl AsRef<Path>, exposure: f32) -> Result<()> {
        let path = path.as_ref();
        let ext = path
            .extension()
            .and_then(|e| e.to_str())
            .map(|e| e.to_ascii_lowercase());
        match ext.as_deref() {
            Some("exr") => self.save_exr(path),
            Some("png") => self.save_png(path, exposure),
            _ => Err(Error::Image {
                path: path.into(),
                message: "unknown image format: use .exr or .png".into(),
            }),
        }
    }

    /// Saves as linear f32 RGB OpenEXR.
    pub fn save_exr(&self, path: &Path) -> Result<()> {
        write_file(path, self.encode_exr())
    }

    /// The image as a linear f32 RGB OpenEXR file, in memory (what [`save_exr`](Self::save_exr)
    /// writes; for a browser's download, where there are no files).
    pub fn encode_exr(&self) -> Result<Vec<u8>> {
        use exr::prelude::*;
        let w = self.width as usize;
        let channels = SpecificChannels::rgb(|p: Vec2<usize>| {
            let px = self.pixels[p.y() * w + p.x()];
            (px[0], px[1], px[2])
        });
        let image = exr::image::Image::from_channels((w, self.height as usize), channels);
        let mut out = std::io::Cursor::new(Vec::new());
        let writer = image.write();
        // Compressed by rayon's threads natively; the web has one thread.
        #[cfg(target_arch = "wasm32")]
        let writer = writer.non_parallel();
        writer
            .to_buffered(&mut out)
            .map_err(|e| crate::error::Error::Image {
                path: "(memory)".into(),
                message: e.to_string(),
            })?;
        Ok(out.into_inner())
    }

    /// The image as an 8-bit sRGB PNG file in memory, after multiplying by `exposure` (what
    /// [`save_png`](Self::save_png) writes).
    pub fn encode_png(&self, exposure: f32) -> Result<Vec<u8>> {
        use image::ImageEncoder;
        let mut out = Vec::new();
        image::codecs::png::PngEncoder::new(&mut out)
            .write_image(
                &self.to_srgb8(exposure),
                self.width,
                self.height,
                image::ExtendedColorType::Rgb8,
            )
            .map_err(|e| Error::Image {
                path: "(memory)".into(),
                message: e.to_string(),
            })?;
        Ok(out)
    }

    /// 8-bit sRGB bytes (rgb, row-major) after multiplying by `exposure` and clamping to
    /// [0, 1]; NaN/Inf pixels become black.
    pub fn to_srgb8(&self, exposure: f32) -> Vec<u8> {
        self.pixels
            .iter()
            .flat_map(|p| {
                p.map(|c| {
                    let v = if c.is_finite() { c * exposure } else { 0.0 };
                    (srgb_encode(v.clamp(0.0, 1.0)) * 255.0 + 0.5) as u8
                })
            })
            .collect()
    }

    /// Saves as 8-bit sRGB PNG after multiplying by `exposure`.
    pub fn save_png(&self, path: &Path, exposure: f32) -> Result<()> {
        write_file(path, self.encode_png(exposure))
    }

    /// Loads a linear RGB EXR (e.g. a reference image).
    pub fn load_exr(path: impl AsRef<Path>) -> Result<Image> {
        let path = path.as_ref();
        let img = exr::prelude::read_first_rgba_layer_from_file(
            path,
            |res, _| {
                let (w, h) = (res.width(), res.height());
                (w, vec![[0.0f32; 3]; w * h])
            },
            |(w, px), pos, (r, g, b, _a): (f32, f32, f32, f32)| {
                px[pos.y() * *w + pos.x()] = [r, g, b];
            },
        )
        .map_err(|e| Error::Image {
            path: path.into(),
            message: e.to_string(),
        })?;
        let size = img.layer_data.size;
        Ok(Image {
            width: size.width() as u32,
            height: size.height() as u32,
            pixels: img.layer_data.channel_data.pixels.1,
        })
    }
}

/// Writes an encoded image file to `path`; an encoding or I/O error names the path.
fn write_file(path: &Path, encoded: Result<Vec<u8>>) -> Result<()> {
    let named = |message: String| Error::Image {
        path: path.into(),
        message,
    };
    let bytes = encoded.map_err(|e| match e {
        Error::Image { message, .. } => named(message),
        e => e,
    })?;
    std::fs::write(path, bytes).map_err(|e| named(e.to_string()))
}
