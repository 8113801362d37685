//! The one error type of the library.

use std::path::PathBuf;

/// Everything that can go wrong in Veach, as one typed enum.
///
/// Every variant's message names what failed and, where there is one, the fix.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// The glTF document could not be parsed or failed the glTF validation.
    #[error("invalid glTF: {0}")]
    Gltf(String),
    /// The glTF document parsed but its content is unusable; `what` names the mesh, accessor or
    /// node at fault.
    #[error("invalid scene: {what}: {problem}")]
    InvalidScene {
        /// The offending object, e.g. `mesh 3 "Floor" primitive 0, accessor 7 (POSITION)`.
        what: String,
        /// What is wrong with it.
        problem: String,
    },
    /// The glTF asks for an extension Veach does not implement in `extensionsRequired`.
    #[error("unsupported required glTF extension {0}")]
    UnsupportedExtension(String),
    /// No usable GPU adapter was found.
    #[error("no usable GPU adapter: {0}")]
    NoAdapter(String),
    /// The device could not be created with what Veach needs.
    #[error("could not create a GPU device: {0}")]
    RequestDevice(String),
    /// A device handed to [`crate::GpuContext::from_device`] lacks limits Veach needs; the
    /// message names each limit, its value and the value needed.
    #[error("the device lacks what Veach needs: {0}")]
    DeviceRequirements(String),
    /// A GPU limit of the adapter is too small for the request.
    #[error(
        "GPU limit exceeded: {what} needs {needed} bytes but the adapter's {limit} allows {available}"
    )]
    LimitExceeded {
        /// What needed the resource (e.g. "triangle buffer").
        what: String,
        /// The name of the adapter limit.
        limit: &'static str,
        /// Bytes needed.
        needed: u64,
        /// The most bytes the limit allows.
        available: u64,
    },
    /// A WGSL shader failed to assemble, parse or validate.
    #[error("shader {name}: {message}")]
    Shader {
        /// The kernel or module.
        name: String,
        /// The diagnostic.
        message: String,
    },
    /// wgpu reported a validation error, out-of-memory or an internal error.
    #[error("GPU error: {0}")]
    Gpu(String),
    /// GPU memory ran out: an allocation would exceed the context's memory budget
    /// ([`crate::GpuContext::set_memory_budget`]), or the driver failed it.
    #[error("out of GPU memory: {0}")]
    OutOfMemory(String),
    /// The GPU device was lost (driver reset, `Device::destroy`, ...).
    #[error("GPU device lost: {0}")]
    DeviceLost(String),
    /// A configuration value is out of range.
    #[error("invalid configuration: {0}")]
    InvalidConfig(String),
    /// The driver ended shader loops before they were done: lavapipe (llvmpipe) ends every loop
    /// of a shader invocation once its loops together have run 65535 iterations
    /// (`LP_MAX_TGSI_LOOP_ITERATIONS`), silently. `loops` ray traversals (or virtual point
    /// light gathers) were cut short, so the image would be wrong; it is not returned. Only a
    /// scene whose rays need tens of thousands of traversal steps (thousands of triangles
    /// overlapping along one ray) meets it; GPUs have no such limit.
    #[error(
        "{loops} ray traversals were cut short by the driver's loop limit (lavapipe ends a shader \
         invocation's loops after 65535 iterations): this scene's rays need traversals too long \
         for this adapter, and the image would be wrong"
    )]
    LoopLimit {
        /// Traversals and gather loops cut short in a render; 1 for a batch cast, which
        /// flags that it was cut short but not how often.
        loops: u64,
    },
    /// An image could not be encoded or decoded.
    #[error("image {path}: {message}")]
    Image {
        /// The image file.
        path: PathBuf,
        /// The problem.
        message: String,
    },
    /// A buffer or texture handed to Veach does not fit what it is for: wrong usage, size,
    /// format or dimension, or made on another device (caught as a validation error).
    #[error("{resource}: {problem}")]
    IncompatibleResource {
        /// Which resource.
        resource: &'static str,
        /// What is wrong with it.
        problem: String,
    },
    /// A partial film file is not one, or is damaged ([`crate::partial::PartialFilm::load`]).
    #[error("partial film {path}: {message}")]
    PartialFilm {
        /// The file.
        path: PathBuf,
        /// The problem.
        message: String,
    },
}

/// `Result` with [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;

impl Error {
    /// A GPU validation error of a call that used `resource` handed in by the caller, as
    /// [`Error::IncompatibleResource`] (other errors unchanged).
    pub(crate) fn into_resource_error(self, resource: &'static str) -> Self {
        match self {
            Error::Gpu(problem) => Error::IncompatibleResource { resource, problem },
            e => e,
        }
    }

    pub(crate) fn invalid(what: impl Into<String>, problem: impl Into<String>) -> Self {
        Error::InvalidScene {
            what: what.into(),
            problem: problem.into(),
        }
    }
}
