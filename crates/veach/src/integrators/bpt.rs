//! Bidirectional path tracing: per sub-pass, one light subpath per camera subpath, every
//! light vertex stored; then the camera subpaths, each vertex evaluating emission (s = 0),
//! light sampling (s = 1) and connections to stored light vertices (s ≥ 2), while the light
//! vertices connect to the camera (t = 1): every (s, t), combined by MIS through the recursive
//! dVCM/dVC quantities. Shadow rays splat at the pixel (a path queues several per bounce).
//!
//! ```text
//! per sub-pass:  [clear the light vertex count]  (light vertex cache)
//!                light_generate
//!                max_depth × (queue_setup_extend, extend, light_shade, queue_setup_shadow, splat_shadow)
//!                camera_generate
//!                max_depth × (queue_setup_extend, extend, bpt_shade, queue_setup_shadow, splat_shadow)
//!                accumulate
//! per pass end:  fold_splats
//! ```

use super::plan::{Kernel, LightStore, Phase, Plan, Step, technique};
use super::wavefront::{COUNT_NEXT, COUNT_VPLS};
use super::{LightVertices, RenderConfig};

/// The plan of [`super::Method::Bpt`].
pub(crate) fn plan(config: &RenderConfig) -> Plan {
    let balance = if config.balance_heuristic {
        technique::BALANCE
    } else {
        0
    };
    let cache = config.light_vertices == LightVertices::Cache;
    let mut steps = vec![Step::ClearCounter(COUNT_NEXT)];
    if cache {
        // This sub-pass's light vertex cache starts empty.
        steps.push(Step::ClearCounter(COUNT_VPLS));
    }
    steps.extend([
        Step::OverPaths(Kernel::LightGenerate),
        Step::Bounces {
            shade: Kernel::LightShade,
            shadow: Some(Kernel::SplatShadow),
            merge: None,
        },
        Step::OverPaths(Kernel::CameraGenerate),
        Step::Bounces {
            shade: Kernel::CameraShadeConnect,
            shadow: Some(Kernel::SplatShadow),
            merge: None,
        },
        Step::OverPaths(Kernel::Accumulate),
    ]);
    Plan {
        per_pass: None,
        sub_pass: Phase {
            techniques: technique::EMISSION
                | technique::NEE
                | technique::CAMERA
                | technique::CONNECT
                | balance,
            steps,
        },
        light_store: if cache {
            LightStore::Cache
        } else {
            LightStore::PerPath
        },
        // Light sampling and one connection per stored light vertex.
        shadow_rays_per_bounce: u64::from(config.max_depth) + 1,
        splats: true,
        pass_end: None,
        clamp_loss: false,
        merges: false,
        // Every technique needs an edge between two non-delta vertices, or an area light hit.
        cannot_sample: "L_δ S … S E with no two adjacent non-delta vertices: a point light's caustic seen in a mirror or through glass",
    }
}
