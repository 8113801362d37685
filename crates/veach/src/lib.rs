//! Veach: bidirectional path tracing of glTF scenes on the GPU through wgpu compute shaders.
#![warn(missing_docs)]

pub mod bvh;
pub mod error;
pub mod film;
pub mod gpu;
pub mod image;
pub mod integrators;
pub mod scene;
pub mod shader;

pub use error::{Error, Result};
pub use gpu::{ContextOptions, GpuContext};
pub use image::Image;
pub use integrators::{
    Method, Progress, ProgressiveRender, RenderConfig, RenderOutput, RenderStats, Renderer,
    VplOptions,
};
pub use scene::{Camera, Material, PunctualLight, Scene};
