// Ray traversal of the BVH: closest hit and any hit, with the watertight ray/triangle test of
// Woop, Benthin & Wald, "Watertight Ray/Triangle Intersection" (JCGT 2013).
#import scene
#import math
#import textures
#import converge

// The default, for the deepest tree (bvh::STACK_ENTRIES + 7); pipelines get their scene's
// size (bvh::shader_stack_size) written in by shader::with_sizes.
const STACK_SIZE: u32 = 199u;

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

// Slab tests of a node's four children: the near distance of each child the ray enters over
// (tmin, tmax), F32_MAX for the others and for empty slots (not +inf: WGSL's constant
// expressions may not produce an infinity, and WebGPU's compilers reject one; no box is
// entered that far away). The far bound is scaled by 1 + 2γ₃
// (Woop et al.) so that boxes are never missed by rounding.
fn intersect_children(n: WideNode, o: vec3<f32>, inv_d: vec3<f32>, tmin: f32, tmax: f32) -> vec4<f32> {
    let x0 = (n.lo_x - vec4<f32>(o.x)) * inv_d.x;
    let x1 = (n.hi_x - vec4<f32>(o.x)) * inv_d.x;
    let y0 = (n.lo_y - vec4<f32>(o.y)) * inv_d.y;
    let y1 = (n.hi_y - vec4<f32>(o.y)) * inv_d.y;
    let z0 = (n.lo_z - vec4<f32>(o.z)) * inv_d.z;
    let z1 = (n.hi_z - vec4<f32>(o.z)) * inv_d.z;
    let near = max(max(min(x0, x1), min(y0, y1)), max(min(z0, z1), vec4<f32>(tmin)));
    let far = min(min(max(x0, x1), max(y0, y1)), min(max(z0, z1), vec4<f32>(tmax))) * 1.0000004;
    let hit = (near <= far) & (n.refs != vec4<u32>(0u));
    return select(vec4<f32>(F32_MAX), near, hit);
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
// tests of one node's four children, or one triangle of the current leaf. Leaves and interior
// children go through the same stack of (packed ref, near distance) entries. One loop with
// fixed work is what SIMD execution wants: lavapipe runs both sides of every branch under a
// lane mask and only skips nothing, so a loop body that nested a leaf loop inside the node
// step paid for a triangle test on every node step; GPUs likewise keep lanes in step.
struct TraversalEntry {
    node: u32,
    count: u32,
    near: f32,
}

fn unpack_entry(r: u32, near: f32) -> TraversalEntry {
    return TraversalEntry(r & ADDRESS_MASK, r >> COUNT_SHIFT, near);
}

// A child in the sort of a node's children: its near distance (+inf: not entered) and ref.
struct Child {
    near: f32,
    r: u32,
}

// (a, b) in order of distance.
struct ChildPair {
    first: Child,
    second: Child,
}

fn order(a: Child, b: Child) -> ChildPair {
    let swap = b.near < a.near;
    let first = Child(select(a.near, b.near, swap), select(a.r, b.r, swap));
    let second = Child(select(b.near, a.near, swap), select(b.r, a.r, swap));
    return ChildPair(first, second);
}

// The descent from a node whose children the ray enters at distances `near`: the nearest
// child entered becomes the current entry (count = POP when none is), and the other k - 1
// entered are pushed farthest first, so that they pop nearest first. Sorting network of 5
// exchanges, with selects rather than branches. Every lane makes the three pushes' stores,
// at its node step or not: sorted child j goes to slot sp + k - 1 - j, or, not pushed, to
// slot sp + 3 + j, above the new top and apart from the others' (on lavapipe a store that
// some lanes skip is a branch per lane, and two stores to one slot in a row stall). The near
// distances are stored only with `keep_near` (closest hit: a constant at each call, so the
// other stores compile away).
fn descend(n: WideNode, near: vec4<f32>, at_node: bool, keep_near: bool, t: ptr<function, Traversal>) {
    let p = order(Child(near.x, n.refs.x), Child(near.y, n.refs.y));
    let q = order(Child(near.z, n.refs.z), Child(near.w, n.refs.w));
    let lo = order(p.first, q.first);
    let hi = order(p.second, q.second);
    let mid = order(lo.second, hi.first);
    // Sorted: lo.first, mid.first, mid.second, hi.second; the entered ones come first.
    let entered = (near < vec4<f32>(F32_MAX)) & vec4<bool>(at_node);
    let k = dot(select(vec4<u32>(0u), vec4<u32>(1u), entered), vec4<u32>(1u));
    let sp = (*t).sp;
    let top = sp + max(k, 1u) - 1u;
    let slots = select(sp + vec3<u32>(4u, 5u, 6u), vec3<u32>(top) - vec3<u32>(1u, 2u, 3u), vec3<u32>(k) > vec3<u32>(1u, 2u, 3u));
    (*t).refs[slots.x] = mid.first.r;
    (*t).refs[slots.y] = mid.second.r;
    (*t).refs[slots.z] = hi.second.r;
    if keep_near {
        (*t).nears[slots.x] = mid.first.near;
        (*t).nears[slots.y] = mid.second.near;
        (*t).nears[slots.z] = hi.second.near;
    }
    (*t).sp = min(top, STACK_SIZE - 7u);
    if at_node {
        (*t).cur = unpack_entry(lo.first.r, lo.first.near);
        if k == 0u {
            (*t).cur.count = POP;
        }
    }
}

const POP: u32 = 0xffffffffu;
// The count of the current entry once the traversal is done.
const DONE: u32 = 0xfffffffeu;

// The state of one traversal, closest hit or any hit, advanced one unit of work at a time by
// traversal_step. Kernels that keep their lanes busy (cast_closest, cast_any) refill a
// finished lane with a new ray instead of idling it until the slowest ray of its SIMD group
// is done.
struct Traversal {
    f: RayFrame,
    sp: u32,
    best: Hit,
    cur: TraversalEntry,
    refs: array<u32, STACK_SIZE>,
    nears: array<f32, STACK_SIZE>,
}

// Starts (or restarts) the traversal of `ray`; the stack is reused as it is.
fn traversal_reset(t: ptr<function, Traversal>, ray: Ray) {
    (*t).f = ray_frame(ray);
    (*t).sp = 0u;
    (*t).best = Hit(ray.direction.w, NO_HIT, 0.0, 0.0);
    (*t).cur = TraversalEntry(0u, 0u, ray.origin.w);
}

// One node or one triangle, then the pops to the next entry to work on; false once the
// traversal is done (the hit is in t.best; the current entry's count is then DONE, and
// further steps change nothing but junk stack slots). Children are visited near-first.
// Closest hit (`any_hit` false) skips a popped entry farther than the closest hit so far. Any
// hit (`any_hit` true) ends at the first hit, whose t.best.prim then tells the ray blocked; its
// entries carry no near distances and none is skipped (every entry entered is within
// (t_min, t_max)). `any_hit` is a constant at each call, so the other kind's work compiles away.
// Popping within the step, rather than in an iteration of its own, keeps a lane from idling
// through an iteration in which the other lanes of its SIMD group fetch and test.
//
// Callers loop until all_lanes(done): a lane that is done keeps stepping, harmlessly, until
// every lane of its subgroup is. On lavapipe a lane that has left a loop turns each store
// that the others make into a read-modify-write behind a branch for that lane; stepping
// on in place made any-hit casts 1.7 times as fast (converge.wgsl).
fn traversal_step(t: ptr<function, Traversal>, any_hit: bool) -> bool {
    let live = (*t).cur.count != DONE;
    // One fetch serves both kinds of step (the lanes of a SIMD group mix them).
    let x = bvh_fetch((*t).cur.node);
    let at_node = (*t).cur.count == 0u;
    let n = as_node(x);
    // Any hit keeps t_max (and best.t = t_max) throughout.
    let tmax = select((*t).best.t, (*t).f.tmax, any_hit);
    descend(n, intersect_children(n, (*t).f.o, (*t).f.inv_d, (*t).f.tmin, tmax), at_node, !any_hit, t);
    if live && !at_node {
        let tri = as_triangle(x);
        let r = intersect_triangle(tri, (*t).f.o, (*t).f.sh, (*t).f.tmin, tmax);
        var prim = bitcast<u32>(tri.v0.w);
        var hit = r.w > 0.0;
#if HAS_ALPHA
        // An alpha-tested triangle (flagged in its index) stops the ray only where it is
        // opaque there (textures.wgsl).
        if hit && (prim & ALPHA_TESTED) != 0u {
            prim &= ~ALPHA_TESTED;
            hit = alpha_opaque(prim, r.y, r.z, (*t).f.o, (*t).f.inv_d);
        }
        prim &= ~ALPHA_TESTED;
#endif
        if any_hit && hit {
            (*t).best.prim = prim;
            (*t).cur.count = DONE;
        } else {
            if hit {
                (*t).best = Hit(r.x, prim, r.y, r.z);
            }
            (*t).cur.node += TRIANGLE_TEXELS;
            (*t).cur.count -= 1u;
            if (*t).cur.count == 0u {
                (*t).cur.count = POP;
            }
        }
    }
    if live {
        loop {
            // Any hit skips nothing, so it pops at most once.
            if (*t).cur.count != POP && (any_hit || (*t).cur.near <= (*t).best.t) {
                break;
            }
            if (*t).sp == 0u {
                (*t).cur = TraversalEntry(0u, DONE, 0.0);
                break;
            }
            (*t).sp -= 1u;
            var near = 0.0;
            if !any_hit {
                near = (*t).nears[(*t).sp];
            }
            (*t).cur = unpack_entry((*t).refs[(*t).sp], near);
            if any_hit {
                break;
            }
        }
    }
    return (*t).cur.count != DONE;
}

// The traversals of this invocation's trace calls that ended unfinished. lavapipe ends every
// loop of an invocation once its loops together have run 65535 iterations
// (LP_MAX_TGSI_LOOP_ITERATIONS), silently; a traversal loop that exits before its ray is
// done was cut short there. The renderer's kernels add the count to counters[COUNT_CUT_SHORT]
// (report_cut_short, cut_short.wgsl), and the host fails the render (Error::LoopLimit) rather than
// return a wrong image.
var<private> traversals_cut_short: u32;

// The hit of `ray` by a closest-hit or (`any_hit`) any-hit traversal (traversal_step),
// stepped until every lane of the subgroup is done.
fn trace(ray: Ray, any_hit: bool) -> Hit {
    var t: Traversal;
    traversal_reset(&t, ray);
    loop {
        let more = traversal_step(&t, any_hit);
        if all_lanes(!more) {
            break;
        }
    }
    if t.cur.count != DONE {
        traversals_cut_short += 1u;
    }
    return t.best;
}

// Closest hit along the ray; Hit.prim = NO_HIT if none.
fn trace_closest(ray: Ray) -> Hit {
    return trace(ray, false);
}

// True if anything blocks the ray over (t_min, t_max).
fn trace_any(ray: Ray) -> bool {
    return trace(ray, true).prim != NO_HIT;
}
