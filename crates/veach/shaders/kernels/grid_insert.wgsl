// Vertex merging's grid (grid.wgsl), the first and third of its three dispatches, by the
// pipeline constant SCATTER: grid_count adds every light vertex that the sub-pass's light
// subpaths stored to its bucket's count (the buckets were cleared before); grid_scatter,
// after grid_scan, appends each one's position and index to its bucket's run of
// merge_points, after which word b of merge_grid is the end of bucket b. The order within a
// bucket is the order of the atomic appends.
// Dispatch: one invocation per path slot (frame.path_count), 2D grid of 64-wide workgroups.
// Reads: frame, path_mis (the stored vertex counts), light_vertices. Writes: merge_grid,
// merge_points (grid_scatter).
#import grid
#import bpt
#import math

// Append the vertices (grid_scatter), else count them (grid_count).
override SCATTER: bool = false;

@compute @workgroup_size(WORKGROUP)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>) {
    let i = grid_index(gid, groups);
    if i >= frame.path_count {
        return;
    }
    let n = min(path_mis_stored(i), frame.max_depth);
    for (var k = 0u; k < n; k++) {
        let v = i * frame.max_depth + k;
        let p = light_vertices[v].position.xyz;
        if SCATTER {
            grid_place_vertex(p, v);
        } else {
            grid_count_vertex(p);
        }
    }
}
