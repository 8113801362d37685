// Vertex merging's grid, first dispatch (grid.wgsl): adds every light vertex that the
// sub-pass's light subpaths stored to its bucket's count (the buckets were cleared before).
// Dispatch: one invocation per path slot (frame.path_count), 2D grid of 64-wide workgroups.
// Reads: frame, path_mis (the stored vertex counts), light_vertices. Writes: merge_grid.
#import grid
#import bpt
#import math

@compute @workgroup_size(WORKGROUP)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>) {
    let i = grid_index(gid, groups);
    if i >= frame.path_count {
        return;
    }
    let n = min(path_mis_stored(i), frame.max_depth);
    for (var k = 0u; k < n; k++) {
        grid_count_vertex(light_vertices[i * frame.max_depth + k].position.xyz);
    }
}
