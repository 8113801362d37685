//! Veach: path tracing and its bidirectional relatives for glTF scenes, on the GPU, through
//! wgpu compute shaders written in WGSL.
//!
//! Every image value is an integral over light paths x0 (on a light) … xk (on the camera);
//! rendering methods differ only in how they sample those paths. A *technique* (s, t) builds
//! a path of length k = s + t − 1 edges from a light subpath of s vertices and a camera
//! subpath of t vertices (the pinhole counts) and connects their end vertices. Veach builds
//! every method from the same wavefront stages — start a subpath on a light or the camera,
//! extend it, connect two subpaths — and one connection routine, told which techniques are
//! on.
//!
//! # Quick use
//!
//! ```no_run
//! use veach::{GpuContext, Method, RenderConfig, Renderer, Scene};
//!
//! # fn main() -> veach::Result<()> {
//! let scene = Scene::from_gltf("assets/scenes/cornell-box.gltf")?;
//! let ctx = GpuContext::new()?; // or GpuContext::from_device(...) to share your device
//! let renderer = Renderer::new(&ctx, &scene)?;
//! let out = renderer.render(&RenderConfig {
//!     method: Method::Bpt,
//!     width: 256,
//!     height: 256,
//!     spp: 16,
//!     ..Default::default()
//! })?;
//! out.film.mean.save("cornell.exr", 1.0)?;
//! # Ok(())
//! # }
//! ```
//!
//! For progressive display, [`Renderer::progressive`] returns a [`ProgressiveRender`]: run one
//! sample pass at a time (one per device with [`Renderer::on_devices`]) and read the image
//! between passes. [`Renderer::render_with_progress`]
//! calls back after each pass and stops when the callback returns `false`.
//!
//! # Embedding
//!
//! - **The device**: create it with [`required_limits`] (merged into the application's own
//!   limits) and [`optional_features`], and hand it over with [`GpuContext::from_device`],
//!   which refuses a device short of [`minimum_limits`] naming each limit. The device stays
//!   the application's: Veach sets no error handler or device-lost callback on it and returns
//!   its own errors from its calls (error scopes). Buffers and textures handed in are checked
//!   ([`Error::IncompatibleResource`]).
//! - **An owned render**: [`Renderer`] is a cheap clone (an `Arc`), and [`ProgressiveRender`]
//!   owns one, so both can live in an application's state or on another thread. Steer it with
//!   [`ProgressiveRender::set_camera`] (nothing uploaded or allocated again),
//!   [`set_method`](ProgressiveRender::set_method), [`resize`](ProgressiveRender::resize);
//!   stop a pass in progress with its [`CancelToken`] (within about two bounces' work).
//! - **Memory**: every buffer is reserved against [`GpuContext::set_memory_budget`] before it
//!   is allocated: the film takes 112 bytes per pixel (more with splats, AOVs and technique
//!   images), the path state 184 bytes per path in flight for pt (1 624 for bpt at max depth
//!   10), bounded by [`RenderConfig::max_paths_in_flight`].
//! - **Threads**: [`GpuContext`], [`Renderer`], [`ProgressiveRender`], [`CancelToken`] and
//!   the data types are `Send + Sync`.
//! - **Debug builds**: set `[profile.dev.package.veach] opt-level = 3` (and for `gltf`,
//!   `image`, `naga`): the import and the BVH build are CPU work, many times slower
//!   unoptimised.
//!
//! The repository's `docs/embedding.md` has the details and `examples/src/bin/viewer.rs` a
//! window that uses all of it.
//!
//! # The methods
//!
//! | [`Method`] | techniques | good at | fails at |
//! | --- | --- | --- | --- |
//! | [`Method::Pt`] | s = 0 (camera path hits an emitter) and s = 1 (light sampling), MIS | direct light, large lights, glossy and specular surfaces seen by the camera | caustics from small lights (a point light's caustic through glass: never), light entering through a small opening |
//! | [`Method::Lt`] | t = 1 (each light vertex connected to the camera, splatted), and s = 1, t = 1 (the lights seen directly) | caustics, light reaching the camera after few diffuse bounces | specular surfaces seen by the camera (black), glossy reflections of small lights |
//! | [`Method::Bpt`] | every (s, t), MIS with the power (or balance) heuristic through Georgiev et al.'s recursive quantities, O(1) per weight | robust: caustics, indirect light, mixed scenes | specular–diffuse–specular chains (no technique samples them); costs most per sample |
//! | [`Method::Vpl`] | t = 2: each camera path's first non-delta vertex connected to every vertex of a shared set of light subpaths, no MIS; plus s = 0 and s = 1 | smooth diffuse indirect light at low cost per pixel | splotches near corners and on glossy surfaces (the connecting edge's 1/d² is never importance-sampled), caustics seen directly; clamping ([`VplOptions::clamp`]) trades the splotches for a measured bias |
//!
//! The scenes where each method fails are in `assets/scenes/` (see its README), and the
//! `veach converge` command charts every method's error against time on them.
//!
//! # Physics conventions
//!
//! - Units follow glTF: `emissiveFactor × KHR_materials_emissive_strength` is emitted radiance
//!   (W/(m² sr)); `KHR_lights_punctual` intensities are radiometric (W/sr for point and spot
//!   lights, W/m² for directional ones). Distances are scene units.
//! - Materials are glTF's metallic-roughness model (Lambert + GGX with Schlick Fresnel and
//!   `KHR_materials_specular`), `KHR_materials_transmission` with `KHR_materials_ior` for
//!   glass (rough or, at roughness 0, specular), emission one-sided unless the material is
//!   double-sided. No new material model is added.
//! - Path length counts edges: direct light is 2; [`RenderConfig::max_depth`] caps every
//!   method alike, so their images converge to the same value.
//! - The camera is a pinhole with a box pixel filter; images are linear RGB
//!   ([`Image`], saved as EXR, or PNG with an exposure and the sRGB curve).
//! - NaN/Inf samples never reach the film: they are screened by bit pattern in the shaders and
//!   counted in [`RenderStats::nan_samples_discarded`].
//!
//! # Performance model
//!
//! The host uploads the scene once (triangles in BVH leaf order, a binned-SAH BVH collapsed
//! into a 4-wide tree of compressed 64-byte nodes, materials, a power CDF over emitters), then
//! dispatches its method's plan of kernels (`integrators/{pt,lt,bpt,vpl,vcm,ppm}.rs`) per sample pass
//! over a bounded number of paths in flight (read from the adapter's limits): generate, then
//! per bounce extend (closest hit), shade (evaluate the techniques, queue shadow rays, sample
//! the BSDF), shadow (any hit), and accumulate. Queues are compacted with atomics between
//! stages and dispatched indirectly, so dead paths cost nothing. Only the kernels a plan uses
//! are compiled, and they are assembled without the code of what the scene lacks (glass,
//! punctual lights), so a diffuse-only scene does not pay for glass. Cost is
//! dominated by ray traversal: a pass of `pt` is about (1 + shadow) rays per bounce per pixel,
//! `bpt` adds a light subpath and up to max depth connections per camera vertex, and `vpl`
//! one shadow ray per pixel per virtual point light. `veach bench` measures all of it.
#![warn(missing_docs)]

pub mod bvh;
pub mod error;
pub mod film;
pub mod gpu;
pub mod image;
pub mod integrators;
pub mod partial;
pub mod scene;
pub mod shader;

pub use error::{Error, Result};
/// The wgpu and glam Veach is built on (its public API uses their types): an application on
/// other versions of either uses these, `veach::wgpu` and `veach::glam`.
pub use glam;
pub use gpu::context::{minimum_limits, optional_features, required_features, required_limits};
pub use gpu::{ContextOptions, GpuContext};
pub use image::Image;
pub use integrators::{
    CancelToken, ExecutionPlan, LightVertices, MergeOptions, Method, Progress, ProgressiveRender,
    RenderConfig, RenderOutput, RenderStats, Renderer, Sampler, VplOptions,
};
pub use scene::{
    AlphaMode, Camera, Environment, Material, PunctualLight, Scene, SceneCamera, Texture,
    TextureRef, VertexAttributes,
};
pub use wgpu;
