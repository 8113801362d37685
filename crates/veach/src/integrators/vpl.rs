//! Virtual point lights (instant radiosity): per pass, `vpl.count` light subpaths store all
//! their non-delta vertices in one shared set, the pass's lights; then every camera path,
//! with emission seen directly or through delta bounces (s = 0) and light sampling (s = 1),
//! stops at its first non-delta vertex (at a layered material, where the sampled lobe is
//! non-delta) and connects to every virtual point light (t = 2), no MIS, the connection
//! term optionally clamped with the removed energy kept in the film.
//!
//! ```text
//! per pass:      light_generate
//!                max_depth × (queue_setup_extend, extend, light_shade)
//!                (the vertices appended to the shared set; no camera connections, no shadow rays)
//! per sub-pass:  camera_generate
//!                max_depth × (queue_setup_extend, extend, camera_shade, queue_setup_shadow, shadow)
//!                chunks × (vpl_gather, vpl_next_chunk)
//!                accumulate
//! ```

use super::RenderConfig;
use super::plan::{Kernel, LightStore, Phase, Plan, Step, technique};
use super::wavefront::{COUNT_GATHER, COUNT_NEXT};

/// The plan of [`super::Method::Vpl`].
pub(crate) fn plan(config: &RenderConfig) -> Plan {
    Plan {
        per_pass: Some(Phase {
            techniques: technique::NO_MIS,
            steps: vec![
                Step::ClearCounter(COUNT_NEXT),
                Step::OverPaths(Kernel::LightGenerate),
                Step::Bounces {
                    shade: Kernel::LightShade,
                    shadow: None,
                },
            ],
        }),
        sub_pass: Phase {
            techniques: technique::EMISSION | technique::NEE | technique::NO_MIS,
            steps: vec![
                Step::OverPaths(Kernel::CameraGenerate),
                Step::Bounces {
                    shade: Kernel::CameraShadeGather,
                    shadow: Some(Kernel::Shadow),
                },
                Step::ClearCounter(COUNT_GATHER),
                Step::GatherChunks,
                Step::OverPaths(Kernel::Accumulate),
            ],
        },
        light_store: LightStore::Shared,
        shadow_rays_per_bounce: 1,
        splats: false,
        clamp_loss: config.vpl.clamp.is_some(),
    }
}
