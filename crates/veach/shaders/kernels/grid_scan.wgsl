// Vertex merging's grid, second dispatch (grid.wgsl): the buckets' counts become their first
// entries, by an exclusive prefix sum in one workgroup.
// Dispatch: one workgroup of GRID_SCAN_THREADS invocations.
// Reads: frame. Writes: merge_grid.
#import grid

@compute @workgroup_size(GRID_SCAN_THREADS)
fn main(@builtin(local_invocation_index) t: u32) {
    grid_scan(t);
}
