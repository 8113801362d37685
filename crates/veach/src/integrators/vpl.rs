//! Virtual point lights (instant radiosity): per pass, `vpl.count` light subpaths store all
//! their non-delta vertices in one shared set, the pass's lights; then every camera path,
//! with emission seen directly or through delta bounces (s = 0) and light sampling (s = 1),
//! stops at its first non-delta vertex (at a layered material, where the sampled lobe is
//! non-delta) and connects to every virtual point light (t = 2), no MIS, the connection
//! term optionally clamped with the removed energy kept in the film. With `vpl.caustics`, the
//! light subpaths' vertices reached through a delta bounce also connect to the camera (t = 1,
//! splatted): the caustics seen directly, L S+ D E, which nothing else here samples.
//!
//! ```text
//! per pass:      light_generate
//!                max_depth × (queue_setup_extend, extend, light_shade
//!                             [, queue_setup_shadow, splat_shadow: the caustics])
//!                (the vertices appended to the shared set)
//! per sub-pass:  camera_generate
//!                max_depth × (queue_setup_extend, extend, camera_shade, queue_setup_shadow, shadow)
//!                chunks × (vpl_gather, vpl_next_chunk)
//!                accumulate
//! per pass end:  fold_splats (with splats: vpl's only with its caustics)
//! ```

use super::RenderConfig;
use super::plan::{Kernel, LightStore, Phase, Plan, Step, technique};
use super::wavefront::{COUNT_GATHER, COUNT_NEXT};

/// The plan of [`super::Method::Vpl`].
pub(crate) fn plan(config: &RenderConfig) -> Plan {
    let caustics = config.vpl.caustics;
    Plan {
        per_pass: Some(Phase {
            techniques: technique::NO_MIS
                | if caustics {
                    technique::CAMERA_AFTER_DELTA
                } else {
                    0
                },
            steps: vec![
                Step::ClearCounter(COUNT_NEXT),
                Step::OverPaths(Kernel::LightGenerate),
                Step::Bounces {
                    shade: Kernel::LightShade,
                    shadow: caustics.then_some(Kernel::SplatShadow),
                    merge: None,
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
                    merge: None,
                },
                Step::ClearCounter(COUNT_GATHER),
                Step::GatherChunks,
                Step::OverPaths(Kernel::Accumulate),
            ],
        },
        light_store: LightStore::Shared,
        shadow_rays_per_bounce: 1,
        splats: caustics,
        pass_end: None,
        clamp_loss: config.vpl.clamp.is_some(),
        merges: false,
        cannot_sample: if caustics {
            "… S D S+ E: a caustic seen in a mirror or through glass (the camera path stops at its first non-delta vertex, which no VPL reaches through a delta bounce)"
        } else {
            "… S D S* E: every caustic (light reaching the first non-delta vertex the camera sees through a delta bounce)"
        },
    }
}
