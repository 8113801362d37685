// Closest-hit ray casting.
// Dispatch: one invocation per ray, 2D grid of 64-wide workgroups (index = y * row_pitch + x).
// Reads: scene (group 0), params, rays. Writes: hits.
#import intersect
#import cast

@group(1) @binding(0) var<uniform> params: CastParams;
@group(1) @binding(1) var<storage, read> rays: array<Ray>;
@group(1) @binding(2) var<storage, read_write> hits: array<Hit>;

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = dispatch_index(gid, params.row_pitch);
    if i >= params.count {
        return;
    }
    hits[i] = trace_closest(rays[i]);
}
