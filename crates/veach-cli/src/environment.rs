//! The environment flags shared by `veach render` and `veach converge`.

use anyhow::{Result, bail};
use std::path::PathBuf;
use veach::{Environment, Scene};

#[derive(clap::Args, Clone, Debug, Default)]
pub struct EnvironmentArgs {
    /// Environment light: an equirectangular radiance map (.exr linear, or .hdr), +Y up, its
    /// centre towards −Z (docs/architecture.md, Conventions).
    #[arg(long, conflicts_with = "background")]
    environment: Option<PathBuf>,
    /// Multiplier of the environment's radiance.
    #[arg(long, default_value_t = 1.0)]
    environment_strength: f32,
    /// Rotation of the environment about +Y, in degrees (counter-clockwise seen from above).
    #[arg(long, default_value_t = 0.0)]
    environment_rotation: f32,
    /// A constant environment of this linear RGB radiance, e.g. 1,1,1 (the simplest sky).
    #[arg(long, value_name = "R,G,B")]
    background: Option<String>,
}

impl EnvironmentArgs {
    /// Sets the scene's environment from the flags (none without --environment or
    /// --background).
    pub fn apply(&self, scene: &mut Scene) -> Result<()> {
        let env = match (&self.environment, &self.background) {
            (Some(path), _) => Some(Environment::from_file(path)?),
            (None, Some(text)) => Some(Environment::constant(crate::camera::parse_vec3(
                text,
                "--background",
            )?)),
            (None, None) => None,
        };
        let Some(mut env) = env else {
            if self.environment_strength != 1.0 || self.environment_rotation != 0.0 {
                bail!(
                    "--environment-strength and --environment-rotation need --environment or --background"
                );
            }
            return Ok(());
        };
        env.strength = self.environment_strength;
        env.rotation_degrees = self.environment_rotation;
        env.validate()?;
        scene.environment = Some(env);
        Ok(())
    }
}
