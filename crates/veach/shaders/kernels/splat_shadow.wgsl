// Shadow stage of the bidirectional methods: every queued shadow ray that nothing blocks adds
// its contribution to the splat film at its pixel (several per path and bounce, and light
// tracing's anywhere on the image, hence atomics).
// Dispatch: indirect, one invocation per entry of shadow_queue (counters[COUNT_SHADOW]).
// Contributions with a NaN/Inf component are discarded (counted in counters[COUNT_NAN]).
// Reads: scene, frame, shadow_queue (contribution.w = pixel, u32 bits; extra with
// per-technique images).
// Writes: film_splat, film_techniques (per-technique images, when on), counters (COUNT_NAN,
// COUNT_CUT_SHORT).
#import path
#import intersect
#import cut_short
#import splat
#import bpt
#import math

@compute @workgroup_size(WORKGROUP)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>) {
    let q = queue_entry(gid, groups, COUNT_SHADOW);
    if q == NO_ENTRY {
        return;
    }
    // Field by field: the technique fields (`extra`) are read only where they are used.
    let s = ShadowRay(shadow_queue[q].ray, shadow_queue[q].contribution, vec4<f32>(0.0));
    let c = s.contribution.xyz;
    if is_non_finite3(c) {
        // Screened by bit pattern and counted; never splatted.
        atomicAdd(&counters[COUNT_NAN], 1u);
        return;
    }
    if !trace_any(s.ray) {
        let pixel = bitcast<u32>(s.contribution.w);
        splat_add(pixel, s.contribution.xyz);
        if technique_images_on() {
            let extra = shadow_queue[q].extra;
            technique_add(bitcast<u32>(extra.y), pixel, s.contribution.xyz, extra.x);
        }
    }
    report_cut_short();
}
