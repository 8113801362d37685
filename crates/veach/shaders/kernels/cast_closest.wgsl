// Closest-hit ray casting with persistent invocations: invocation k casts rays k, k + stride,
// k + 2 stride, ..., starting the next as soon as one is done, so that a SIMD lane does not
// idle while the slowest ray of its group finishes (with one ray per invocation, half of
// lavapipe's lanes idled on incoherent rays).
// Dispatch: raycast::persistent_invocations(count) invocations (params.stride of them,
// rounded up to whole rows) in a 2D grid of 64-wide workgroups.
// Reads: scene (group 0), params, ray_texels (the rays, cast_rays.wgsl). Writes: hits (and
// hits[count], one slot past the rays': prim = CUT_SHORT if the driver's loop limit ended an
// invocation's loop with rays left, intersect.wgsl, so that the host fails the cast instead
// of returning unwritten hits).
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
    // The lane's next ray, loaded a ray ahead so that the load's latency hides behind the
    // traversal instead of stalling the refill (the index is clamped: always a valid ray).
    var next = cast_ray(min(i + params.stride, params.count - 1u));
    loop {
        // Step until a lane finishes its ray: the hit's store and the next ray's load, which
        // on lavapipe cost every lane a loop over the SIMD lanes whether it stores or not,
        // run once per finished ray of the subgroup, not at every step.
        loop {
            let more = traversal_step(&t, false);
            if !all_lanes(more || i >= params.count) {
                break;
            }
        }
        if t.cur.count == DONE && i < params.count {
            hits[i] = t.best;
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
        hits[params.count] = Hit(0.0, CUT_SHORT, 0.0, 0.0);
    }
}
