// Any-hit (occlusion) ray casting with persistent invocations, as cast_closest.wgsl: invocation
// k casts rays k, k + stride, k + 2 stride, ..., starting the next as soon as one is done.
// Dispatch: raycast::persistent_invocations(count) invocations (params.stride of them,
// rounded up to whole rows) in a 2D grid of 64-wide workgroups.
// Reads: scene (group 0), params, ray_texels (the rays, cast_rays.wgsl). Writes: occluded (1
// if blocked, else 0; occluded[count], one slot past the rays', gets CUT_SHORT if the driver's
// loop limit ended an invocation's loop with rays left, as in cast_closest.wgsl).
#import intersect
#import cast
#import cast_rays

@group(1) @binding(0) var<uniform> params: CastParams;
@group(1) @binding(2) var<storage, read_write> occluded: array<u32>;

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>) {
    var i = dispatch_index(gid, params.row_pitch);
    if i >= params.count {
        return;
    }
    var t: Traversal;
    traversal_reset(&t, cast_ray(i));
    // The lane's next ray, loaded a ray ahead (cast_closest.wgsl).
    var next = cast_ray(min(i + params.stride, params.count - 1u));
    loop {
        // Step until a lane finishes its ray (cast_closest.wgsl).
        loop {
            let more = traversal_step(&t, true);
            if !all_lanes(more || i >= params.count) {
                break;
            }
        }
        if t.cur.count == DONE && i < params.count {
            occluded[i] = select(0u, 1u, t.best.prim != NO_HIT);
            i += params.stride;
            if i < params.count {
                traversal_reset(&t, next);
                next = cast_ray(min(i + params.stride, params.count - 1u));
            }
        }
        // A lane out of rays steps on in place until its subgroup is done (intersect.wgsl).
        if all_lanes(i >= params.count) {
            break;
        }
    }
    if i < params.count {
        occluded[params.count] = CUT_SHORT;
    }
}
