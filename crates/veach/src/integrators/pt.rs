//! Path tracing: camera subpaths with emission where they hit a light (s = 0) and light
//! sampling at every non-delta vertex (s = 1), combined by MIS.
//!
//! ```text
//! per sub-pass:  camera_generate
//!                max_depth × (queue_setup_extend, extend, camera_shade, queue_setup_shadow, shadow)
//!                accumulate
//! ```
//! No light subpaths: no light vertex store, no splat film, no light kernels.

use super::RenderConfig;
use super::plan::{Kernel, LightStore, Phase, Plan, Step, technique};

/// The plan of [`super::Method::Pt`].
pub(crate) fn plan(config: &RenderConfig) -> Plan {
    let balance = if config.balance_heuristic {
        technique::BALANCE
    } else {
        0
    };
    Plan {
        per_pass: None,
        sub_pass: Phase {
            techniques: technique::EMISSION | technique::NEE | balance,
            steps: vec![
                Step::OverPaths(Kernel::CameraGenerate),
                Step::Bounces {
                    shade: Kernel::CameraShade,
                    shadow: Some(Kernel::Shadow),
                    merge: None,
                },
                Step::OverPaths(Kernel::Accumulate),
            ],
        },
        light_store: LightStore::None,
        shadow_rays_per_bounce: 1,
        splats: false,
        pass_end: None,
        clamp_loss: false,
        merges: false,
        // Neither s = 0 (a delta light is never hit) nor s = 1 (light sampling needs a
        // non-delta vertex) reaches a delta light behind a mirror or glass: point-light caustics.
        cannot_sample: "L_δ S …: paths from a point, spot or directional light whose first bounce is specular (their caustics)",
    }
}
