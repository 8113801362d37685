// Film accumulation: adds each path's radiance to its pixel's sums (one path per pixel per
// sub-pass, so no atomics), as exact fixed point (film.wgsl). Samples with a NaN or Inf
// component (tested on the bit pattern), a negative one, or one that would overflow the
// pixel's sums are discarded — counted, and added as zero so the estimator stays a mean over
// all samples.
// Dispatch: one invocation per path slot (frame.path_count), 2D grid of 64-wide workgroups.
// With frame.fold (methods that splat) the sample's square waits for the pass's splats: the
// sample goes to film_pass and fold_splats.wgsl adds the square of the pass's whole estimate.
// Reads: frame, paths. Writes: film_sum, film_sq, film_pass, counters (COUNT_NAN).
#import path
#import film
#import math

@compute @workgroup_size(WORKGROUP)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>) {
    let i = grid_index(gid, groups);
    if i >= frame.path_count {
        return;
    }
    let st = paths[i].state;
    let v = st.radiance.xyz;
    let screened = !is_non_finite3(v) && min(v.x, min(v.y, v.z)) >= 0.0 && max(v.x, max(v.y, v.z)) <= FIXED_MAX;
    let keep = screened && film_add(st.pixel, v, v * v, frame.fold == 0u);
    if !keep {
        // Counted once; the sums stay as they were.
        atomicAdd(&counters[COUNT_NAN], 1u);
    }
    if frame.fold != 0u {
        // The square waits for the pass's splats (fold_splats.wgsl).
        film_pass[st.pixel] = vec4<f32>(select(vec3<f32>(0.0), v, keep), 1.0);
    }
    film_count(st.pixel);
}
