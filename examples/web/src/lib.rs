//! Veach in a browser tab: the library built for `wasm32-unknown-unknown` with wgpu's WebGPU
//! backend, and the few calls the page (`examples/web/index.html`, `main.js`) makes through
//! wasm-bindgen. Everything runs in the page: the scene is parsed from the bytes of a dropped
//! file (or the built-in Cornell box), the BVH is built on the main thread, and every sample
//! pass is awaited on the browser's GPU queue.
//!
//! Build it with `examples/web/build.sh`; it also compiles on native targets (where the
//! calls are unused) so that the workspace's checks cover it.

use std::cell::RefCell;
use std::rc::Rc;
use veach::{GpuContext, Method, ProgressiveRender, RenderConfig, Renderer, Scene};
use wasm_bindgen::prelude::*;

/// The built-in scene: the Cornell box of `assets/scenes/`.
const CORNELL_BOX: &[u8] = include_bytes!("../../../assets/scenes/cornell-box.gltf");

/// Veach's log (warnings and errors: the GPU errors its error scopes catch) in the
/// browser's console.
struct ConsoleLog;

impl log::Log for ConsoleLog {
    fn enabled(&self, m: &log::Metadata) -> bool {
        m.level() <= log::Level::Warn
    }
    fn log(&self, r: &log::Record) {
        if self.enabled(r.metadata()) {
            let msg = format!("veach: {}", r.args()).into();
            match r.level() {
                log::Level::Error => web_sys::console::error_1(&msg),
                _ => web_sys::console::warn_1(&msg),
            }
        }
    }
    fn flush(&self) {}
}

/// Panics and Veach's warnings and errors go to the browser's console.
#[wasm_bindgen(start)]
pub fn start() {
    std::panic::set_hook(Box::new(|info| {
        web_sys::console::error_1(&format!("veach: {info}").into());
    }));
    if log::set_logger(&ConsoleLog).is_ok() {
        log::set_max_level(log::LevelFilter::Warn);
    }
}

struct State {
    renderer: Renderer,
    /// The render in progress; `None` before `start`, and while a call on it is awaited.
    render: Option<ProgressiveRender>,
    /// Counts `start`s: a call that took the render gives it back only if no `start` came
    /// since (else the newer render stays).
    generation: u64,
}

/// A scene on the browser's GPU and the render in progress.
#[wasm_bindgen]
pub struct Veach {
    state: Rc<RefCell<State>>,
    adapter: String,
    triangles: u32,
}

fn js_error(e: impl std::fmt::Display) -> JsValue {
    JsError::new(&e.to_string()).into()
}

#[wasm_bindgen]
impl Veach {
    /// Opens the browser's WebGPU adapter and uploads `scene`: the bytes of a `.glb` or a
    /// `.gltf` with embedded buffers, or none for the built-in Cornell box.
    pub async fn create(scene: Vec<u8>) -> Result<Veach, JsValue> {
        let bytes = if scene.is_empty() {
            CORNELL_BOX
        } else {
            &scene
        };
        let scene = Scene::from_gltf_slice(bytes).map_err(js_error)?;
        let ctx = GpuContext::new_async(&Default::default())
            .await
            .map_err(js_error)?;
        // Browsers do not name their adapter to pages: say what wgpu knows of it.
        let adapter = match ctx.adapter_info.name.as_str() {
            "" => format!(
                "the browser's WebGPU adapter ({:?}, {:?})",
                ctx.adapter_info.device_type, ctx.adapter_info.backend
            ),
            _ => ctx.adapter_summary(),
        };
        let renderer = Renderer::new_async(&ctx, &scene).await.map_err(js_error)?;
        Ok(Veach {
            state: Rc::new(RefCell::new(State {
                renderer,
                render: None,
                generation: 0,
            })),
            adapter,
            triangles: scene.triangles.len() as u32,
        })
    }

    /// The adapter: name, backend, driver.
    pub fn adapter(&self) -> String {
        self.adapter.clone()
    }

    /// The scene's triangles.
    pub fn triangles(&self) -> u32 {
        self.triangles
    }

    /// Starts a render of `method` (pt, lt, bpt, vpl, vcm, ppm) at `width` × `height` with
    /// paths of at most `max_depth` edges, from sample seed `seed`; a render in progress is
    /// replaced.
    pub fn start(
        &self,
        method: &str,
        width: u32,
        height: u32,
        max_depth: u32,
        seed: u32,
    ) -> Result<(), JsValue> {
        let method: Method = method.parse().map_err(js_error)?;
        let config = RenderConfig {
            method,
            width,
            height,
            max_depth,
            seed,
            ..Default::default()
        };
        let mut st = self.state.borrow_mut();
        let render = st.renderer.progressive(&config).map_err(js_error)?;
        st.render = Some(render);
        st.generation += 1;
        Ok(())
    }

    /// Renders one more sample pass; resolves to the passes rendered so far.
    pub fn run_pass(&self) -> js_sys::Promise {
        let state = self.state.clone();
        wasm_bindgen_futures::future_to_promise(async move {
            let (mut render, generation) = take(&state)?;
            let done = render.run_pass_async().await;
            let passes = render.passes();
            give_back(&state, render, generation);
            done.map_err(js_error)?;
            Ok(JsValue::from(passes))
        })
    }

    /// The image so far, from one read-back of the film: resolves to `{width, height, spp,
    /// mean, variance, rgba, paths, render_s, wall_s, extension_rays, shadow_rays}`, `mean`
    /// and `variance` (of each pixel's mean) as `Float32Array`s of rgb triples, row-major
    /// from the top-left, and `rgba` the mean for a canvas (RGBA8, sRGB, × `exposure`).
    pub fn read(&self, exposure: f32) -> js_sys::Promise {
        let state = self.state.clone();
        wasm_bindgen_futures::future_to_promise(async move {
            let (render, generation) = take(&state)?;
            let out = render.read_async().await;
            give_back(&state, render, generation);
            let out = out.map_err(js_error)?;
            let flat = |img: &veach::Image| -> js_sys::Float32Array {
                let v: Vec<f32> = img.pixels.iter().flatten().copied().collect();
                js_sys::Float32Array::from(v.as_slice())
            };
            let o = js_sys::Object::new();
            let set = |k: &str, v: JsValue| js_sys::Reflect::set(&o, &k.into(), &v).map(|_| ());
            set("width", out.film.mean.width.into())?;
            set("height", out.film.mean.height.into())?;
            set("spp", out.film.samples.into())?;
            set("mean", flat(&out.film.mean).into())?;
            set("variance", flat(&out.film.variance).into())?;
            let rgba: Vec<u8> = out
                .film
                .mean
                .to_srgb8(exposure)
                .chunks_exact(3)
                .flat_map(|p| [p[0], p[1], p[2], 255])
                .collect();
            set("rgba", js_sys::Uint8Array::from(rgba.as_slice()).into())?;
            set("paths", (out.stats.paths as f64).into())?;
            set("render_s", out.stats.render_s.into())?;
            set("wall_s", out.stats.wall_s.into())?;
            set("extension_rays", (out.stats.extension_rays as f64).into())?;
            set("shadow_rays", (out.stats.shadow_rays as f64).into())?;
            Ok(o.into())
        })
    }

    /// The image so far as a PNG file (sRGB, × `exposure`).
    pub fn png(&self, exposure: f32) -> js_sys::Promise {
        self.encoded(move |img| img.encode_png(exposure))
    }

    /// The image so far as a linear f32 RGB OpenEXR file.
    pub fn exr(&self) -> js_sys::Promise {
        self.encoded(|img| img.encode_exr())
    }
}

impl Veach {
    /// Reads the film and resolves to `encode`'s bytes of its mean image as a `Uint8Array`.
    fn encoded(
        &self,
        encode: impl FnOnce(&veach::Image) -> veach::Result<Vec<u8>> + 'static,
    ) -> js_sys::Promise {
        let state = self.state.clone();
        wasm_bindgen_futures::future_to_promise(async move {
            let (render, generation) = take(&state)?;
            let sums = render.read_sums_async().await;
            give_back(&state, render, generation);
            let image = sums.map_err(js_error)?.image().mean;
            let bytes = encode(&image).map_err(js_error)?;
            Ok(js_sys::Uint8Array::from(bytes.as_slice()).into())
        })
    }
}

/// The render in progress and its generation, taken out of `state` while a call awaits the
/// GPU (a second call meanwhile is refused rather than interleaved: the page makes its calls
/// one at a time).
fn take(state: &Rc<RefCell<State>>) -> Result<(ProgressiveRender, u64), JsValue> {
    let mut st = state.borrow_mut();
    let generation = st.generation;
    st.render.take().map(|r| (r, generation)).ok_or_else(|| {
        js_error("no render in progress (call start first), or a call on it is still running")
    })
}

/// Puts `render` back unless a `start` replaced it meanwhile.
fn give_back(state: &Rc<RefCell<State>>, render: ProgressiveRender, generation: u64) {
    let mut st = state.borrow_mut();
    if st.generation == generation {
        st.render = Some(render);
    }
}
