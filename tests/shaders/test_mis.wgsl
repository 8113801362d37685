// Test kernel for the bidirectional MIS weights: each invocation builds a random path of
// length k (1 ≤ k ≤ frame.max_depth edges) from a light (an area light, or a point light for
// invocations with odd index / 3) through random Lambertian or mirror (delta) vertices to the
// pinhole, runs the light and camera subpath MIS recursions over it with the real functions
// (mis_after_hit, mis_after_scatter, bsdf_pdf), and sums the weights of every technique that
// can sample the path (weight_emission, weight_nee, weight_connect, weight_camera, and with
// TECHNIQUE_MERGE weight_merge at every non-delta interior vertex). The sum must be 1.
// Dispatch: one invocation per path, 1D grid of 64-wide workgroups (x only).
// Reads: frame (max_depth, light_paths, image plane). Writes: paths[i] as the result record:
// throughput = (Σ weights, technique count, k, delta vertex count).
#import bpt
#import bsdf
#import rng
#import math

const MAX_K: u32 = 12u;

fn lambert(albedo: f32) -> Material {
    return Material(vec4<f32>(albedo, albedo, albedo, 0.0), vec4<f32>(0.0), vec4<f32>(1.0, 1.0, 1.0, 0.0), vec4<f32>(1.0, 1.5, 0.0, 0.0));
}

fn mirror() -> Material {
    return Material(vec4<f32>(1.0, 1.0, 1.0, 1.0), vec4<f32>(0.0), vec4<f32>(1.0, 1.0, 1.0, 1.0), vec4<f32>(0.0, 1.5, 0.0, 0.0));
}

fn vertex_material(is_delta: bool) -> Material {
    if is_delta {
        return mirror();
    }
    return lambert(0.7);
}

fn dir(a: vec3<f32>, b: vec3<f32>) -> vec3<f32> {
    return normalize(b - a);
}

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    if i >= frame.path_count {
        return;
    }
    var rng = rng_new(i, 7u, frame.seed);
    let k = 1u + i % min(frame.max_depth, MAX_K);
    let point_light = (i / 3u) % 2u == 1u;
    let area = 0.5;
    // Vertices 0 (light) .. k (pinhole), normals facing their successor's side, materials.
    var p: array<vec3<f32>, 13>;
    var n: array<vec3<f32>, 13>;
    var delta: array<bool, 13>;
    for (var j = 0u; j <= k; j++) {
        p[j] = vec3<f32>(rng_next_f32(&rng), rng_next_f32(&rng), rng_next_f32(&rng)) * 4.0 - 2.0;
        delta[j] = false;
    }
    var deltas = 0u;
    // The light faces vertex 1; every interior vertex sees both neighbours on its front side
    // (a reflection path): its normal is the bisector of the two directions, randomly tilted
    // for Lambertian vertices and exact for mirrors (which then reflect one into the other).
    var valid = true;
    n[0] = dir(p[0], p[1]);
    n[0] = normalize(n[0] + 0.8 * (vec3<f32>(rng_next_f32(&rng), rng_next_f32(&rng), rng_next_f32(&rng)) - 0.5));
    if dot(n[0], dir(p[0], p[1])) < 0.05 {
        n[0] = dir(p[0], p[1]);
    }
    for (var j = 1u; j < k; j++) {
        let a = dir(p[j], p[j - 1u]);
        let b = dir(p[j], p[j + 1u]);
        let bis = a + b;
        if length(bis) < 1e-2 {
            valid = false;
            break;
        }
        delta[j] = rng_next_f32(&rng) < 0.25;
        deltas += select(0u, 1u, delta[j]);
        var nn = normalize(bis);
        if !delta[j] {
            let tilted = normalize(nn + 0.8 * (vec3<f32>(rng_next_f32(&rng), rng_next_f32(&rng), rng_next_f32(&rng)) - 0.5));
            if dot(tilted, a) > 0.05 && dot(tilted, b) > 0.05 {
                nn = tilted;
            }
        }
        n[j] = nn;
    }
    if !valid {
        paths[i].state = PathState(vec4<f32>(0.0), vec4<f32>(0.0), 0u, 0u, 0u, 0u);
        return;
    }
    // Pinhole looking roughly at v_{k-1}.
    let to_first = dir(p[k], p[k - 1u]);
    let forward = normalize(to_first + 0.2 * (vec3<f32>(rng_next_f32(&rng), rng_next_f32(&rng), rng_next_f32(&rng)) - 0.5));
    let cos_cam = dot(forward, to_first);

    // Light subpath quantities at vertices 1 .. k-1 (after each hit).
    var lq: array<vec3<f32>, 13>;
    let cos0 = select(abs(dot(n[0], dir(p[0], p[1]))), 1.0, point_light);
    var emission_pdf_w = (1.0 / area) * cos0 * INV_PI;
    var direct_pdf_a = 1.0 / area;
    if point_light {
        emission_pdf_w = uniform_sphere_pdf();
        direct_pdf_a = 1.0;
    }
    let dvc0 = select(mis(cos0 / emission_pdf_w), 0.0, point_light);
    var q = vec3<f32>(mis(direct_pdf_a / emission_pdf_w), dvc0, dvc0 * vc_factor());
    for (var j = 1u; j < k; j++) {
        q = mis_after_hit(q, distance(p[j - 1u], p[j]), abs(dot(n[j], dir(p[j], p[j - 1u]))), true);
        lq[j] = q;
        let m = vertex_material(delta[j]);
        let wo = dir(p[j], p[j - 1u]);
        let wi = dir(p[j], p[j + 1u]);
        q = mis_after_scatter(q, abs(dot(n[j], wi)), select(bsdf_pdf(m, n[j], wo, wi), 1.0, delta[j]), select(bsdf_pdf(m, n[j], wi, wo), 1.0, delta[j]), delta[j]);
    }
    // Camera subpath quantities at vertices k-1 .. 0 (after each hit).
    var cq: array<vec3<f32>, 13>;
    let d_img = image_plane_distance() / cos_cam;
    var c = vec3<f32>(mis(f32(frame.light_paths) / (d_img * d_img / cos_cam)), 0.0, 0.0);
    for (var jj = 0u; jj < k; jj++) {
        let j = k - 1u - jj;
        c = mis_after_hit(c, distance(p[j + 1u], p[j]), abs(dot(n[j], dir(p[j], p[j + 1u]))), true);
        cq[j] = c;
        if j > 0u {
            let m = vertex_material(delta[j]);
            let wo = dir(p[j], p[j + 1u]);
            let wi = dir(p[j], p[j - 1u]);
            c = mis_after_scatter(c, abs(dot(n[j], wi)), select(bsdf_pdf(m, n[j], wo, wi), 1.0, delta[j]), select(bsdf_pdf(m, n[j], wi, wo), 1.0, delta[j]), delta[j]);
        }
    }

    var sum = 0.0;
    var count = 0.0;
    if k == 1u {
        // Only the camera ray hitting the light samples a direct view (s = 1, t = 1 is not a
        // technique here), with weight 1 — of an area light; a point light cannot be seen.
        sum = select(1.0, 0.0, point_light);
        count = select(1.0, 0.0, point_light);
    } else {
        // s = 0: the camera subpath hits the (area) light.
        if !point_light {
            let cos_l = abs(dot(n[0], dir(p[0], p[1])));
            sum += weight_emission(cq[0].xy, 1.0 / area, (1.0 / area) * cos_l * INV_PI);
            count += 1.0;
        }
        // s = 1: light sampling from vertex 1.
        if !delta[1] {
            let m = lambert(0.7);
            let wo = dir(p[1], p[2]);
            let wl = dir(p[1], p[0]);
            let d2 = dot(p[0] - p[1], p[0] - p[1]);
            var direct_pdf_w = (1.0 / area) * d2 / abs(dot(n[0], wl));
            if point_light {
                direct_pdf_w = d2;
            }
            sum += weight_nee(cq[1].xy, bsdf_pdf(m, n[1], wo, wl), bsdf_pdf(m, n[1], wl, wo), direct_pdf_w, emission_pdf_w, abs(dot(n[1], wl)), cos0, point_light);
            count += 1.0;
        }
        // 2 ≤ s ≤ k − 1: light vertex s − 1 connected to camera vertex s.
        for (var s = 2u; s < k; s++) {
            let a = s - 1u;
            if delta[a] || delta[s] || (frame.techniques & TECHNIQUE_CONNECT) == 0u {
                continue;
            }
            let m = lambert(0.7);
            let wd = dir(p[s], p[a]);
            let d2 = dot(p[a] - p[s], p[a] - p[s]);
            let cos_a = abs(dot(n[a], wd));
            let cos_s = abs(dot(n[s], wd));
            let cam_wo = dir(p[s], p[s + 1u]);
            let light_wo = dir(p[a], p[a - 1u]);
            let cam_to_light_a = bsdf_pdf(m, n[s], cam_wo, wd) * cos_a / d2;
            let light_to_cam_a = bsdf_pdf(m, n[a], light_wo, -wd) * cos_s / d2;
            sum += weight_connect(lq[a].xy, cq[s].xy, cam_to_light_a, light_to_cam_a, bsdf_pdf(m, n[a], -wd, light_wo), bsdf_pdf(m, n[s], wd, cam_wo));
            count += 1.0;
        }
        // s = k (t = 1): light vertex k − 1 connected to the camera.
        let a = k - 1u;
        if !delta[a] && (frame.techniques & TECHNIQUE_CAMERA) != 0u {
            let m = lambert(0.7);
            let wc = dir(p[a], p[k]);
            let d2 = dot(p[k] - p[a], p[k] - p[a]);
            let camera_pdf_a = d_img * d_img / cos_cam * abs(dot(n[a], wc)) / d2;
            sum += weight_camera(lq[a].xy, camera_pdf_a, bsdf_pdf(m, n[a], wc, dir(p[a], p[a - 1u])));
            count += 1.0;
        }
        // Vertex merging at every non-delta interior vertex j: light subpath 0 … j, camera
        // subpath k … j.
        for (var j = 1u; j < k; j++) {
            if delta[j] || (frame.techniques & TECHNIQUE_MERGE) == 0u {
                continue;
            }
            let m = lambert(0.7);
            let wo = dir(p[j], p[j + 1u]);
            let wi = dir(p[j], p[j - 1u]);
            sum += weight_merge(lq[j], cq[j], bsdf_pdf(m, n[j], wo, wi), bsdf_pdf(m, n[j], wi, wo));
            count += 1.0;
        }
    }
    paths[i].state = PathState(vec4<f32>(sum, count, f32(k), f32(deltas)), vec4<f32>(0.0), 0u, 0u, 0u, 0u);
}
