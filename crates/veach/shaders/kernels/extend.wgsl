// Extension stage: the closest hit of every queued path's ray.
// Dispatch: indirect, one invocation per entry of the current queue (counters[COUNT_CUR]).
// Reads: scene, frame (queue_parity), queues (the current one). Writes: paths (the hit of
// the slot's ray), counters (COUNT_CUT_SHORT).
#import path
#import intersect
#import cut_short

@compute @workgroup_size(WORKGROUP)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>) {
    let q = queue_entry(gid, groups, COUNT_CUR);
    if q == NO_ENTRY {
        return;
    }
    let p = queue_cur_at(q);
    paths[p].hit = trace_closest(paths[p].ray);
    report_cut_short();
}
