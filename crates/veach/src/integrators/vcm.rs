//! Vertex connection and merging (Georgiev et al. 2012): bidirectional path tracing's every
//! (s, t) — one light subpath per camera subpath, every light vertex stored, connections and
//! splats to the camera — plus vertex merging: the sub-pass's light vertices go into a hash
//! grid built on the GPU, and every non-delta camera vertex merges with those within the
//! pass's radius (a photon-mapping density estimate). One MIS over all, through SmallVCM's
//! dVCM, dVC and dVM, with η = π r² N (N: the light subpaths of the sub-pass). The radius
//! shrinks as r_i = r_0 · i^((α−1)/2) over passes, so the bias vanishes as the render goes
//! on ([`super::MergeOptions`]).
//!
//! ```text
//! per sub-pass:  light_generate
//!                max_depth × (queue_setup_extend, extend, light_shade, queue_setup_shadow, splat_shadow)
//!                [clear the grid]; grid_count; grid_scan; grid_scatter
//!                camera_generate
//!                max_depth × (queue_setup_extend, extend, merge, bpt_shade, queue_setup_shadow, splat_shadow)
//!                accumulate
//! per pass end:  fold_splats
//! ```

use super::RenderConfig;
use super::plan::{Kernel, LightStore, Phase, Plan, Step, technique};
use super::wavefront::COUNT_NEXT;

/// The light vertices' grid, built after the light subpaths of a sub-pass.
pub(crate) fn grid_steps() -> [Step; 4] {
    [
        Step::ClearGrid,
        Step::OverPaths(Kernel::GridCount),
        Step::Once(Kernel::GridScan),
        Step::OverPaths(Kernel::GridScatter),
    ]
}

/// The plan of [`super::Method::Vcm`].
pub(crate) fn plan(config: &RenderConfig) -> Plan {
    let balance = if config.balance_heuristic {
        technique::BALANCE
    } else {
        0
    };
    let mut steps = vec![
        Step::ClearCounter(COUNT_NEXT),
        Step::OverPaths(Kernel::LightGenerate),
        Step::Bounces {
            shade: Kernel::LightShade,
            shadow: Some(Kernel::SplatShadow),
            merge: None,
        },
    ];
    steps.extend(grid_steps());
    steps.extend([
        Step::OverPaths(Kernel::CameraGenerate),
        Step::Bounces {
            shade: Kernel::CameraShadeConnect,
            shadow: Some(Kernel::SplatShadow),
            merge: Some(Kernel::Merge),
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
                | technique::MERGE
                | balance,
            steps,
        },
        light_store: LightStore::PerPath,
        // Light sampling and one connection per stored light vertex.
        shadow_rays_per_bounce: u64::from(config.max_depth) + 1,
        splats: true,
        pass_end: None,
        clamp_loss: false,
        merges: true,
        // Merging samples every path with a non-delta vertex between light and camera.
        cannot_sample: "L_δ S* E: a point, spot or directional light seen through delta vertices alone (a set of measure zero, which no method samples)",
    }
}
