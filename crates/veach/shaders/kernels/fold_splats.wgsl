// Pass end of the methods that splat (lt, bpt, vpl with its caustics): adds each pixel's
// splats of this pass to its fixed-point sums (film.wgsl), and the square of the pass's whole
// estimate of the pixel (its camera path's sample, when it had one, plus the splats) to its
// squares, so that the variance covers every technique; a pixel without a camera path this
// pass (light tracing) counts the pass as its sample. Then zeroes the pass's splats and
// sample. Non-finite or overflowing splats are discarded and counted, like samples.
// Dispatch: one invocation per pixel (frame.path_count = the pixels, pixel_offset 0).
// Reads: frame. Writes: film_sum, film_sq, film_splat, film_pass, counters (COUNT_NAN).
#import path
#import film
#import math

// The pass's splats (rgb per pixel): read and cleared here, not added to.
@group(1) @binding(13) var<storage, read_write> film_splat: array<f32>;

@compute @workgroup_size(WORKGROUP)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>) {
    let i = grid_index(gid, groups);
    if i >= frame.path_count {
        return;
    }
    let sp = vec3<f32>(film_splat[3u * i], film_splat[3u * i + 1u], film_splat[3u * i + 2u]);
    let cam = film_pass[i];
    film_splat[3u * i] = 0.0;
    film_splat[3u * i + 1u] = 0.0;
    film_splat[3u * i + 2u] = 0.0;
    film_pass[i] = vec4<f32>(0.0);
    var keep = !is_non_finite3(sp) && min(sp.x, min(sp.y, sp.z)) >= 0.0 && max(sp.x, max(sp.y, sp.z)) <= FIXED_MAX;
    let c = select(vec3<f32>(0.0), sp, keep);
    let t = cam.xyz + c;
    let t2 = min(t * t, vec3<f32>(FIXED_MAX));
    let s0 = i * (FILM_SUM_WORDS / 4u);
    let q0 = i * (FILM_SQ_WORDS / 4u);
    let r = fixed_add(film_sum[s0], fixed_from(c.x));
    let g = fixed_add(film_sum[s0 + 1u], fixed_from(c.y));
    let b = fixed_add(film_sum[s0 + 2u], fixed_from(c.z));
    let r2 = fixed_add(film_sq[q0], fixed_from(t2.x));
    let g2 = fixed_add(film_sq[q0 + 1u], fixed_from(t2.y));
    let b2 = fixed_add(film_sq[q0 + 2u], fixed_from(t2.z));
    keep = keep && !(r.overflow || g.overflow || b.overflow || r2.overflow || g2.overflow || b2.overflow)
        && max(t.x * t.x, max(t.y * t.y, t.z * t.z)) <= FIXED_MAX;
    if keep {
        film_sum[s0] = r.v;
        film_sum[s0 + 1u] = g.v;
        film_sum[s0 + 2u] = b.v;
        film_sq[q0] = r2.v;
        film_sq[q0 + 1u] = g2.v;
        film_sq[q0 + 2u] = b2.v;
    } else {
        atomicAdd(&counters[COUNT_NAN], 1u);
    }
    if cam.w == 0.0 {
        film_sum[s0 + 3u] = vec4<u32>(film_sum[s0 + 3u].x + 1u, 0u, 0u, 0u);
    }
}
