//! The camera flags shared by `veach render` and `veach converge`.

use anyhow::{Result, anyhow, bail};
use glam::Vec3;
use veach::{Camera, Scene};

#[derive(clap::Args, Clone, Debug, Default)]
pub struct CameraArgs {
    /// A camera of the glTF file, by name or by its index in `veach info`'s list (default: the
    /// first in traversal order).
    #[arg(long, value_name = "NAME|INDEX")]
    camera: Option<String>,
    /// Vertical field of view in degrees, replacing the camera's.
    #[arg(long, value_name = "DEGREES")]
    fov: Option<f32>,
    /// Place the camera at X,Y,Z, looking at --look-at (world space, glTF's +Y up).
    #[arg(long, value_name = "X,Y,Z", requires = "look_at")]
    look_from: Option<String>,
    /// The point the camera looks at, with --look-from.
    #[arg(long, value_name = "X,Y,Z", requires = "look_from")]
    look_at: Option<String>,
    /// The up direction for --look-from/--look-at (default 0,1,0).
    #[arg(long, value_name = "X,Y,Z", requires = "look_from")]
    up: Option<String>,
}

/// Three comma-separated numbers (a point, a direction, an RGB colour), for flag `flag`.
pub fn parse_vec3(text: &str, flag: &str) -> Result<Vec3> {
    let v: Vec<f32> = text
        .split(',')
        .map(|x| x.trim().parse::<f32>())
        .collect::<Result<_, _>>()
        .map_err(|e| anyhow!("{flag} {text}: {e}"))?;
    match v[..] {
        [x, y, z] if v.iter().all(|c| c.is_finite()) => Ok(Vec3::new(x, y, z)),
        _ => bail!("{flag} {text}: needs three finite numbers, comma-separated"),
    }
}

impl CameraArgs {
    /// Picks and adjusts the scene's camera for an image of `width` × `height`; prints a note
    /// where the glTF camera's aspectRatio differs from the image's (the vertical field of view
    /// is kept, as glTF's camera model has it).
    pub fn apply(&self, scene: &mut Scene, width: u32, height: u32, quiet: bool) -> Result<()> {
        let mut aspect_ratio = scene.cameras.first().and_then(|c| c.aspect_ratio);
        if let Some(want) = &self.camera {
            let found = match want.parse::<usize>() {
                Ok(i) => scene.cameras.get(i),
                Err(_) => scene.cameras.iter().find(|c| c.name == *want),
            };
            let Some(c) = found else {
                let names: Vec<String> = scene
                    .cameras
                    .iter()
                    .enumerate()
                    .map(|(i, c)| format!("{i} \"{}\"", c.name))
                    .collect();
                bail!(
                    "--camera {want}: no such camera; the file has {}",
                    if names.is_empty() {
                        "none".to_owned()
                    } else {
                        names.join(", ")
                    }
                );
            };
            scene.camera = c.camera;
            aspect_ratio = c.aspect_ratio;
        }
        if let (Some(from), Some(at)) = (&self.look_from, &self.look_at) {
            let eye = parse_vec3(from, "--look-from")?;
            let target = parse_vec3(at, "--look-at")?;
            let up = match &self.up {
                Some(u) => parse_vec3(u, "--up")?,
                None => Vec3::Y,
            };
            let view = target - eye;
            if view.length() <= 1e-6 * eye.length().max(1.0) {
                bail!("--look-from and --look-at are the same point");
            }
            if view.normalize().cross(up.normalize_or_zero()).length() < 1e-4 {
                bail!("--up {up} is parallel to the view direction (or zero)");
            }
            scene.camera = Camera::look_at(eye, target, up, scene.camera.yfov);
            aspect_ratio = None;
        }
        if let Some(fov) = self.fov {
            if !(fov > 0.0 && fov < 180.0) {
                bail!("--fov {fov}: must be between 0 and 180 degrees");
            }
            scene.camera.yfov = fov.to_radians();
        }
        let image = width as f32 / height.max(1) as f32;
        if let Some(a) = aspect_ratio
            && (a - image).abs() > 1e-3 * image
            && !quiet
        {
            eprintln!(
                "note: the camera's aspectRatio {a} differs from the image's {image:.4}: its vertical \
                 field of view is kept and the image's aspect ratio used"
            );
        }
        Ok(())
    }
}
