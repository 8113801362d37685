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
    let screened = !is_non_finite3(sp) && min(sp.x, min(sp.y, sp.z)) >= 0.0 && max(sp.x, max(sp.y, sp.z)) <= FIXED_MAX;
    let t = cam.xyz + sp;
    if !(screened && film_add(i, sp, t * t, true)) {
        atomicAdd(&counters[COUNT_NAN], 1u);
    }
    if cam.w == 0.0 {
        film_count(i);
    }
}
