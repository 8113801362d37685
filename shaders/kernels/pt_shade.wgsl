// Path-tracing shading stage for every queued path's hit: emission (MIS-weighted against
// light sampling), next-event estimation queued as a shadow ray (MIS-weighted against BSDF
// sampling), BSDF sampling of the next direction, unbiased Russian roulette, and the append
// of surviving paths to the next extension queue.
// Path length k counts edges: the hit of bounce b is vertex b + 1 of the path, so emission
// found there is a path of length b + 1, light sampled from it one of length b + 2, and the
// path is extended only if b + 2 ≤ max_depth.
// Dispatch: indirect, one invocation per entry of queue_cur (counters[COUNT_CUR]).
// Reads: scene, lights, frame, queue_cur, paths, path_rays, path_hits.
// Writes: paths, path_rays, queue_next, shadow_queue, counters.
#import path
#import lights
#import bsdf
#import rng
#import math

// Specialisation (DESIGN.md §4): the host sets these from what the scene holds, so a scene
// without glass or punctual lights compiles without that code.
override HAS_TRANSMISSION: bool = true;
override HAS_PUNCTUAL: bool = true;

// Power heuristic (β = 2) weight of the technique with pdf a against one with pdf b.
fn power_heuristic(a: f32, b: f32) -> f32 {
    let a2 = a * a;
    let b2 = b * b;
    return select(a2 / (a2 + b2), 1.0, b2 == 0.0 || a2 > 1e30);
}

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>) {
    let q = queue_entry(gid, groups, COUNT_CUR);
    if q == NO_ENTRY {
        return;
    }
    let pi = queue_cur[q];
    var st = paths[pi];
    let h = path_hits[pi];
    if h.prim == NO_HIT {
        return; // no environment light: the path ends
    }
    let ray = path_rays[pi];
    var rng = Rng(st.info.w);
    let bounce = st.info.y;
    var beta = st.throughput.xyz;
    var radiance = st.radiance.xyz;

    let sp = surface_point(h);
    var m = materials[sp.material];
    if !HAS_TRANSMISSION {
        m.params.z = 0.0;
    }
    let wo = -normalize(ray.direction.xyz);
    // Shading normal on the geometric normal's side.
    let ns = select(-sp.ns, sp.ns, dot(sp.ns, sp.ng) >= 0.0);

    // Emission seen by this vertex (s = 0 technique).
    let front = dot(sp.ng, wo) > 0.0;
    if max3(m.emission.xyz) > 0.0 && (front || m.emission.w > 0.5) {
        var w = 1.0;
        if bounce > 0u && (st.info.z & PATH_DELTA_BOUNCE) == 0u && frame.light_count > 0u {
            let li = triangle_lights[h.prim];
            if li != NO_LIGHT {
                let pdf_light = light_pdf_w(li, ray.origin.xyz, sp.p, sp.ng);
                w = power_heuristic(st.throughput.w, pdf_light);
            }
        }
        radiance += beta * m.emission.xyz * w;
    }

    let can_extend = bounce + 2u <= frame.max_depth;
    // Next-event estimation (s = 1 technique).
    if can_extend && frame.light_count > 0u && !bsdf_is_delta(m) {
        let li = pick_light(rng_next_f32(&rng), frame.light_count);
        let ls = sample_light(li, sp.p, rng_next_2d(&rng));
        let punctual_ok = HAS_PUNCTUAL || !ls.is_delta;
        if ls.valid && punctual_ok {
            let f = bsdf_eval(m, ns, wo, ls.wi, 0u);
            // Reject light leaks: shading and geometric normals must agree on the sides.
            let cos_i = abs(dot(ns, ls.wi));
            if max3(f) > 0.0 && sides_agree(ns, sp.ng, wo, ls.wi) {
                var w = 1.0;
                if !ls.is_delta {
                    w = power_heuristic(ls.pdf_w, bsdf_pdf(m, ns, wo, ls.wi));
                }
                let contrib = beta * f * cos_i * ls.li * (w / ls.pdf_w);
                let ng_out = select(-sp.ng, sp.ng, dot(sp.ng, ls.wi) > 0.0);
                let o = offset_ray_origin(sp.p, ng_out);
                var shadow: Ray;
                if ls.dist >= F32_MAX {
                    shadow = Ray(vec4<f32>(o, 0.0), vec4<f32>(ls.wi, F32_MAX));
                } else if ls.is_delta {
                    shadow = Ray(vec4<f32>(o, 0.0), vec4<f32>(ls.point - o, 1.0));
                } else {
                    let end = offset_ray_origin(ls.point, ls.n);
                    shadow = Ray(vec4<f32>(o, 0.0), vec4<f32>(end - o, 1.0));
                }
                if max3(contrib) > 0.0 {
                    let s = atomicAdd(&counters[COUNT_SHADOW], 1u);
                    shadow_queue[s] = ShadowRay(shadow, vec4<f32>(contrib, bitcast<f32>(pi)));
                }
            }
        }
    }

    // BSDF sampling of the next direction.
    if can_extend {
        let u = vec3<f32>(rng_next_f32(&rng), rng_next_f32(&rng), rng_next_f32(&rng));
        let bs = bsdf_sample(m, ns, wo, u, 0u);
        if bs.pdf_w > 0.0 && max3(bs.weight) > 0.0 && sides_agree(ns, sp.ng, wo, bs.wi) {
            beta *= bs.weight;
            let alive = russian_roulette(&beta, &rng, bounce);
            if alive {
                let delta = (bs.flags & BSDF_DELTA) != 0u;
                path_rays[pi] = spawn_ray(sp.p, sp.ng, bs.wi);
                st.throughput = vec4<f32>(beta, select(bs.pdf_w, 0.0, delta));
                st.info = vec4<u32>(st.info.x, bounce + 1u, select(0u, PATH_DELTA_BOUNCE, delta), rng.state);
                st.radiance = vec4<f32>(radiance, 0.0);
                paths[pi] = st;
                append_next(pi);
                return;
            }
        }
    }
    st.radiance = vec4<f32>(radiance, 0.0);
    st.info.w = rng.state;
    paths[pi] = st;
}
