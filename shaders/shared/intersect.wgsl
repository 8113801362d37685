// Ray traversal of the BVH: closest hit and any hit, with the watertight ray/triangle test of
// Woop, Benthin & Wald, "Watertight Ray/Triangle Intersection" (JCGT 2013).
#import scene

const STACK_SIZE: u32 = 48u; // bvh::MAX_DEPTH

// Per-ray constants of the watertight test: the axis permutation (kx, ky, kz) and the shear.
struct RayShear {
    k: vec3<u32>,
    s: vec3<f32>,
}

fn max_dim(v: vec3<f32>) -> u32 {
    let a = abs(v);
    if a.x > a.y {
        return select(2u, 0u, a.x > a.z);
    }
    return select(2u, 1u, a.y > a.z);
}

fn ray_shear(d: vec3<f32>) -> RayShear {
    let kz = max_dim(d);
    var kx = (kz + 1u) % 3u;
    var ky = (kx + 1u) % 3u;
    // Keep the winding: swap kx and ky if the ray points down the dominant axis.
    if d[kz] < 0.0 {
        let t = kx;
        kx = ky;
        ky = t;
    }
    let sz = 1.0 / d[kz];
    return RayShear(vec3<u32>(kx, ky, kz), vec3<f32>(d[kx] * sz, d[ky] * sz, sz));
}

// Intersects triangle `tri` with the ray (origin o, shear sh) over (tmin, tmax).
// Returns (t, b1, b2, hit) with hit = 1 on a hit.
fn intersect_triangle(tri: Triangle, o: vec3<f32>, sh: RayShear, tmin: f32, tmax: f32) -> vec4<f32> {
    let a = tri.v0.xyz - o;
    let b = tri.v1.xyz - o;
    let c = tri.v2.xyz - o;
    let kx = sh.k.x;
    let ky = sh.k.y;
    let kz = sh.k.z;
    let ax = a[kx] - sh.s.x * a[kz];
    let ay = a[ky] - sh.s.y * a[kz];
    let bx = b[kx] - sh.s.x * b[kz];
    let by = b[ky] - sh.s.y * b[kz];
    let cx = c[kx] - sh.s.x * c[kz];
    let cy = c[ky] - sh.s.y * c[kz];
    let u = cx * by - cy * bx;
    let v = ax * cy - ay * cx;
    let w = bx * ay - by * ax;
    if (u < 0.0 || v < 0.0 || w < 0.0) && (u > 0.0 || v > 0.0 || w > 0.0) {
        return vec4<f32>(0.0);
    }
    let det = u + v + w;
    if det == 0.0 {
        return vec4<f32>(0.0);
    }
    let az = sh.s.z * a[kz];
    let bz = sh.s.z * b[kz];
    let cz = sh.s.z * c[kz];
    var tt = u * az + v * bz + w * cz;
    var dd = det;
    if dd < 0.0 {
        tt = -tt;
        dd = -dd;
    }
    if tt <= tmin * dd || tt >= tmax * dd {
        return vec4<f32>(0.0);
    }
    let inv = 1.0 / dd;
    let s = select(1.0, -1.0, det < 0.0);
    return vec4<f32>(tt * inv, v * s * inv, w * s * inv, 1.0);
}

// Slab test of both children of a node: returns (near_left, near_right) and sets the hit flags
// through the far distances. The far bound is scaled by 1 + 2γ₃ (Woop et al.) so that boxes are
// never missed by rounding.
struct ChildHits {
    near: vec2<f32>,
    hit: vec2<bool>,
}

fn intersect_children(n: BvhNode, o: vec3<f32>, inv_d: vec3<f32>, tmin: f32, tmax: f32) -> ChildHits {
    let tx = (n.xs - vec4<f32>(o.x)) * inv_d.x;
    let ty = (n.ys - vec4<f32>(o.y)) * inv_d.y;
    let tz = (n.zs - vec4<f32>(o.z)) * inv_d.z;
    let t0x = min(tx.xz, tx.yw);
    let t1x = max(tx.xz, tx.yw);
    let t0y = min(ty.xz, ty.yw);
    let t1y = max(ty.xz, ty.yw);
    let t0z = min(tz.xz, tz.yw);
    let t1z = max(tz.xz, tz.yw);
    let near = max(max(t0x, t0y), max(t0z, vec2<f32>(tmin)));
    let far = min(min(t1x, t1y), min(t1z, vec2<f32>(tmax))) * 1.0000004;
    return ChildHits(near, near <= far);
}

fn safe_inverse(d: vec3<f32>) -> vec3<f32> {
    let tiny = 1e-20;
    let dd = select(d, select(vec3<f32>(tiny), vec3<f32>(-tiny), d < vec3<f32>(0.0)), abs(d) < vec3<f32>(tiny));
    return 1.0 / dd;
}

// Closest hit along the ray; Hit.prim = NO_HIT if none.
fn trace_closest(ray: Ray) -> Hit {
    let o = ray.origin.xyz;
    let d = ray.direction.xyz;
    let tmin = ray.origin.w;
    var tmax = ray.direction.w;
    let inv_d = safe_inverse(d);
    let sh = ray_shear(d);
    var best = Hit(tmax, NO_HIT, 0.0, 0.0);
    var stack: array<u32, STACK_SIZE>;
    var sp = 0u;
    var node = 0u;
    loop {
        let n = bvh_nodes[node];
        let ch = intersect_children(n, o, inv_d, tmin, best.t);
        var hit_l = ch.hit.x;
        var hit_r = ch.hit.y;
        // Leaf children are intersected at once, the nearer first.
        for (var k = 0u; k < 2u; k++) {
            let c = select(k, 1u - k, ch.near.y < ch.near.x);
            let count = n.refs[2u + c];
            let is_hit = select(hit_l, hit_r, c == 1u);
            if count > 0u && is_hit {
                let first = n.refs[c];
                for (var i = first; i < first + count; i++) {
                    let tri = bvh_triangles[i];
                    let r = intersect_triangle(tri, o, sh, tmin, best.t);
                    if r.w > 0.0 {
                        best = Hit(r.x, bitcast<u32>(tri.v0.w), r.y, r.z);
                    }
                }
                if c == 0u {
                    hit_l = false;
                } else {
                    hit_r = false;
                }
            }
        }
        if hit_l && hit_r {
            let near_first = select(0u, 1u, ch.near.y < ch.near.x);
            node = n.refs[near_first];
            stack[sp] = n.refs[1u - near_first];
            sp = min(sp + 1u, STACK_SIZE - 1u);
        } else if hit_l {
            node = n.refs.x;
        } else if hit_r {
            node = n.refs.y;
        } else {
            if sp == 0u {
                break;
            }
            sp -= 1u;
            node = stack[sp];
        }
    }
    return best;
}

// True if anything blocks the ray over (t_min, t_max).
fn trace_any(ray: Ray) -> bool {
    let o = ray.origin.xyz;
    let d = ray.direction.xyz;
    let tmin = ray.origin.w;
    let tmax = ray.direction.w;
    let inv_d = safe_inverse(d);
    let sh = ray_shear(d);
    var stack: array<u32, STACK_SIZE>;
    var sp = 0u;
    var node = 0u;
    loop {
        let n = bvh_nodes[node];
        let ch = intersect_children(n, o, inv_d, tmin, tmax);
        var hit_l = ch.hit.x;
        var hit_r = ch.hit.y;
        for (var c = 0u; c < 2u; c++) {
            let count = n.refs[2u + c];
            let is_hit = select(hit_l, hit_r, c == 1u);
            if count > 0u && is_hit {
                let first = n.refs[c];
                for (var i = first; i < first + count; i++) {
                    if intersect_triangle(bvh_triangles[i], o, sh, tmin, tmax).w > 0.0 {
                        return true;
                    }
                }
                if c == 0u {
                    hit_l = false;
                } else {
                    hit_r = false;
                }
            }
        }
        if hit_l && hit_r {
            let near_first = select(0u, 1u, ch.near.y < ch.near.x);
            node = n.refs[near_first];
            stack[sp] = n.refs[1u - near_first];
            sp = min(sp + 1u, STACK_SIZE - 1u);
        } else if hit_l {
            node = n.refs.x;
        } else if hit_r {
            node = n.refs.y;
        } else {
            if sp == 0u {
                break;
            }
            sp -= 1u;
            node = stack[sp];
        }
    }
    return false;
}
