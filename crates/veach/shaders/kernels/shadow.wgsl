// Shadow stage: every queued shadow ray that nothing blocks adds its contribution to its
// path's radiance (a path queues at most one shadow ray per bounce, so no atomics are needed).
// Dispatch: indirect, one invocation per entry of shadow_queue (counters[COUNT_SHADOW]).
// Reads: scene, shadow_queue. Writes: paths (their radiance), counters (COUNT_CUT_SHORT).
#import path
#import intersect
#import cut_short

@compute @workgroup_size(WORKGROUP)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>) {
    let q = queue_entry(gid, groups, COUNT_SHADOW);
    if q == NO_ENTRY {
        return;
    }
    // Field by field: the technique fields (`extra`) are read only where they are used.
    let s = ShadowRay(shadow_queue[q].ray, shadow_queue[q].contribution, vec4<f32>(0.0));
    if !trace_any(s.ray) {
        let p = bitcast<u32>(s.contribution.w);
        let r = paths[p].state.radiance;
        paths[p].state.radiance = vec4<f32>(r.xyz + s.contribution.xyz, r.w);
    }
    report_cut_short();
}
