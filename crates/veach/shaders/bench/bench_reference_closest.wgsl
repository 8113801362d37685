// The benchmark's baseline: a textbook stack traversal, the kernel that `veach bench`
// measures Veach's traversal against in the same run. One ray per invocation; the BVH as
// storage buffers of nodes and leaf triangles (node and triangle indices, bvh::Bvh's layout);
// each iteration tests a node's two children, intersects the triangles of leaf children in a
// loop right away and descends into the nearer interior child, pushing the farther. The
// ray/triangle test is Veach's (intersect.wgsl) and the ray/box test the same slabs, so the
// comparison is of the traversal and memory layout alone.
// Dispatch: one invocation per ray, 2D grid of 64-wide workgroups (index = y * row_pitch + x).
// Reads: params, reference_nodes, reference_triangles, rays. Writes: hits.
#import intersect
#import cast

@group(1) @binding(0) var<uniform> params: CastParams;
@group(1) @binding(1) var<storage, read> rays: array<Ray>;
@group(1) @binding(2) var<storage, read_write> hits: array<Hit>;
@group(1) @binding(3) var<storage, read> reference_nodes: array<BvhNode>;
@group(1) @binding(4) var<storage, read> reference_triangles: array<Triangle>;

// The stack of the binary tree (bvh::MAX_DEPTH).
const REFERENCE_STACK: u32 = 48u;

// Slab tests of both children of a binary node: near distances, and whether each is entered.
struct ChildHits {
    near: vec2<f32>,
    hit: vec2<bool>,
}

fn binary_children(n: BvhNode, o: vec3<f32>, inv_d: vec3<f32>, tmin: f32, tmax: f32) -> ChildHits {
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

fn leaf_closest(first: u32, count: u32, f: RayFrame, best: ptr<function, Hit>) {
    for (var i = first; i < first + count; i++) {
        let tri = reference_triangles[i];
        let r = intersect_triangle(tri, f.o, f.sh, f.tmin, (*best).t);
        if r.w > 0.0 {
            *best = Hit(r.x, bitcast<u32>(tri.v0.w), r.y, r.z);
        }
    }
}

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = dispatch_index(gid, params.row_pitch);
    if i >= params.count {
        return;
    }
    let ray = rays[i];
    let f = ray_frame(ray);
    var best = Hit(ray.direction.w, NO_HIT, 0.0, 0.0);
    var stack: array<u32, REFERENCE_STACK>;
    var sp = 0u;
    var node = 0u;
    loop {
        let n = reference_nodes[node];
        let ch = binary_children(n, f.o, f.inv_d, f.tmin, best.t);
        let swap = ch.near.y < ch.near.x;
        let near_ref = select(n.refs.x, n.refs.y, swap);
        let near_count = select(n.refs.z, n.refs.w, swap);
        let far_ref = select(n.refs.y, n.refs.x, swap);
        let far_count = select(n.refs.w, n.refs.z, swap);
        // A child slot (index 0, count 0) is empty.
        var go_near = select(ch.hit.x, ch.hit.y, swap) && (near_count > 0u || near_ref != 0u);
        var go_far = select(ch.hit.y, ch.hit.x, swap) && (far_count > 0u || far_ref != 0u);
        if go_near && near_count > 0u {
            leaf_closest(near_ref, near_count, f, &best);
            go_near = false;
        }
        if go_far && far_count > 0u {
            leaf_closest(far_ref, far_count, f, &best);
            go_far = false;
        }
        if go_near {
            node = near_ref;
            if go_far {
                stack[sp] = far_ref;
                sp = min(sp + 1u, REFERENCE_STACK - 1u);
            }
        } else if go_far {
            node = far_ref;
        } else {
            if sp == 0u {
                break;
            }
            sp -= 1u;
            node = stack[sp];
        }
    }
    hits[i] = best;
}
