// Extension stage: the closest hit of every queued path's ray.
// Dispatch: indirect, one invocation per entry of queue_cur (counters[COUNT_CUR]).
// Reads: scene, queue_cur, path_rays. Writes: path_hits, counters (COUNT_CUT_SHORT).
#import path
#import intersect
#import cut_short

@compute @workgroup_size(WORKGROUP)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>) {
    let q = queue_entry(gid, groups, COUNT_CUR);
    if q == NO_ENTRY {
        return;
    }
    let p = queue_cur[q];
    path_hits[p] = trace_closest(path_rays[p]);
    report_cut_short();
}
