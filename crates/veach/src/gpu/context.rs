//! The GPU device Veach renders with: chosen explicitly, or handed over by the caller.

use crate::error::{Error, Result};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};

/// How to choose the adapter for a headless [`GpuContext`].
///
/// [`ContextOptions::from_env`] reads `VEACH_BACKEND` (`vulkan`, `metal`, `dx12`) and
/// `VEACH_ADAPTER` (a case-insensitive substring of the adapter name).
#[derive(Clone, Debug, Default)]
pub struct ContextOptions {
    /// Backends to consider; `None` is the platform's native one (Vulkan on Linux).
    pub backends: Option<wgpu::Backends>,
    /// Pick the first adapter whose name contains this (case-insensitive).
    pub adapter_name: Option<String>,
}

impl ContextOptions {
    /// Options from the `VEACH_BACKEND` and `VEACH_ADAPTER` environment variables.
    pub fn from_env() -> Result<Self> {
        let backends = match std::env::var("VEACH_BACKEND") {
            Ok(s) if !s.is_empty() => Some(parse_backend(&s)?),
            _ => None,
        };
        let adapter_name = std::env::var("VEACH_ADAPTER")
            .ok()
            .filter(|s| !s.is_empty());
        Ok(ContextOptions {
            backends,
            adapter_name,
        })
    }
}

fn parse_backend(s: &str) -> Result<wgpu::Backends> {
    match s.to_ascii_lowercase().as_str() {
        "vulkan" | "vk" => Ok(wgpu::Backends::VULKAN),
        "metal" => Ok(wgpu::Backends::METAL),
        "dx12" | "d3d12" => Ok(wgpu::Backends::DX12),
        "gl" | "gles" | "opengl" => Err(Error::InvalidConfig(
            "VEACH_BACKEND=gl: the OpenGL backend lacks the compute features Veach needs; use vulkan"
                .into(),
        )),
        other => Err(Error::InvalidConfig(format!(
            "VEACH_BACKEND={other}: expected vulkan, metal or dx12"
        ))),
    }
}

#[cfg(not(target_arch = "wasm32"))]
fn native_backends() -> wgpu::Backends {
    if cfg!(target_os = "macos") || cfg!(target_os = "ios") {
        wgpu::Backends::METAL
    } else if cfg!(windows) {
        wgpu::Backends::DX12 | wgpu::Backends::VULKAN
    } else {
        wgpu::Backends::VULKAN
    }
}

/// Optional features Veach uses when the adapter has them.
pub const OPTIONAL_FEATURES: wgpu::Features = wgpu::Features::SHADER_FLOAT32_ATOMIC
    .union(wgpu::Features::TIMESTAMP_QUERY)
    .union(wgpu::Features::TIMESTAMP_QUERY_INSIDE_ENCODERS)
    .union(wgpu::Features::SUBGROUP);

/// The limits a device must have for Veach: WebGPU's defaults (`wgpu::Limits::default()`:
/// among them 8 storage buffers per shader stage, the most one wavefront kernel binds, since
/// each kernel's layout holds only the path-state buffers it uses). What bounds a
/// render's size (`max_storage_buffer_binding_size`, `max_buffer_size`,
/// `max_texture_dimension_2d`) may stay at the defaults: Veach fits its paths in flight and
/// its scene textures to what the device has, and fails with a typed error where a scene
/// cannot fit at all.
pub fn minimum_limits() -> wgpu::Limits {
    wgpu::Limits::default()
}

/// The features a device must have for Veach: none. It uses [`OPTIONAL_FEATURES`] where the
/// device has them ([`optional_features`]).
pub fn required_features() -> wgpu::Features {
    wgpu::Features::empty()
}

/// The features of [`OPTIONAL_FEATURES`] that `adapter` has: request them too, for faster
/// splats (f32 atomics), GPU timings and subgroup loop exits.
pub fn optional_features(adapter: &wgpu::Adapter) -> wgpu::Features {
    adapter.features() & OPTIONAL_FEATURES
}

/// The limits to request for Veach on `adapter`: [`minimum_limits`], with the sizes that bound
/// scenes and renders raised to what the adapter offers. An application merges them into its
/// own: `app_limits.or_better_values_from(&veach::required_limits(&adapter))`.
pub fn required_limits(adapter: &wgpu::Adapter) -> wgpu::Limits {
    let a = adapter.limits();
    wgpu::Limits {
        max_storage_buffer_binding_size: a.max_storage_buffer_binding_size,
        max_buffer_size: a.max_buffer_size,
        max_texture_dimension_2d: a.max_texture_dimension_2d,
        ..minimum_limits()
    }
}

/// A wgpu device and queue with what Veach knows about them.
///
/// Cheap to clone (wgpu handles are reference counted).
#[derive(Clone)]
pub struct GpuContext {
    /// The device.
    pub device: wgpu::Device,
    /// Its queue.
    pub queue: wgpu::Queue,
    /// The adapter's description.
    pub adapter_info: wgpu::AdapterInfo,
    /// The device's limits (what was requested, which is what the adapter offers).
    pub limits: wgpu::Limits,
    /// The device's features.
    pub features: wgpu::Features,
    errors: Arc<Mutex<Vec<String>>>,
    lost: Arc<Mutex<Option<String>>>,
    memory: Arc<MemoryAccount>,
}

/// GPU memory that Veach holds on a context, against an optional budget; shared by the
/// context's clones.
#[derive(Debug)]
struct MemoryAccount {
    /// Bytes; `u64::MAX` for no budget.
    budget: AtomicU64,
    in_use: AtomicU64,
}

/// GPU memory reserved on a [`GpuContext`]'s account for a group of buffers (a scene, a
/// film, a render's path state); returned to the account when dropped.
#[derive(Debug)]
pub struct MemoryReservation {
    account: Arc<MemoryAccount>,
    bytes: u64,
}

impl MemoryReservation {
    /// The reserved bytes.
    pub fn bytes(&self) -> u64 {
        self.bytes
    }
}

impl Drop for MemoryReservation {
    fn drop(&mut self) {
        self.account.in_use.fetch_sub(self.bytes, Ordering::AcqRel);
    }
}

impl std::fmt::Debug for GpuContext {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("GpuContext")
            .field("adapter", &self.adapter_info.name)
            .field("backend", &self.adapter_info.backend)
            .finish_non_exhaustive()
    }
}

impl GpuContext {
    /// A headless device chosen by [`ContextOptions::from_env`].
    #[cfg(not(target_arch = "wasm32"))]
    pub fn new() -> Result<Self> {
        Self::with_options(&ContextOptions::from_env()?)
    }

    /// A headless device chosen by `options`.
    ///
    /// Among the adapters of the chosen backends (Vulkan on Linux), a discrete GPU is preferred
    /// over an integrated one, over a virtual one, over a CPU (lavapipe). The choice is logged.
    #[cfg(not(target_arch = "wasm32"))]
    pub fn with_options(options: &ContextOptions) -> Result<Self> {
        pollster::block_on(Self::new_async(options))
    }

    /// [`with_options`](Self::with_options) without blocking: the context of an application
    /// with its own executor, and the only way to make one on the web, where it is the
    /// browser's WebGPU adapter (`navigator.gpu`, high-performance preferred; `options` are
    /// not used there).
    pub async fn new_async(options: &ContextOptions) -> Result<Self> {
        let adapter = Self::choose_adapter(options).await?;
        let info = adapter.get_info();
        log::info!(
            "adapter: {} ({:?}, {:?}, driver {} {})",
            info.name,
            info.backend,
            info.device_type,
            info.driver,
            info.driver_info
        );
        let limits = adapter.limits();
        // Subgroup operations and timestamps are left to native backends.
        let features = if cfg!(target_arch = "wasm32") {
            wgpu::Features::empty()
        } else {
            adapter.features() & OPTIONAL_FEATURES
        };
        let (device, queue) = adapter
            .request_device(&wgpu::DeviceDescriptor {
                label: Some("veach"),
                required_features: features,
                required_limits: limits.clone(),
                experimental_features: wgpu::ExperimentalFeatures::disabled(),
                memory_hints: wgpu::MemoryHints::Performance,
                trace: wgpu::Trace::Off,
            })
            .await
            .map_err(|e| Error::RequestDevice(e.to_string()))?;
        let ctx = Self::from_device(device, queue, info)?;
        // The device is Veach's own: errors outside its error scopes (there should be none)
        // and device loss are recorded for the next call to report.
        {
            let errors = ctx.errors.clone();
            ctx.device
                .on_uncaptured_error(Arc::new(move |e: wgpu::Error| {
                    log::error!("wgpu: {e}");
                    if let Ok(mut v) = errors.lock() {
                        v.push(e.to_string());
                    }
                }));
        }
        {
            let lost = ctx.lost.clone();
            ctx.device.set_device_lost_callback(move |reason, msg| {
                log::error!("device lost: {reason:?} {msg}");
                if let Ok(mut l) = lost.lock() {
                    *l = Some(format!("{reason:?}: {msg}"));
                }
            });
        }
        Ok(ctx)
    }

    /// The browser's WebGPU adapter.
    #[cfg(target_arch = "wasm32")]
    async fn choose_adapter(_options: &ContextOptions) -> Result<wgpu::Adapter> {
        let mut desc = wgpu::InstanceDescriptor::new_without_display_handle();
        desc.backends = wgpu::Backends::BROWSER_WEBGPU;
        let instance = wgpu::Instance::new(desc);
        instance
            .request_adapter(&wgpu::RequestAdapterOptions {
                power_preference: wgpu::PowerPreference::HighPerformance,
                force_fallback_adapter: false,
                compatible_surface: None,
                ..Default::default()
            })
            .await
            .map_err(|e| Error::NoAdapter(format!("no WebGPU adapter in this browser: {e}")))
    }

    /// The adapter `options` choose among the native backends' (see
    /// [`with_options`](Self::with_options)).
    #[cfg(not(target_arch = "wasm32"))]
    async fn choose_adapter(options: &ContextOptions) -> Result<wgpu::Adapter> {
        let backends = options.backends.unwrap_or_else(native_backends);
        let mut desc = wgpu::InstanceDescriptor::new_without_display_handle();
        desc.backends = backends;
        let instance = wgpu::Instance::new(desc);
        let adapters = instance.enumerate_adapters(backends).await;
        let names: Vec<String> = adapters
            .iter()
            .map(|a| {
                let i = a.get_info();
                format!("{} ({:?})", i.name, i.backend)
            })
            .collect();
        let rank = |t: wgpu::DeviceType| match t {
            wgpu::DeviceType::DiscreteGpu => 0,
            wgpu::DeviceType::IntegratedGpu => 1,
            wgpu::DeviceType::VirtualGpu => 2,
            wgpu::DeviceType::Cpu => 3,
            wgpu::DeviceType::Other => 4,
        };
        let mut candidates: Vec<wgpu::Adapter> = adapters
            .into_iter()
            .filter(|a| a.get_info().backend != wgpu::Backend::Gl)
            .filter(|a| match &options.adapter_name {
                Some(n) => a.get_info().name.to_lowercase().contains(&n.to_lowercase()),
                None => true,
            })
            .collect();
        candidates.sort_by_key(|a| rank(a.get_info().device_type));
        let Some(adapter) = candidates.into_iter().next() else {
            let fix = if backends.contains(wgpu::Backends::VULKAN) {
                " On Debian/Ubuntu install Mesa's Vulkan drivers (which include the lavapipe \
                 software renderer): sudo apt-get install mesa-vulkan-drivers"
            } else {
                ""
            };
            return Err(Error::NoAdapter(match &options.adapter_name {
                Some(n) => format!(
                    "no {backends:?} adapter matches VEACH_ADAPTER={n:?}; found: [{}].{fix}",
                    names.join(", ")
                ),
                None => format!("no {backends:?} adapter found.{fix}"),
            }));
        };
        Ok(adapter)
    }

    /// Wraps a device and queue the caller already has (its limits and features are read from
    /// the device), after checking that the device has [`minimum_limits`]: a device created
    /// with less is refused with [`Error::DeviceRequirements`] naming each limit short and the
    /// value needed (request [`required_limits`] and [`optional_features`] when creating it).
    ///
    /// The device stays the caller's: Veach sets no uncaptured-error handler and no
    /// device-lost callback on it. Each of Veach's calls runs its GPU work inside its own
    /// error scopes (validation and out-of-memory; scopes are per thread) and returns what
    /// they caught as an [`Error`]: the application's own errors still reach its handler,
    /// and several contexts on one device each see only their own.
    pub fn from_device(
        device: wgpu::Device,
        queue: wgpu::Queue,
        adapter_info: wgpu::AdapterInfo,
    ) -> Result<Self> {
        let mut short = Vec::new();
        minimum_limits().check_limits_with_fail_fn(&device.limits(), false, |name, needed, has| {
            short.push(format!("{name} is {has}, Veach needs {needed}"));
        });
        if !short.is_empty() {
            return Err(Error::DeviceRequirements(format!(
                "{} (request veach::gpu::context::required_limits(&adapter) when creating the device)",
                short.join("; ")
            )));
        }
        let errors = Arc::new(Mutex::new(Vec::new()));
        let lost = Arc::new(Mutex::new(None));
        Ok(GpuContext {
            limits: device.limits(),
            features: device.features(),
            device,
            queue,
            adapter_info,
            errors,
            lost,
            memory: Arc::new(MemoryAccount {
                budget: AtomicU64::new(u64::MAX),
                in_use: AtomicU64::new(0),
            }),
        })
    }

    /// Limits the GPU memory Veach may hold on this context (scene, film and path-state
    /// buffers) to `bytes`, or lifts the limit (`None`, the default). An allocation that would
    /// exceed it fails with [`Error::OutOfMemory`] before anything is allocated, so an
    /// embedding application can keep the renderer within its share of the GPU. Lowering the
    /// budget below what is held frees nothing; it only refuses further allocations.
    pub fn set_memory_budget(&self, bytes: Option<u64>) {
        self.memory
            .budget
            .store(bytes.unwrap_or(u64::MAX), Ordering::Release);
    }

    /// The memory budget, if any.
    pub fn memory_budget(&self) -> Option<u64> {
        match self.memory.budget.load(Ordering::Acquire) {
            u64::MAX => None,
            b => Some(b),
        }
    }

    /// Bytes of GPU memory Veach holds on this context.
    pub fn memory_in_use(&self) -> u64 {
        self.memory.in_use.load(Ordering::Acquire)
    }

    /// Reserves `bytes` for `what` on the context's account, or fails with
    /// [`Error::OutOfMemory`] naming both if the budget would be exceeded.
    pub fn reserve_memory(&self, what: &str, bytes: u64) -> Result<MemoryReservation> {
        let budget = self.memory.budget.load(Ordering::Acquire);
        let mut cur = self.memory.in_use.load(Ordering::Acquire);
        loop {
            let next = cur.saturating_add(bytes);
            if next > budget {
                return Err(Error::OutOfMemory(format!(
                    "{what} needs {bytes} bytes, {cur} of the {budget}-byte GPU memory budget \
                     are in use"
                )));
            }
            match self.memory.in_use.compare_exchange(
                cur,
                next,
                Ordering::AcqRel,
                Ordering::Acquire,
            ) {
                Ok(_) => {
                    return Ok(MemoryReservation {
                        account: self.memory.clone(),
                        bytes,
                    });
                }
                Err(now) => cur = now,
            }
        }
    }

    /// A one-line description of the adapter: name, backend, driver.
    pub fn adapter_summary(&self) -> String {
        let i = &self.adapter_info;
        format!(
            "{} ({:?}, {:?}, {} {})",
            i.name, i.backend, i.device_type, i.driver, i.driver_info
        )
    }

    /// Returns the first GPU error recorded since the last check (device lost, validation,
    /// out of memory), clearing the record.
    pub fn check(&self) -> Result<()> {
        if let Ok(l) = self.lost.lock()
            && let Some(msg) = l.as_ref()
        {
            return Err(Error::DeviceLost(msg.clone()));
        }
        if let Ok(mut v) = self.errors.lock()
            && !v.is_empty()
        {
            let first = v.remove(0);
            v.clear();
            return Err(Error::Gpu(first));
        }
        Ok(())
    }

    /// Waits for all submitted work, then reports any recorded error.
    #[cfg(not(target_arch = "wasm32"))]
    pub fn wait(&self) -> Result<()> {
        pollster::block_on(self.wait_async())
    }

    /// Waits for all submitted work, then reports any recorded error: the asynchronous
    /// [`wait`](Self::wait). On the web the future waits for the browser's answer; on native
    /// backends it waits on the device in its first poll (it blocks the thread that polls
    /// it, as the device's own wait does).
    pub async fn wait_async(&self) -> Result<()> {
        let (done, work_done) = callback::<()>();
        self.queue.on_submitted_work_done(move || done(()));
        // A failed wait (a lost device) may never call back: its error first.
        #[cfg(not(target_arch = "wasm32"))]
        if let Err(e) = self.device.poll(wgpu::PollType::wait_indefinitely()) {
            self.check()?;
            return Err(Error::Gpu(format!("poll: {e}")));
        }
        work_done.await;
        self.check()
    }

    /// Runs `f` inside validation and out-of-memory error scopes and returns the first error
    /// (a lost device's as [`Error::DeviceLost`]).
    ///
    /// On the web, where a scope's result arrives only asynchronously, the scopes' errors
    /// are recorded when they arrive and returned by the next call that waits on the GPU
    /// ([`wait_async`](Self::wait_async), a read-back, [`scoped_async`](Self::scoped_async)).
    pub fn scoped<T>(&self, f: impl FnOnce() -> T) -> Result<T> {
        #[cfg(not(target_arch = "wasm32"))]
        {
            pollster::block_on(self.scoped_async(f))
        }
        #[cfg(target_arch = "wasm32")]
        {
            let oom = self.device.push_error_scope(wgpu::ErrorFilter::OutOfMemory);
            let val = self.device.push_error_scope(wgpu::ErrorFilter::Validation);
            let out = f();
            let (v, o) = (val.pop(), oom.pop());
            let errors = self.errors.clone();
            wasm_bindgen_futures::spawn_local(async move {
                for e in [v.await, o.await].into_iter().flatten() {
                    log::error!("wgpu: {e}");
                    if let Ok(mut list) = errors.lock() {
                        list.push(e.to_string());
                    }
                }
            });
            self.check()?;
            Ok(out)
        }
    }

    /// Awaits `work` inside validation and out-of-memory error scopes: its error, else the
    /// scopes' first (the asynchronous [`guard`](Self::guard)).
    pub async fn guard_async<T>(
        &self,
        work: impl std::future::Future<Output = Result<T>>,
    ) -> Result<T> {
        let oom = self.device.push_error_scope(wgpu::ErrorFilter::OutOfMemory);
        let val = self.device.push_error_scope(wgpu::ErrorFilter::Validation);
        let out = work.await;
        let scopes = (val.pop().await, oom.pop().await);
        self.scope_result(out, scopes)?
    }

    /// [`scoped`](Self::scoped), waiting for the scopes' results without blocking.
    pub async fn scoped_async<T>(&self, f: impl FnOnce() -> T) -> Result<T> {
        self.guard_async(async { Ok(f()) }).await
    }

    /// `out`, or the first error of the (validation, out-of-memory) scopes' results, or of
    /// what the context recorded (a lost device, an uncaptured error).
    fn scope_result<T>(
        &self,
        out: T,
        (v, o): (Option<wgpu::Error>, Option<wgpu::Error>),
    ) -> Result<T> {
        self.check()?;
        if let Some(e) = o {
            return Err(Error::OutOfMemory(format!("wgpu: {e}")));
        }
        if let Some(e) = v {
            let msg = e.to_string();
            if msg.to_ascii_lowercase().contains("device is lost")
                || msg.to_ascii_lowercase().contains("device lost")
            {
                return Err(Error::DeviceLost(msg));
            }
            return Err(Error::Gpu(msg));
        }
        Ok(out)
    }

    /// [`GpuContext::scoped`] for a fallible `f`: its error, else the scopes' first.
    pub fn guard<T>(&self, f: impl FnOnce() -> Result<T>) -> Result<T> {
        self.scoped(f)?
    }

    /// Reads back a buffer (which must have `COPY_SRC` usage) as `T`s.
    #[cfg(not(target_arch = "wasm32"))]
    pub fn read_buffer<T: bytemuck::Pod>(&self, src: &wgpu::Buffer) -> Result<Vec<T>> {
        self.read_buffer_range(src, 0, src.size())
    }

    /// Reads `size` bytes of `src` from byte `offset` back to the host (both multiples of 4,
    /// within the buffer; `src` needs `COPY_SRC`).
    #[cfg(not(target_arch = "wasm32"))]
    pub fn read_buffer_range<T: bytemuck::Pod>(
        &self,
        src: &wgpu::Buffer,
        offset: u64,
        size: u64,
    ) -> Result<Vec<T>> {
        pollster::block_on(self.read_buffer_range_async(src, offset, size))
    }

    /// [`read_buffer`](Self::read_buffer) without blocking (see
    /// [`wait_async`](Self::wait_async)).
    pub async fn read_buffer_async<T: bytemuck::Pod>(&self, src: &wgpu::Buffer) -> Result<Vec<T>> {
        self.read_buffer_range_async(src, 0, src.size()).await
    }

    /// [`read_buffer_range`](Self::read_buffer_range) without blocking (see
    /// [`wait_async`](Self::wait_async)).
    pub async fn read_buffer_range_async<T: bytemuck::Pod>(
        &self,
        src: &wgpu::Buffer,
        offset: u64,
        size: u64,
    ) -> Result<Vec<T>> {
        let staging = self.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("readback"),
            size,
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let mut enc = self.device.create_command_encoder(&Default::default());
        enc.copy_buffer_to_buffer(src, offset, &staging, 0, size);
        self.queue.submit([enc.finish()]);
        let slice = staging.slice(..);
        let (mapped, map_done) = callback();
        slice.map_async(wgpu::MapMode::Read, mapped);
        self.wait_async().await?;
        map_done
            .await
            .map_err(|e| Error::Gpu(format!("buffer map: {e}")))?;
        let view = slice
            .get_mapped_range()
            .map_err(|e| Error::Gpu(format!("mapped range: {e}")))?;
        let out = bytemuck::pod_collect_to_vec(&view);
        drop(view);
        staging.unmap();
        Ok(out)
    }

    /// Checks that a storage binding of `bytes` fits the adapter's limits.
    pub fn check_binding(&self, what: &str, bytes: u64) -> Result<()> {
        let lim = self.limits.max_storage_buffer_binding_size;
        if bytes > lim {
            return Err(Error::LimitExceeded {
                what: what.into(),
                limit: "max_storage_buffer_binding_size",
                needed: bytes,
                available: lim,
            });
        }
        if bytes > self.limits.max_buffer_size {
            return Err(Error::LimitExceeded {
                what: what.into(),
                limit: "max_buffer_size",
                needed: bytes,
                available: self.limits.max_buffer_size,
            });
        }
        Ok(())
    }
}

/// What a wgpu callback delivers, shared between the callback and the future awaiting it.
struct Delivery<T> {
    value: Option<T>,
    waker: Option<std::task::Waker>,
}

/// A callback for wgpu and the future that completes with the value it is called with.
fn callback<T: Send + 'static>() -> (
    impl FnOnce(T) + Send + 'static,
    impl std::future::Future<Output = T>,
) {
    let shared = Arc::new(Mutex::new(Delivery {
        value: None,
        waker: None,
    }));
    let sender = shared.clone();
    let deliver = move |v: T| {
        let mut d = sender.lock().unwrap_or_else(|e| e.into_inner());
        d.value = Some(v);
        if let Some(w) = d.waker.take() {
            w.wake();
        }
    };
    let future = std::future::poll_fn(move |cx| {
        let mut d = shared.lock().unwrap_or_else(|e| e.into_inner());
        match d.value.take() {
            Some(v) => std::task::Poll::Ready(v),
            None => {
                d.waker = Some(cx.waker().clone());
                std::task::Poll::Pending
            }
        }
    });
    (deliver, future)
}
