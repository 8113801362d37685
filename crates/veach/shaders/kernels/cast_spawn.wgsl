// Self-intersection test: for each ray, find its closest hit, reconstruct the hit point from
// the barycentrics, offset it with offset_ray_origin along the geometric normal towards the
// side given by the ray's second direction, and trace that spawned ray.
// Dispatch: one invocation per ray, 2D grid of 64-wide workgroups.
// Reads: scene, params, ray_texels (the rays in pairs: the primary ray, then a ray whose
// direction is the spawned ray's; the side is the one that direction points to).
// Writes: hits (per pair: the first hit, the spawned ray's hit).
#import intersect
#import cast
#import cast_rays
#import math

@group(1) @binding(0) var<uniform> params: CastParams;
@group(1) @binding(2) var<storage, read_write> hits: array<Hit>;

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = dispatch_index(gid, params.row_pitch);
    if i >= params.count {
        return;
    }
    let primary = cast_ray(2u * i);
    let spawn_dir = cast_ray(2u * i + 1u).direction.xyz;
    let h = trace_closest(primary);
    hits[2u * i] = h;
    if h.prim == NO_HIT {
        hits[2u * i + 1u] = Hit(0.0, NO_HIT, 0.0, 0.0);
        return;
    }
    let sp = surface_point(h);
    let ng = select(-sp.ng, sp.ng, dot(sp.ng, spawn_dir) >= 0.0);
    let o = offset_ray_origin(sp.p, ng);
    hits[2u * i + 1u] = trace_closest(Ray(vec4<f32>(o, 0.0), vec4<f32>(spawn_dir, F32_MAX)));
}
