//! Light tracing: light subpaths, each non-delta vertex connected to the camera (t = 1) and
//! the lights' own points too (s = 1, t = 1), splatted at the pixel they project to; no MIS.
//!
//! ```text
//! per sub-pass:  light_generate
//!                max_depth × (queue_setup_extend, extend, light_shade, queue_setup_shadow, splat_shadow)
//! per pass end:  fold_splats (every method that splats: the pass's splats into the sums)
//! ```
//! No camera subpaths: no camera kernels, nothing accumulated per path.

use super::RenderConfig;
use super::plan::{Kernel, LightStore, Phase, Plan, Step, technique};
use super::wavefront::COUNT_NEXT;

/// The plan of [`super::Method::Lt`].
pub(crate) fn plan(_config: &RenderConfig) -> Plan {
    Plan {
        per_pass: None,
        sub_pass: Phase {
            techniques: technique::CAMERA | technique::LIGHT_CAMERA | technique::NO_MIS,
            steps: vec![
                // Light generation appends with atomics: its queue starts empty.
                Step::ClearCounter(COUNT_NEXT),
                Step::OverPaths(Kernel::LightGenerate),
                Step::Bounces {
                    shade: Kernel::LightShade,
                    shadow: Some(Kernel::SplatShadow),
                    merge: None,
                },
            ],
        },
        light_store: LightStore::None,
        shadow_rays_per_bounce: 1,
        splats: true,
        pass_end: None,
        clamp_loss: false,
        merges: false,
        // t = 1 connects a non-delta vertex to the pinhole, and nothing else reaches it.
        cannot_sample: "… S E: paths seen by the camera in a mirror or through glass; the environment seen by the camera",
    }
}
