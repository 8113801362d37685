// Film accumulation: adds each path's radiance to its pixel's sums (one path per pixel per
// sub-pass, so no atomics). Samples with a NaN or Inf component (tested on the bit pattern)
// are discarded — counted, and added as zero so the estimator stays a mean over all samples.
// Dispatch: one invocation per path slot (frame.path_count), 2D grid of 64-wide workgroups.
// Reads: frame, paths. Writes: film_sum, film_sq, counters (COUNT_NAN).
#import path
#import math

@compute @workgroup_size(WORKGROUP)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>) {
    let i = grid_index(gid, groups);
    if i >= frame.path_count {
        return;
    }
    let st = paths[i];
    var v = st.radiance.xyz;
    if is_non_finite3(v) {
        atomicAdd(&counters[COUNT_NAN], 1u);
        v = vec3<f32>(0.0);
    }
    let pixel = st.pixel;
    // A finite sample that would overflow the pixel's sums is discarded the same way.
    let sum = film_sum[pixel].xyz + v;
    let sq = film_sq[pixel].xyz + v * v;
    if is_non_finite(sum.x + sum.y + sum.z) || is_non_finite(sq.x + sq.y + sq.z) {
        atomicAdd(&counters[COUNT_NAN], 1u);
        v = vec3<f32>(0.0);
    }
    film_sum[pixel] += vec4<f32>(v, 1.0);
    film_sq[pixel] += vec4<f32>(v * v, 0.0);
}
