// Vertex merging's spatial structure (bind group 1, bindings 18-20), rebuilt on the GPU for
// the light vertices of every sub-pass: a uniform grid of cells 2r (1 + 1e-4) wide, r the
// pass's merge radius, hashed into frame.grid_cells buckets (a power of two). Built in three
// dispatches and no read-back: grid_count adds each vertex to its bucket's count, grid_scan
// turns the counts into the buckets' first entries (one workgroup, an exclusive prefix sum),
// grid_scatter appends each vertex's position and index to its bucket's run of merge_points,
// which leaves word b holding the end of bucket b: bucket b's entries are merge_points[e] for
// e in [merge_grid[b − 1], merge_grid[b]) (from 0 for b = 0). A query reads the 16-byte
// entries in order and loads a light vertex only when it is within the radius.
// A query (grid_query) visits the buckets of the cells that the cube of half-width
// r (1 + 1e-5) around the point overlaps: at most 2 per axis, as the cube is narrower than a
// cell, so at most 8 buckets, each visited once even where two cells hash to one bucket
// (grid_query_bucket).
// Every vertex within r lies in that cube, and cells are found by the same rounding for
// vertices and queries (floor is monotone), so none is missed at a cell border.
#import path
#import math

// Per stored light vertex (the index of light_vertices): its dVM (bpt.wgsl).
@group(1) @binding(18) var<storage, read_write> light_vertex_vm: array<f32>;
// frame.grid_cells bucket words.
@group(1) @binding(19) var<storage, read_write> merge_grid: array<atomic<u32>>;
// The light vertices by bucket: xyz = position, w = index in light_vertices (u32 bits).
@group(1) @binding(20) var<storage, read_write> merge_points: array<vec4<f32>>;

const GRID_SCAN_THREADS: u32 = 256u;

fn grid_cell_size() -> f32 {
    return 2.0 * frame.merge_radius * (1.0 + 1e-4);
}

// The integer cell of p (clamped far outside any scene).
fn grid_cell(p: vec3<f32>) -> vec3<i32> {
    let c = floor(p / grid_cell_size());
    return vec3<i32>(clamp(c, vec3<f32>(-1e9), vec3<f32>(1e9)));
}

fn grid_bucket(c: vec3<i32>) -> u32 {
    let u = bitcast<vec3<u32>>(c);
    return ((u.x * 73856093u) ^ (u.y * 19349663u) ^ (u.z * 83492791u)) & (frame.grid_cells - 1u);
}

// grid_count: one more vertex at p.
fn grid_count_vertex(p: vec3<f32>) {
    atomicAdd(&merge_grid[grid_bucket(grid_cell(p))], 1u);
}

// grid_scatter: vertex `index` at p into its bucket.
fn grid_place_vertex(p: vec3<f32>, index: u32) {
    let at = atomicAdd(&merge_grid[grid_bucket(grid_cell(p))], 1u);
    merge_points[at] = vec4<f32>(p, bitcast<f32>(index));
}

var<workgroup> grid_partial: array<u32, GRID_SCAN_THREADS>;

// grid_scan, for thread t of one workgroup of GRID_SCAN_THREADS: bucket counts to first
// entries. Each thread sums a run of grid_cells / GRID_SCAN_THREADS buckets (at most 16 384 for
// 2^22 buckets, within lavapipe's loop budget), the runs' sums are scanned in workgroup
// memory, and each thread writes its run's first entries.
fn grid_scan(t: u32) {
    let run = frame.grid_cells / GRID_SCAN_THREADS;
    let first = t * run;
    var sum = 0u;
    for (var k = 0u; k < run; k++) {
        sum += atomicLoad(&merge_grid[first + k]);
    }
    grid_partial[t] = sum;
    workgroupBarrier();
    for (var d = 1u; d < GRID_SCAN_THREADS; d *= 2u) {
        var v = grid_partial[t];
        if t >= d {
            v += grid_partial[t - d];
        }
        workgroupBarrier();
        grid_partial[t] = v;
        workgroupBarrier();
    }
    var at = grid_partial[t] - sum;
    for (var k = 0u; k < run; k++) {
        let c = atomicLoad(&merge_grid[first + k]);
        atomicStore(&merge_grid[first + k], at);
        at += c;
    }
}

// A query at q: the cells from `lo` to `hi` (at most one apart per axis) that the cube of
// half-width r (1 + 1e-5) around q overlaps.
struct GridQuery {
    lo: vec3<i32>,
    hi: vec3<i32>,
}

fn grid_query(q: vec3<f32>) -> GridQuery {
    let h = frame.merge_radius * (1.0 + 1e-5);
    let lo = grid_cell(q - vec3<f32>(h));
    return GridQuery(lo, min(grid_cell(q + vec3<f32>(h)), lo + vec3<i32>(1)));
}

fn grid_corner_bucket(g: GridQuery, corner: u32) -> u32 {
    let step = vec3<i32>(vec3<u32>(corner & 1u, (corner >> 1u) & 1u, corner >> 2u));
    return grid_bucket(min(g.lo + step, g.hi));
}

const NO_BUCKET: u32 = 0xffffffffu;

// The bucket of the query's corner cell `corner` (0 … 7, bit k the step along axis k), or
// NO_BUCKET if an earlier corner has the same bucket (the same cell where the cube spans one
// cell along an axis, or two cells hashed together): each bucket is visited once.
fn grid_query_bucket(g: GridQuery, corner: u32) -> u32 {
    let b = grid_corner_bucket(g, corner);
    for (var k = 0u; k < corner; k++) {
        if grid_corner_bucket(g, k) == b {
            return NO_BUCKET;
        }
    }
    return b;
}

// Bucket b's entries: [x, y) of merge_points.
fn grid_bucket_range(b: u32) -> vec2<u32> {
    var start = 0u;
    if b > 0u {
        start = atomicLoad(&merge_grid[b - 1u]);
    }
    return vec2<u32>(start, atomicLoad(&merge_grid[b]));
}

// Entry e: xyz the position, w the light vertex index (u32 bits).
fn grid_entry(e: u32) -> vec4<f32> {
    return merge_points[e];
}
