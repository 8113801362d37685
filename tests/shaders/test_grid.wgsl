// Test kernel for vertex merging's grid (grid.wgsl): after the library's grid_count,
// grid_scan and grid_scatter kernels have built the grid over light_vertices, each invocation
// queries one point (test_io[4i .. 4i + 3]: xyz as f32 bits) the way merge.wgsl does (the
// query's corner buckets, each once, their entries) and writes how many entries lie within
// frame.merge_radius and the first TEST_GRID_MAX of their light vertex indices, from word
// QUERIES · 4 + i · (TEST_GRID_MAX + 2): (count, entries visited, indices …).
// Dispatch: one invocation per query (frame.pass_index queries), 1D grid of 64-wide workgroups.
// Reads: frame, merge_grid, merge_points. Writes: test_io.
#import grid

const TEST_GRID_MAX: u32 = 62u;

@group(1) @binding(21) var<storage, read_write> test_io: array<u32>;

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    let queries = frame.pass_index;
    if i >= queries {
        return;
    }
    let q = bitcast<vec3<f32>>(vec3<u32>(test_io[4u * i], test_io[4u * i + 1u], test_io[4u * i + 2u]));
    let r2 = frame.merge_radius * frame.merge_radius;
    let g = grid_query(q);
    let out = queries * 4u + i * (TEST_GRID_MAX + 2u);
    var found = 0u;
    var visited = 0u;
    for (var corner = 0u; corner < 8u; corner++) {
        let b = grid_query_bucket(g, corner);
        if b == NO_BUCKET {
            continue;
        }
        let range = grid_bucket_range(b);
        for (var e = range.x; e < range.y; e++) {
            visited += 1u;
            let entry = grid_entry(e);
            let d = entry.xyz - q;
            if dot(d, d) <= r2 {
                if found < TEST_GRID_MAX {
                    test_io[out + 2u + found] = bitcast<u32>(entry.w);
                }
                found += 1u;
            }
        }
    }
    test_io[out] = found;
    test_io[out + 1u] = visited;
}
