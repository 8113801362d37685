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
    let st = paths[i];
    let v = st.radiance.xyz;
    var keep = !is_non_finite3(v) && min(v.x, min(v.y, v.z)) >= 0.0 && max(v.x, max(v.y, v.z)) <= FIXED_MAX;
    let c = select(vec3<f32>(0.0), v, keep);
    let c2 = min(c * c, vec3<f32>(FIXED_MAX));
    let s0 = st.pixel * (FILM_SUM_WORDS / 4u);
    let q0 = st.pixel * (FILM_SQ_WORDS / 4u);
    let r = fixed_add(film_sum[s0], fixed_from(c.x));
    let g = fixed_add(film_sum[s0 + 1u], fixed_from(c.y));
    let b = fixed_add(film_sum[s0 + 2u], fixed_from(c.z));
    let r2 = fixed_add(film_sq[q0], fixed_from(c2.x));
    let g2 = fixed_add(film_sq[q0 + 1u], fixed_from(c2.y));
    let b2 = fixed_add(film_sq[q0 + 2u], fixed_from(c2.z));
    keep = keep && !(r.overflow || g.overflow || b.overflow || r2.overflow || g2.overflow || b2.overflow)
        && max(c.x * c.x, max(c.y * c.y, c.z * c.z)) <= FIXED_MAX;
    if keep {
        film_sum[s0] = r.v;
        film_sum[s0 + 1u] = g.v;
        film_sum[s0 + 2u] = b.v;
        if frame.fold != 0u {
            // The square waits for the pass's splats (fold_splats.wgsl).
            film_pass[st.pixel] = vec4<f32>(c, 1.0);
        } else {
            film_sq[q0] = r2.v;
            film_sq[q0 + 1u] = g2.v;
            film_sq[q0 + 2u] = b2.v;
        }
    } else {
        // Counted once; the sums stay as they were.
        atomicAdd(&counters[COUNT_NAN], 1u);
        if frame.fold != 0u {
            film_pass[st.pixel] = vec4<f32>(0.0, 0.0, 0.0, 1.0);
        }
    }
    film_sum[s0 + 3u] = vec4<u32>(film_sum[s0 + 3u].x + 1u, 0u, 0u, 0u);
}
