//! A method's render plan as data: the techniques it evaluates, the per-path state it needs,
//! and the ordered stages of its phases, which the scheduler ([`super::wavefront`]) records
//! and submits. Each method's plan is written out in its own file (`pt.rs`, `lt.rs`,
//! `bpt.rs`, `vpl.rs`, `vcm.rs`, `ppm.rs`); reading one tells what that method runs.

use crate::gpu::layout::GpuLightVertex;

/// A wavefront kernel variant: a WGSL kernel of `shaders/kernels/` with the values of the
/// pipeline constants that fix its role. Only the kernels of a render's plan are compiled.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub(crate) enum Kernel {
    /// One primary ray per pixel of the sub-pass; starts camera subpaths.
    CameraGenerate,
    /// One emitted ray per light subpath; starts light subpaths.
    LightGenerate,
    /// Turns the next-queue counter into the current queue and the indirect arguments.
    QueueSetupExtend,
    /// Closest hit of every queued extension ray.
    Extend,
    /// Light subpath vertices: store, connect to the camera (t = 1), scatter.
    LightShade,
    /// Camera subpath vertices with connections to stored light vertices (s ≥ 2), shadow
    /// rays splatted at the pixel.
    CameraShadeConnect,
    /// Camera subpath vertices with emission and light sampling only (s ≤ 1), shadow rays
    /// adding to the path's own radiance: path tracing's, whose weights need none of the
    /// reverse pdfs of the light-side techniques (`CAMERA_SIDE_ONLY`).
    CameraShade,
    /// [`Kernel::CameraShade`] whose paths stop at their first non-delta vertex (split by
    /// the sampled lobe at a layered material) for the virtual point light gather.
    CameraShadeGather,
    /// Turns the shadow-queue counter into indirect arguments.
    QueueSetupShadow,
    /// Any hit of every queued shadow ray, adding to its path's radiance.
    Shadow,
    /// Any hit of every queued shadow ray, splatting at its pixel.
    SplatShadow,
    /// Adds every camera path's radiance to the film.
    Accumulate,
    /// Connects paths stopped for the gather to one chunk of virtual point lights.
    VplGather,
    /// Advances the gather to the next chunk.
    VplNextChunk,
    /// At the end of a pass, over all pixels: the pass's splats into the sums, and the
    /// squares of the pixels' whole estimates.
    FoldSplats,
    /// Vertex merging's grid: every stored light vertex counted in its bucket.
    GridCount,
    /// The buckets' counts into their first entries (one workgroup).
    GridScan,
    /// Every stored light vertex's index appended to its bucket.
    GridScatter,
    /// Vertex merging at every queued camera hit, before camera shading (vcm).
    Merge,
    /// Vertex merging at the camera paths stopped at their first non-delta vertex (ppm).
    MergeGathered,
}

/// Every kernel variant (the scheduler's pipeline slots are indexed by position here).
pub(crate) const KERNELS: [Kernel; 20] = [
    Kernel::CameraGenerate,
    Kernel::LightGenerate,
    Kernel::QueueSetupExtend,
    Kernel::Extend,
    Kernel::LightShade,
    Kernel::CameraShadeConnect,
    Kernel::CameraShade,
    Kernel::CameraShadeGather,
    Kernel::QueueSetupShadow,
    Kernel::Shadow,
    Kernel::SplatShadow,
    Kernel::Accumulate,
    Kernel::VplGather,
    Kernel::VplNextChunk,
    Kernel::FoldSplats,
    Kernel::GridCount,
    Kernel::GridScan,
    Kernel::GridScatter,
    Kernel::Merge,
    Kernel::MergeGathered,
];

/// A render option that kernels take as a pipeline constant: the constant's name and which
/// kernels take it.
pub(crate) type PipelineOption = (&'static str, fn(Kernel) -> bool);

/// The render options that kernels take as pipeline constants (the scheduler's
/// `Specialisation` gives each its value).
pub(crate) const PIPELINE_OPTIONS: [PipelineOption; 3] = [
    ("SOBOL", Kernel::draws_random_numbers),
    ("AOVS", Kernel::writes_aovs),
    ("TECHNIQUE_IMAGES", Kernel::writes_technique_images),
];

impl Kernel {
    /// Position in [`KERNELS`].
    pub(crate) fn index(self) -> usize {
        KERNELS.iter().position(|&k| k == self).unwrap_or(0)
    }

    /// The WGSL file (`shaders/kernels/NAME.wgsl`).
    pub(crate) fn source(self) -> &'static str {
        match self {
            Kernel::CameraGenerate => "camera_generate",
            Kernel::LightGenerate => "light_generate",
            Kernel::QueueSetupExtend => "queue_setup_extend",
            Kernel::Extend => "extend",
            Kernel::LightShade => "light_shade",
            Kernel::CameraShadeConnect | Kernel::CameraShade | Kernel::CameraShadeGather => {
                "camera_shade"
            }
            Kernel::QueueSetupShadow => "queue_setup_shadow",
            Kernel::Shadow => "shadow",
            Kernel::SplatShadow => "splat_shadow",
            Kernel::Accumulate => "accumulate",
            Kernel::VplGather => "vpl_gather",
            Kernel::VplNextChunk => "vpl_next_chunk",
            Kernel::FoldSplats => "fold_splats",
            Kernel::GridCount | Kernel::GridScatter => "grid_insert",
            Kernel::GridScan => "grid_scan",
            Kernel::Merge | Kernel::MergeGathered => "merge",
        }
    }

    /// The stage's name in profiles (`RenderStats::stage_seconds`).
    pub(crate) fn label(self) -> &'static str {
        match self {
            Kernel::CameraShadeConnect => "bpt_shade",
            Kernel::CameraShade | Kernel::CameraShadeGather => "camera_shade",
            Kernel::GridCount => "grid_count",
            Kernel::GridScatter => "grid_scatter",
            k => k.source(),
        }
    }

    /// Whether the kernel draws random numbers (shaders/shared/rng.wgsl), so that it takes
    /// the sampler as its pipeline constant `SOBOL`.
    pub(crate) fn draws_random_numbers(self) -> bool {
        matches!(
            self,
            Kernel::CameraGenerate
                | Kernel::LightGenerate
                | Kernel::LightShade
                | Kernel::CameraShadeConnect
                | Kernel::CameraShade
                | Kernel::CameraShadeGather
        )
    }

    /// Whether the kernel writes AOVs (`aov_add`), so that it takes the film's AOVs as its
    /// pipeline constant `AOVS`.
    pub(crate) fn writes_aovs(self) -> bool {
        matches!(
            self,
            Kernel::CameraShadeConnect | Kernel::CameraShade | Kernel::CameraShadeGather
        )
    }

    /// Whether the kernel writes per-technique images or their shadow-ray fields
    /// (`technique_add`, `technique_tag`), so that it takes the film's per-technique images
    /// as its pipeline constant `TECHNIQUE_IMAGES`.
    pub(crate) fn writes_technique_images(self) -> bool {
        matches!(
            self,
            Kernel::CameraShadeConnect
                | Kernel::CameraShade
                | Kernel::CameraShadeGather
                | Kernel::LightShade
                | Kernel::SplatShadow
        )
    }

    /// Whether the kernel writes indirect dispatch arguments (it binds group 2).
    pub(crate) fn sets_up_queue(self) -> bool {
        matches!(self, Kernel::QueueSetupExtend | Kernel::QueueSetupShadow)
    }

    /// The pipeline constants that make this variant (besides the scene's features).
    pub(crate) fn role_constants(self) -> &'static [(&'static str, f64)] {
        match self {
            Kernel::CameraShadeConnect => &[
                ("CONNECTIONS", 1.0),
                ("SHADOW_TO_PATH", 0.0),
                ("GATHER", 0.0),
            ],
            // Path tracing's alone (pt.rs).
            Kernel::CameraShade => &[
                ("CONNECTIONS", 0.0),
                ("SHADOW_TO_PATH", 1.0),
                ("GATHER", 0.0),
                ("CAMERA_SIDE_ONLY", 1.0),
            ],
            Kernel::CameraShadeGather => &[
                ("CONNECTIONS", 0.0),
                ("SHADOW_TO_PATH", 1.0),
                ("GATHER", 1.0),
            ],
            Kernel::GridCount => &[("SCATTER", 0.0)],
            Kernel::GridScatter => &[("SCATTER", 1.0)],
            Kernel::Merge => &[("GATHERED", 0.0)],
            Kernel::MergeGathered => &[("GATHERED", 1.0)],
            _ => &[],
        }
    }
}

/// Technique flags of `Frame.techniques` (`TECHNIQUE_*` in the generated WGSL constants).
pub(crate) mod technique {
    /// s = 0: a camera subpath hits an emitter.
    pub const EMISSION: u32 = 1;
    /// s = 1: light sampling from a camera vertex.
    pub const NEE: u32 = 2;
    /// t = 1: a light vertex connected to the camera (splatted).
    pub const CAMERA: u32 = 4;
    /// s ≥ 2, t ≥ 2: a light vertex connected to a camera vertex.
    pub const CONNECT: u32 = 8;
    /// Every technique alone (weight 1), no MIS.
    pub const NO_MIS: u32 = 16;
    /// The balance heuristic instead of the power heuristic.
    pub const BALANCE: u32 = 32;
    /// s = 1, t = 1: a point on an area light connected to the camera.
    pub const LIGHT_CAMERA: u32 = 128;
    /// t = 1 only at light vertices reached through a delta bounce (vpl's caustics).
    pub const CAMERA_AFTER_DELTA: u32 = 256;
    /// Vertex merging: camera vertices merge with the light vertices within the merge radius
    /// (its terms enter every technique's MIS weight).
    pub const MERGE: u32 = 512;
}

/// Where light subpaths store their vertices (`Frame.light_store`, `LIGHT_STORE_*`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum LightStore {
    /// Nothing is stored.
    None = 0,
    /// In the slot of their light subpath, for its own camera subpath.
    PerPath = 1,
    /// In their slots, counted: a light vertex cache drawn from by every camera vertex.
    Cache = 2,
    /// Appended to one shared set (the pass's virtual point lights).
    Shared = 3,
}

/// One step of a phase.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Step {
    /// Zeroes counter `index` (`COUNT_*`).
    ClearCounter(u64),
    /// One dispatch of the kernel, one invocation per path slot of the sub-pass.
    OverPaths(Kernel),
    /// `max_depth` bounces, each: queue setup, extension rays, `shade` over the hits, and
    /// unless `shadow` is `None` the shadow-queue setup and `shadow` over the shadow rays
    /// (the extension queues ping-pong between the halves of one binding).
    Bounces {
        /// The shading kernel.
        shade: Kernel,
        /// The shadow-ray kernel, if the shading kernel queues shadow rays.
        shadow: Option<Kernel>,
        /// A kernel over the same queued hits before `shade` (vertex merging), if any.
        merge: Option<Kernel>,
    },
    /// Empties vertex merging's grid (its bucket words).
    ClearGrid,
    /// One workgroup of the kernel (the grid's prefix sum).
    Once(Kernel),
    /// The virtual point light gather, over path slots, in chunks of `VPL_CHUNK` lights:
    /// [`Kernel::VplGather`] alternating with [`Kernel::VplNextChunk`].
    GatherChunks,
}

/// An ordered list of stages run once per submission over a batch of path slots.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Phase {
    /// `Frame.techniques` while it runs.
    pub techniques: u32,
    /// The stages.
    pub steps: Vec<Step>,
}

impl Phase {
    /// The kernels the phase dispatches.
    pub(crate) fn kernels(&self) -> Vec<Kernel> {
        let mut out = Vec::new();
        for s in &self.steps {
            match *s {
                Step::ClearCounter(_) | Step::ClearGrid => {}
                Step::OverPaths(k) | Step::Once(k) => out.push(k),
                Step::Bounces {
                    shade,
                    shadow,
                    merge,
                } => {
                    out.extend([Kernel::QueueSetupExtend, Kernel::Extend]);
                    out.extend(merge);
                    out.push(shade);
                    if let Some(shadow) = shadow {
                        out.extend([Kernel::QueueSetupShadow, shadow]);
                    }
                }
                Step::GatherChunks => out.extend([Kernel::VplGather, Kernel::VplNextChunk]),
            }
        }
        out
    }

    /// Stages (compute passes) of one submission at `max_depth`.
    pub(crate) fn stages(&self, max_depth: u32) -> u32 {
        self.steps
            .iter()
            .map(|s| match s {
                Step::ClearCounter(_) | Step::ClearGrid => 0,
                Step::OverPaths(_) | Step::Once(_) => 1,
                Step::Bounces { shadow, merge, .. } => {
                    max_depth
                        * (3 + if shadow.is_some() { 2 } else { 0 } + u32::from(merge.is_some()))
                }
                Step::GatherChunks => 1,
            })
            .sum()
    }
}

/// A method's plan for one render.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Plan {
    /// Once per pass, before the image's sub-passes: `vpl.count` light subpaths, in batches
    /// of the path slots, storing their vertices in one shared set (virtual point lights).
    pub per_pass: Option<Phase>,
    /// Once per sub-pass (a batch of the image's pixels, one path each).
    pub sub_pass: Phase,
    /// Once per pass, after its sub-passes, over all pixels at once (the splats folded into
    /// the sums: [`Plan::with_splats`]).
    pub pass_end: Option<Phase>,
    /// Where light subpaths store their vertices.
    pub light_store: LightStore,
    /// Shadow rays a path may queue per bounce.
    pub shadow_rays_per_bounce: u64,
    /// Whether any stage splats at pixels (the film's splat buffer).
    pub splats: bool,
    /// Whether the film keeps what clamping removed (clamped virtual point lights).
    pub clamp_loss: bool,
    /// Whether camera vertices merge with light vertices (the merge grid and the light
    /// vertices' dVM are allocated).
    pub merges: bool,
    /// The light paths the method's techniques cannot sample (they are missing from its
    /// image), in Heckbert's notation: L light, E camera, S a delta (specular) vertex, D a
    /// non-delta one; L_δ a point, spot or directional light.
    pub cannot_sample: &'static str,
}

impl Plan {
    /// The plan with its splats folded into the film's sums at the end of every pass
    /// ([`Kernel::FoldSplats`]) if `splats`: what every method that splats runs.
    pub(crate) fn with_splats(mut self, splats: bool) -> Self {
        self.splats = splats;
        self.pass_end = splats.then(|| Phase {
            techniques: 0,
            steps: vec![Step::OverPaths(Kernel::FoldSplats)],
        });
        self
    }

    /// Every kernel the plan dispatches, each once.
    pub(crate) fn kernels(&self) -> Vec<Kernel> {
        let mut all = self
            .per_pass
            .iter()
            .flat_map(Phase::kernels)
            .collect::<Vec<_>>();
        all.extend(self.sub_pass.kernels());
        all.extend(self.pass_end.iter().flat_map(Phase::kernels));
        let mut out = Vec::new();
        for k in all {
            if !out.contains(&k) {
                out.push(k);
            }
        }
        out
    }

    /// Light vertices stored per path slot (per-path and cache stores), or in all (shared).
    pub(crate) fn light_vertex_bytes(&self, max_depth: u32, paths: u32, shared_paths: u32) -> u64 {
        let v = std::mem::size_of::<GpuLightVertex>() as u64 * u64::from(max_depth);
        match self.light_store {
            LightStore::None => 0,
            LightStore::PerPath | LightStore::Cache => v * u64::from(paths),
            LightStore::Shared => v * u64::from(shared_paths),
        }
    }

    /// Light vertices a path slot may store (what bounds the paths in flight).
    pub(crate) fn light_vertices_per_slot(&self, max_depth: u32) -> u64 {
        match self.light_store {
            LightStore::PerPath | LightStore::Cache => u64::from(max_depth),
            LightStore::None | LightStore::Shared => 0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::{KERNELS, Kernel, PIPELINE_OPTIONS, technique};
    use crate::integrators::{Method, RenderConfig, wavefront::plan_of};

    /// The WGSL text of kernel `k`'s file (without its imports).
    fn kernel_source(k: Kernel) -> String {
        std::fs::read_to_string(format!(
            "{}/shaders/kernels/{}.wgsl",
            env!("CARGO_MANIFEST_DIR"),
            k.source()
        ))
        .unwrap()
    }

    /// The kernels that take each render option as a pipeline constant are those whose source
    /// uses it: the sampler (`SOBOL`) where a path's random numbers are drawn (`path_rng`,
    /// shaders/shared/path.wgsl), the film's AOVs (`AOVS`) and per-technique images
    /// (`TECHNIQUE_IMAGES`) where they are written. A kernel left out would draw independent
    /// numbers in a sobol render or keep the film's code behind a run-time test; one wrongly in
    /// would be compiled once more per option for nothing (renders with AOVs and with
    /// per-technique images: `tests/render.rs`, `tests/bidirectional.rs`).
    #[test]
    fn the_kernels_that_take_each_option_are_those_whose_source_uses_it() {
        // The text that uses each option's constant.
        let uses = |name: &str| -> &[&str] {
            match name {
                "SOBOL" => &["path_rng"],
                "AOVS" => &["aov_add("],
                "TECHNIQUE_IMAGES" => &["technique_add(", "technique_tag("],
                other => panic!("no source text given for option {other}"),
            }
        };
        for k in KERNELS {
            let source = kernel_source(k);
            for (name, takes) in PIPELINE_OPTIONS {
                assert_eq!(
                    takes(k),
                    uses(name).iter().any(|u| source.contains(u)),
                    "{name}: {k:?} ({}.wgsl)",
                    k.source()
                );
            }
        }
    }

    /// A kernel compiled with `CAMERA_SIDE_ONLY` weighs its techniques against the camera-side
    /// ones alone and computes none of the light-side techniques' reverse pdfs, whatever
    /// `Frame.techniques` says: every phase of every method's plan that runs one (pt's, with
    /// the power or the balance heuristic) has neither light-side technique on.
    #[test]
    fn camera_side_only_kernels_run_only_where_no_light_side_technique_is_on() {
        let camera_side_only = |k: &Kernel| {
            k.role_constants()
                .iter()
                .any(|&(name, v)| name == "CAMERA_SIDE_ONLY" && v != 0.0)
        };
        let mut phases = 0;
        for method in Method::ALL {
            for balance_heuristic in [false, true] {
                let config = RenderConfig {
                    method,
                    balance_heuristic,
                    ..Default::default()
                };
                let plan = plan_of(&config);
                let all = plan.per_pass.iter().chain([&plan.sub_pass]);
                for phase in all.chain(plan.pass_end.iter()) {
                    if phase.kernels().iter().any(camera_side_only) {
                        phases += 1;
                        let light_side = technique::CAMERA | technique::CONNECT;
                        assert_eq!(phase.techniques & light_side, 0, "{method}");
                    }
                }
            }
        }
        assert_eq!(phases, 2, "pt's sub-pass, with either heuristic");
    }
}
