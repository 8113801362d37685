// Any-hit (occlusion) ray casting.
// Dispatch: one invocation per ray, 2D grid of 64-wide workgroups (index = y * row_pitch + x).
// Reads: scene (group 0), params, rays (cast_rays.wgsl). Writes: occluded (1 if blocked, else 0).
#import intersect
#import cast
#import cast_rays

@group(1) @binding(0) var<uniform> params: CastParams;
@group(1) @binding(2) var<storage, read_write> occluded: array<u32>;

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = dispatch_index(gid, params.row_pitch);
    if i >= params.count {
        return;
    }
    occluded[i] = select(0u, 1u, trace_any(cast_ray(i)));
}
