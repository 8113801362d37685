//! Progressive photon mapping (Hachisuka et al. 2008, in the form of Knaus and Zwicker 2011:
//! a radius shrinking over passes): vertex merging alone, on the same kernels as
//! [`super::vcm`]. Per sub-pass, light subpaths store every non-delta vertex (the photons)
//! into the GPU-built grid; each camera path, with emission seen directly or through delta
//! bounces (s = 0), stops at its first non-delta vertex (split by the sampled lobe at a
//! layered material, as vpl's gather) and merges there with every light vertex within the
//! pass's radius. No MIS: each path is sampled by one technique.
//!
//! ```text
//! per sub-pass:  light_generate
//!                max_depth × (queue_setup_extend, extend, light_shade)
//!                [clear the grid]; grid_count; grid_scan; grid_scatter
//!                camera_generate
//!                max_depth × (queue_setup_extend, extend, camera_shade (gather variant))
//!                merge (over the stopped paths)
//!                accumulate
//! ```

use super::RenderConfig;
use super::plan::{Kernel, LightStore, Phase, Plan, Step, technique};
use super::wavefront::COUNT_NEXT;

/// The plan of [`super::Method::Ppm`].
pub(crate) fn plan(_config: &RenderConfig) -> Plan {
    let mut steps = vec![
        Step::ClearCounter(COUNT_NEXT),
        Step::OverPaths(Kernel::LightGenerate),
        Step::Bounces {
            shade: Kernel::LightShade,
            shadow: None,
            merge: None,
        },
    ];
    steps.extend(super::vcm::grid_steps());
    steps.extend([
        Step::OverPaths(Kernel::CameraGenerate),
        Step::Bounces {
            shade: Kernel::CameraShadeGather,
            shadow: None,
            merge: None,
        },
        Step::OverPaths(Kernel::MergeGathered),
        Step::OverPaths(Kernel::Accumulate),
    ]);
    Plan {
        per_pass: None,
        sub_pass: Phase {
            techniques: technique::EMISSION | technique::MERGE | technique::NO_MIS,
            steps,
        },
        light_store: LightStore::PerPath,
        shadow_rays_per_bounce: 1,
        splats: false,
        pass_end: None,
        clamp_loss: false,
        merges: true,
        cannot_sample: "L_δ S* E: a point, spot or directional light seen through delta vertices alone (a set of measure zero, which no method samples)",
    }
}
