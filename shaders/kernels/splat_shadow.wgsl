// Shadow stage of the bidirectional methods: every queued shadow ray that nothing blocks adds
// its contribution to the splat film at its pixel (several per path and bounce, and light
// tracing's anywhere on the image, hence atomics).
// Dispatch: indirect, one invocation per entry of shadow_queue (counters[COUNT_SHADOW]).
// Reads: scene, shadow_queue (contribution.w = pixel, u32 bits). Writes: film_splat.
#import path
#import intersect
#import splat

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>) {
    let q = grid_index(gid, groups);
    if q >= atomicLoad(&counters[COUNT_SHADOW]) {
        return;
    }
    let s = shadow_queue[q];
    if !trace_any(s.ray) {
        splat_add(bitcast<u32>(s.contribution.w), s.contribution.xyz);
    }
}
