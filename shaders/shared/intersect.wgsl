// Ray traversal of the BVH: closest hit and any hit, with the watertight ray/triangle test of
// Woop, Benthin & Wald, "Watertight Ray/Triangle Intersection" (JCGT 2013).
#import scene

const STACK_SIZE: u32 = 48u; // bvh::MAX_DEPTH

// Per-ray constants of the watertight test. Woop et al. permute the axes so that the
// dominant direction axis is z (kz, with kx, ky the others) and shear the triangle into ray
// space: x' = v[kx] - Sx v[kz], y' = v[ky] - Sy v[kz], z' = Sz v[kz]. We fold permutation and
// shear into three row vectors (mx, my, mz) so that x' = dot(mx, v) — the same arithmetic for
// every vertex, which is what keeps shared edges watertight, without dynamic vector indexing
// (which lavapipe lowers to memory accesses).
struct RayShear {
    mx: vec3<f32>,
    my: vec3<f32>,
    mz: vec3<f32>,
}

fn max_dim(v: vec3<f32>) -> u32 {
    let a = abs(v);
    if a.x > a.y {
        return select(2u, 0u, a.x > a.z);
    }
    return select(2u, 1u, a.y > a.z);
}

fn axis(k: u32) -> vec3<f32> {
    return vec3<f32>(select(0.0, 1.0, k == 0u), select(0.0, 1.0, k == 1u), select(0.0, 1.0, k == 2u));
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
    let ez = axis(kz);
    return RayShear(axis(kx) - (d[kx] * sz) * ez, axis(ky) - (d[ky] * sz) * ez, sz * ez);
}

// Intersects triangle `tri` with the ray (origin o, shear sh) over (tmin, tmax).
// Returns (t, b1, b2, hit) with hit = 1 on a hit.
fn intersect_triangle(tri: Triangle, o: vec3<f32>, sh: RayShear, tmin: f32, tmax: f32) -> vec4<f32> {
    let a = tri.v0.xyz - o;
    let b = tri.v1.xyz - o;
    let c = tri.v2.xyz - o;
    let ax = dot(sh.mx, a);
    let ay = dot(sh.my, a);
    let bx = dot(sh.mx, b);
    let by = dot(sh.my, b);
    let cx = dot(sh.mx, c);
    let cy = dot(sh.my, c);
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
    let az = dot(sh.mz, a);
    let bz = dot(sh.mz, b);
    let cz = dot(sh.mz, c);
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

// The per-ray constants every traversal needs: origin, t range (origin.w, direction.w), the
// safe inverse direction of the slab tests and the shear of the watertight triangle test.
struct RayFrame {
    o: vec3<f32>,
    tmin: f32,
    inv_d: vec3<f32>,
    tmax: f32,
    sh: RayShear,
}

fn ray_frame(ray: Ray) -> RayFrame {
    let d = ray.direction.xyz;
    return RayFrame(ray.origin.xyz, ray.origin.w, safe_inverse(d), ray.direction.w, ray_shear(d));
}

// Traversal is one loop whose every iteration does one unit of work per ray: either the slab
// test of one node's two children, or one triangle of the current leaf. Leaves and interior
// children go through the same stack of (ref, count, near distance) entries. One loop with
// fixed work is what SIMD execution wants: lavapipe runs both sides of every branch under a
// lane mask and only skips nothing, so a loop body that nested a leaf loop inside the node
// step paid for a triangle test on every node step; GPUs likewise keep lanes in step.
struct TraversalEntry {
    node: u32,
    count: u32,
    near: f32,
}

// The two children of a node in visiting order: `next` is the entry to continue with
// (count = POP when neither child was hit), `push` the farther child when both were.
struct Descent {
    next: TraversalEntry,
    push: TraversalEntry,
    push_far: bool,
}

fn descend(n: BvhNode, ch: ChildHits) -> Descent {
    let swap = ch.near.y < ch.near.x;
    let near = TraversalEntry(select(n.refs.x, n.refs.y, swap), select(n.refs.z, n.refs.w, swap), min(ch.near.x, ch.near.y));
    let far = TraversalEntry(select(n.refs.y, n.refs.x, swap), select(n.refs.w, n.refs.z, swap), max(ch.near.x, ch.near.y));
    // A child slot (index 0, count 0) is empty (the root is nobody's child): never entered.
    let go_near = select(ch.hit.x, ch.hit.y, swap) && (near.count > 0u || near.node != 0u);
    let go_far = select(ch.hit.y, ch.hit.x, swap) && (far.count > 0u || far.node != 0u);
    var next = TraversalEntry(0u, POP, 0.0);
    if go_near {
        next = near;
    } else if go_far {
        next = far;
    }
    return Descent(next, far, go_near && go_far);
}

const POP: u32 = 0xffffffffu;

// The state of one closest-hit traversal, advanced one unit of work at a time by
// closest_step: kernels that keep their lanes busy (cast_closest) refill a finished lane with
// a new ray instead of idling it until the slowest ray of its SIMD group is done.
struct ClosestTraversal {
    f: RayFrame,
    sp: u32,
    best: Hit,
    cur: TraversalEntry,
    stack: array<TraversalEntry, STACK_SIZE>,
}

// Starts (or restarts) the traversal of `ray`; the stack is reused as it is.
fn closest_reset(t: ptr<function, ClosestTraversal>, ray: Ray) {
    (*t).f = ray_frame(ray);
    (*t).sp = 0u;
    (*t).best = Hit(ray.direction.w, NO_HIT, 0.0, 0.0);
    (*t).cur = TraversalEntry(0u, 0u, ray.origin.w);
}

// One node or one triangle, then the pops to the next entry to work on; false once the
// traversal is done (the hit is in t.best). Children are visited near-first; a popped entry
// farther than the closest hit so far is skipped. Popping within the step, rather than in
// an iteration of its own, keeps a lane from idling through an iteration in which the other
// lanes of its SIMD group fetch and test.
fn closest_step(t: ptr<function, ClosestTraversal>) -> bool {
    // One fetch serves both kinds of step (the lanes of a SIMD group mix them).
    let x = bvh_fetch((*t).cur.node);
    if (*t).cur.count > 0u {
        let tri = as_triangle(x);
        let r = intersect_triangle(tri, (*t).f.o, (*t).f.sh, (*t).f.tmin, (*t).best.t);
        if r.w > 0.0 {
            (*t).best = Hit(r.x, bitcast<u32>(tri.v0.w), r.y, r.z);
        }
        (*t).cur.node += TRIANGLE_TEXELS;
        (*t).cur.count -= 1u;
        if (*t).cur.count == 0u {
            (*t).cur.count = POP;
        }
    } else {
        let n = as_node(x);
        let ch = intersect_children(n, (*t).f.o, (*t).f.inv_d, (*t).f.tmin, (*t).best.t);
        let dn = descend(n, ch);
        if dn.push_far {
            (*t).stack[(*t).sp] = dn.push;
            (*t).sp = min((*t).sp + 1u, STACK_SIZE - 1u);
        }
        (*t).cur = dn.next;
    }
    loop {
        if (*t).cur.count != POP && (*t).cur.near <= (*t).best.t {
            break;
        }
        if (*t).sp == 0u {
            return false;
        }
        (*t).sp -= 1u;
        (*t).cur = (*t).stack[(*t).sp];
    }
    return true;
}

// Closest hit along the ray; Hit.prim = NO_HIT if none.
fn trace_closest(ray: Ray) -> Hit {
    var t: ClosestTraversal;
    closest_reset(&t, ray);
    loop {
        if !closest_step(&t) {
            break;
        }
    }
    return t.best;
}

// True if anything blocks the ray over (t_min, t_max).
fn trace_any(ray: Ray) -> bool {
    let f = ray_frame(ray);
    var stack: array<TraversalEntry, STACK_SIZE>;
    var sp = 0u;
    var cur = TraversalEntry(0u, 0u, f.tmin);
    var blocked = false;
    loop {
        let x = bvh_fetch(cur.node);
        if cur.count > 0u {
            if intersect_triangle(as_triangle(x), f.o, f.sh, f.tmin, f.tmax).w > 0.0 {
                blocked = true;
                break;
            }
            cur.node += TRIANGLE_TEXELS;
            cur.count -= 1u;
            if cur.count == 0u {
                cur.count = POP;
            }
        } else {
            let n = as_node(x);
            let dn = descend(n, intersect_children(n, f.o, f.inv_d, f.tmin, f.tmax));
            if dn.push_far {
                stack[sp] = dn.push;
                sp = min(sp + 1u, STACK_SIZE - 1u);
            }
            cur = dn.next;
        }
        // The next entry, popped within this iteration (as in closest_step).
        if cur.count == POP {
            if sp == 0u {
                break;
            }
            sp -= 1u;
            cur = stack[sp];
        }
    }
    return blocked;
}
