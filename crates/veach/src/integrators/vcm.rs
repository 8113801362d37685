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

use super::plan::{Kernel, Plan, Step, technique};
use super::{LightVertices, RenderConfig};

/// The light vertices' grid, built after the light subpaths of a sub-pass.
pub(crate) fn grid_steps() -> [Step; 4] {
    [
        Step::ClearGrid,
        Step::OverPaths(Kernel::GridCount),
        Step::Once(Kernel::GridScan),
        Step::OverPaths(Kernel::GridScatter),
    ]
}

/// The plan of [`super::Method::Vcm`]: bpt's with per-path light vertices, the grid built
/// after the light subpaths, and a merge stage before every camera bounce's shading.
pub(crate) fn plan(config: &RenderConfig) -> Plan {
    let mut plan = super::bpt::plan(&RenderConfig {
        light_vertices: LightVertices::PerPath,
        ..config.clone()
    });
    let steps = &mut plan.sub_pass.steps;
    for step in steps.iter_mut() {
        if let Step::Bounces {
            shade: Kernel::CameraShadeConnect,
            merge,
            ..
        } = step
        {
            *merge = Some(Kernel::Merge);
        }
    }
    let after_light = steps
        .iter()
        .position(|s| *s == Step::OverPaths(Kernel::CameraGenerate))
        .unwrap_or(steps.len());
    steps.splice(after_light..after_light, grid_steps());
    plan.sub_pass.techniques |= technique::MERGE;
    plan.merges = true;
    // Merging samples every path with a non-delta vertex between light and camera.
    plan.cannot_sample = "L_δ S* E: a point, spot or directional light seen through delta vertices alone (a set of measure zero, which no method samples)";
    plan
}

#[cfg(test)]
mod tests {
    use super::super::plan::{Kernel, LightStore, Step};
    use super::super::wavefront::COUNT_NEXT;

    /// vcm's plan is the one its header shows.
    #[test]
    fn the_plan_is_bpt_with_the_grid_and_merges() {
        let plan = super::plan(&Default::default());
        let bounces = |shade, merge| Step::Bounces {
            shade,
            shadow: Some(Kernel::SplatShadow),
            merge,
        };
        assert_eq!(
            plan.sub_pass.steps,
            [
                Step::ClearCounter(COUNT_NEXT),
                Step::OverPaths(Kernel::LightGenerate),
                bounces(Kernel::LightShade, None),
                Step::ClearGrid,
                Step::OverPaths(Kernel::GridCount),
                Step::Once(Kernel::GridScan),
                Step::OverPaths(Kernel::GridScatter),
                Step::OverPaths(Kernel::CameraGenerate),
                bounces(Kernel::CameraShadeConnect, Some(Kernel::Merge)),
                Step::OverPaths(Kernel::Accumulate),
            ]
        );
        assert_eq!(plan.light_store, LightStore::PerPath);
        assert!(plan.merges && plan.splats);
    }
}
