//! GPU side: device context, buffer layouts, scene upload, pipelines and ray casting.

pub mod context;
pub mod layout;
pub mod profile;
/// Batch ray casts for tests and benchmarks (native backends: they wait on the device).
#[cfg(not(target_arch = "wasm32"))]
pub mod raycast;
pub mod scene_buffers;

pub use context::{ContextOptions, GpuContext, MemoryReservation};
#[cfg(not(target_arch = "wasm32"))]
pub use raycast::RayCaster;
#[cfg(feature = "bench-reference")]
#[cfg(not(target_arch = "wasm32"))]
pub use raycast::ReferenceCaster;
pub use scene_buffers::{LightTable, SceneBuffers, SceneFeatures};

use crate::error::Result;

/// Creates a storage buffer initialised with `data` (padded with zeros to at least 256 bytes:
/// empty bindings are not allowed, and a binding must hold at least one element of its WGSL
/// struct), usable as a copy source and destination.
#[cfg(feature = "bench-reference")]
pub(crate) fn storage_buffer<T: bytemuck::Pod>(
    ctx: &GpuContext,
    label: &str,
    data: &[T],
) -> Result<wgpu::Buffer> {
    let bytes: &[u8] = bytemuck::cast_slice(data);
    ctx.check_binding(label, bytes.len() as u64)?;
    let mut padded;
    let contents = if bytes.len() < 256 {
        padded = bytes.to_vec();
        padded.resize(256, 0);
        &padded[..]
    } else {
        bytes
    };
    ctx.scoped(|| {
        use wgpu::util::DeviceExt;
        ctx.device
            .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some(label),
                contents,
                usage: wgpu::BufferUsages::STORAGE
                    | wgpu::BufferUsages::COPY_SRC
                    | wgpu::BufferUsages::COPY_DST,
            })
    })
}

/// A storage bind-group-layout entry.
pub(crate) fn storage_entry(binding: u32, read_only: bool) -> wgpu::BindGroupLayoutEntry {
    wgpu::BindGroupLayoutEntry {
        binding,
        visibility: wgpu::ShaderStages::COMPUTE,
        ty: wgpu::BindingType::Buffer {
            ty: wgpu::BufferBindingType::Storage { read_only },
            has_dynamic_offset: false,
            min_binding_size: None,
        },
        count: None,
    }
}

/// A compute binding of a read-only rgba32uint storage texture (read with `textureLoad`, which
/// on lavapipe, unlike a sampled texture's, takes no mip level: `shaders/shared/scene.wgsl`).
pub(crate) fn storage_texture_entry(binding: u32) -> wgpu::BindGroupLayoutEntry {
    wgpu::BindGroupLayoutEntry {
        binding,
        visibility: wgpu::ShaderStages::COMPUTE,
        ty: wgpu::BindingType::StorageTexture {
            access: wgpu::StorageTextureAccess::ReadOnly,
            format: wgpu::TextureFormat::Rgba32Uint,
            view_dimension: wgpu::TextureViewDimension::D2,
        },
        count: None,
    }
}

/// A uniform bind-group-layout entry.
pub(crate) fn uniform_entry(binding: u32) -> wgpu::BindGroupLayoutEntry {
    wgpu::BindGroupLayoutEntry {
        binding,
        visibility: wgpu::ShaderStages::COMPUTE,
        ty: wgpu::BindingType::Buffer {
            ty: wgpu::BufferBindingType::Uniform,
            has_dynamic_offset: false,
            min_binding_size: None,
        },
        count: None,
    }
}

/// Builds the compute pipeline of kernel `name` (entry point `main`) with explicit bind group
/// layouts and values for its pipeline-overridable constants, validating the assembled WGSL
/// with naga first.
pub(crate) fn kernel_pipeline_with(
    ctx: &GpuContext,
    name: &str,
    layouts: &[&wgpu::BindGroupLayout],
    constants: &[(&str, f64)],
) -> Result<wgpu::ComputePipeline> {
    kernel_pipeline_from(ctx, name, layouts, constants, Variant::default())
}

/// How a kernel's WGSL is assembled, beyond the values of its pipeline-overridable constants.
#[derive(Clone, Copy, Default)]
pub(crate) struct Variant<'a> {
    /// Module aliases: `#import A` includes module B for each `(A, B)` (variants of a module,
    /// e.g. the splat film with or without f32 atomics).
    pub aliases: &'a [(&'a str, &'a str)],
    /// Array sizes set in the source ([`crate::shader::with_sizes`]): the traversal stack's.
    pub sizes: &'a [(&'a str, u32)],
    /// Features whose code is left out (`#if` blocks, [`crate::shader`]): what the scene lacks.
    pub without: &'a [&'a str],
}

/// The name of the traversal stack's size in `shaders/shared/intersect.wgsl`.
pub(crate) const STACK_SIZE: &str = "STACK_SIZE";

/// The `STACK_SIZE` of the traversal kernels for `scene` ([`crate::bvh::shader_stack_size`] of
/// the depth of the tree it uploaded).
pub(crate) fn stack_size(scene: &SceneBuffers) -> (&'static str, u32) {
    (STACK_SIZE, crate::bvh::shader_stack_size(scene.tree_depth))
}

/// A kernel's WGSL, assembled for a [`Variant`] and validated, with the bindings its entry
/// point uses (naga's analysis, called functions included).
pub(crate) struct AssembledKernel {
    /// The kernel's name.
    pub name: String,
    /// The WGSL.
    pub source: String,
    /// `(group, binding)` of every resource the entry point uses, sorted.
    pub bindings: Vec<(u32, u32)>,
}

impl AssembledKernel {
    /// The bindings of `group` the entry point uses.
    pub(crate) fn group(&self, group: u32) -> Vec<u32> {
        self.bindings
            .iter()
            .filter(|(g, _)| *g == group)
            .map(|(_, b)| *b)
            .collect()
    }
}

/// Assembles and validates kernel `name` for `variant` (with the adapter's subgroup variant
/// of the traversal loops).
pub(crate) fn assemble_kernel(
    ctx: &GpuContext,
    name: &str,
    variant: Variant,
) -> Result<AssembledKernel> {
    // Traversal loops converge by subgroup where the adapter has subgroups (converge.wgsl).
    let mut aliases = variant.aliases.to_vec();
    if ctx.features.contains(wgpu::Features::SUBGROUP) {
        aliases.push(("converge", "converge_subgroup"));
    }
    let source = crate::shader::with_sizes(
        crate::shader::kernel_source_variant(name, &aliases, variant.without)?,
        variant.sizes,
    );
    let bindings = crate::shader::used_bindings(name, &source)?;
    Ok(AssembledKernel {
        name: name.to_string(),
        source,
        bindings,
    })
}

/// The compute pipeline of an assembled kernel (entry point `main`) with bind group
/// `layouts` and pipeline-overridable `constants`.
pub(crate) fn kernel_pipeline_of(
    ctx: &GpuContext,
    kernel: AssembledKernel,
    layouts: &[&wgpu::BindGroupLayout],
    constants: &[(&str, f64)],
) -> Result<wgpu::ComputePipeline> {
    let name = kernel.name.as_str();
    ctx.scoped(|| {
        let module = ctx
            .device
            .create_shader_module(wgpu::ShaderModuleDescriptor {
                label: Some(name),
                source: wgpu::ShaderSource::Wgsl(kernel.source.as_str().into()),
            });
        let layouts: Vec<Option<&wgpu::BindGroupLayout>> =
            layouts.iter().copied().map(Some).collect();
        let layout = ctx
            .device
            .create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
                label: Some(name),
                bind_group_layouts: &layouts,
                immediate_size: 0,
            });
        ctx.device
            .create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                label: Some(name),
                layout: Some(&layout),
                module: &module,
                entry_point: Some("main"),
                compilation_options: wgpu::PipelineCompilationOptions {
                    constants,
                    zero_initialize_workgroup_memory: true,
                },
                cache: None,
            })
    })
}

/// [`kernel_pipeline_with`] for a [`Variant`] of the kernel.
pub(crate) fn kernel_pipeline_from(
    ctx: &GpuContext,
    name: &str,
    layouts: &[&wgpu::BindGroupLayout],
    constants: &[(&str, f64)],
    variant: Variant,
) -> Result<wgpu::ComputePipeline> {
    kernel_pipeline_of(
        ctx,
        assemble_kernel(ctx, name, variant)?,
        layouts,
        constants,
    )
}

/// Workgroup counts `(x, y)` and the row pitch in invocations for `count` items with
/// `workgroup_size` invocations per workgroup, respecting the per-dimension limit.
pub(crate) fn grid_2d(ctx: &GpuContext, count: u32, workgroup_size: u32) -> (u32, u32, u32) {
    let groups = count.div_ceil(workgroup_size).max(1);
    let max_x = ctx.limits.max_compute_workgroups_per_dimension.max(1);
    let x = groups.min(max_x);
    let y = groups.div_ceil(x);
    (x, y, x * workgroup_size)
}
