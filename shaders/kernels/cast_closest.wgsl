// Closest-hit ray casting with persistent invocations: invocation k casts rays k, k + stride,
// k + 2 stride, ..., starting the next as soon as one is done, so that a SIMD lane does not
// idle while the slowest ray of its group finishes (with one ray per invocation, half of
// lavapipe's lanes idled on incoherent rays).
// Dispatch: min(count, CAST_PERSISTENT) invocations (params.stride of them, rounded up to
// whole rows) in a 2D grid of 64-wide workgroups.
// Reads: scene (group 0), params, rays (cast_rays.wgsl). Writes: hits.
#import intersect
#import cast
#import cast_rays

@group(1) @binding(0) var<uniform> params: CastParams;
@group(1) @binding(2) var<storage, read_write> hits: array<Hit>;

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>) {
    var i = dispatch_index(gid, params.row_pitch);
    if i >= params.count {
        return;
    }
    var t: Traversal;
    traversal_reset(&t, cast_ray(i));
    loop {
        if !traversal_step(&t, false) && i < params.count {
            hits[i] = t.best;
            i += params.stride;
            if i < params.count {
                traversal_reset(&t, cast_ray(i));
            }
        }
        // A lane out of rays steps on in place until its subgroup is done (intersect.wgsl).
        if all_lanes(i >= params.count) {
            break;
        }
    }
}
