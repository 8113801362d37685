// Vertex merging's grid, third dispatch (grid.wgsl): appends every stored light vertex's
// position and index to its bucket's run of merge_points, after which word b of merge_grid is
// the end of bucket b. The order within a bucket is the order of the atomic appends.
// Dispatch: one invocation per path slot (frame.path_count), 2D grid of 64-wide workgroups.
// Reads: frame, path_mis (the stored vertex counts), light_vertices. Writes: merge_grid,
// merge_points.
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
        let v = i * frame.max_depth + k;
        grid_place_vertex(light_vertices[v].position.xyz, v);
    }
}
