// Film accumulation: adds each path's radiance to its pixel's sums (one path per pixel per
// sub-pass, so no atomics), as exact fixed point (film.wgsl). Samples with a NaN or Inf
// component (tested on the bit pattern), a negative one, or one that would overflow the
// pixel's sums are discarded — counted, and added as zero so the estimator stays a mean over
// all samples.
// Dispatch: one invocation per path slot (frame.path_count), 2D grid of 64-wide workgroups.
// Reads: frame, paths. Writes: film_sum, film_sq, counters (COUNT_NAN).
#import path
#import film
#import math

@compute @workgroup_size(WORKGROUP)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>) {
    let i = grid_index(gid, groups);
    if i >= frame.path_count {
        return;
    }
    let st = paths[i];
    var v = st.radiance.xyz;
    var keep = !is_non_finite3(v) && min(v.x, min(v.y, v.z)) >= 0.0 && max(v.x, max(v.y, v.z)) <= FIXED_MAX;
    let s0 = st.pixel * FILM_SUM_WORDS;
    let q0 = st.pixel * FILM_SQ_WORDS;
    var sums: array<vec4<u32>, 3>;
    var squares: array<vec4<u32>, 3>;
    for (var c = 0u; c < 3u; c++) {
        let s = s0 + 4u * c;
        let q = q0 + 4u * c;
        let vc = select(0.0, v[c], keep);
        let a = fixed_add(vec4<u32>(film_sum[s], film_sum[s + 1u], film_sum[s + 2u], film_sum[s + 3u]), fixed_from(vc));
        let b = fixed_add(vec4<u32>(film_sq[q], film_sq[q + 1u], film_sq[q + 2u], film_sq[q + 3u]), fixed_from(min(vc * vc, FIXED_MAX)));
        keep = keep && !a.overflow && !b.overflow && vc * vc <= FIXED_MAX;
        sums[c] = a.v;
        squares[c] = b.v;
    }
    if !keep {
        // Counted once; the sums stay as they were.
        atomicAdd(&counters[COUNT_NAN], 1u);
    } else {
        for (var c = 0u; c < 3u; c++) {
            for (var k = 0u; k < 4u; k++) {
                film_sum[s0 + 4u * c + k] = sums[c][k];
                film_sq[q0 + 4u * c + k] = squares[c][k];
            }
        }
    }
    film_sum[s0 + 12u] += 1u;
}
