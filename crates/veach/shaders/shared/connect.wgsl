// The connection of a camera vertex to a stored light vertex (s ≥ 2, t ≥ 2): the one routine
// behind bidirectional path tracing's inner techniques and virtual point lights (docs/architecture.md).
// It evaluates both BSDFs (the light vertex's adjoint BSDF, shading-normal corrected), the
// geometry term and the MIS weight of the technique; the caller multiplies by the two
// subpaths' throughputs and traces the shadow ray.
#import bpt
#import bsdf

struct Connection {
    // The connection term f_camera · G · f_light (rgb), without the subpaths' throughputs and
    // without the MIS weight.
    term: vec3<f32>,
    // The technique's MIS weight (1 with TECHNIQUE_NO_MIS).
    w: f32,
    // Unit direction from the camera vertex to the light vertex.
    dir: vec3<f32>,
    // False if the vertices cannot be connected (coincident, or a side mismatch, or f = 0).
    valid: bool,
}

// Camera vertex at p (shading normal ns on the geometric normal ng's side of wo, material m,
// MIS quantities mq after the hit) connected to light vertex lv.
fn connect_vertices(m: Material, p: vec3<f32>, ns: vec3<f32>, ng: vec3<f32>, wo: vec3<f32>, mq: vec2<f32>, lv: LightVertex) -> Connection {
    var c = Connection(vec3<f32>(0.0), 0.0, vec3<f32>(0.0, 0.0, 1.0), false);
    let d = lv.position.xyz - p;
    let dist2 = dot(d, d);
    if !(dist2 > 0.0) {
        return c;
    }
    let dir = d * inverseSqrt(dist2);
    c.dir = dir;
    let lns = lv.normal.xyz;
    let lng = lv.geo_normal.xyz;
    let lwo = lv.wo.xyz;
    if !sides_agree(ns, ng, wo, dir) || !sides_agree(lns, lng, lwo, -dir) {
        return c;
    }
    let cam = bsdf_eval_pdf(m, ns, wo, dir, BSDF_RADIANCE);
#if HAS_TEXTURES
    let lm = material_at(bitcast<u32>(lv.position.w), bitcast<u32>(lv.throughput.w));
#else
    let lm = scene_material(bitcast<u32>(lv.position.w));
#endif
    let lf = bsdf_eval_pdf(lm, lns, lwo, -dir, BSDF_IMPORTANCE);
    let f = cam.xyz * lf.xyz * shading_correction(lwo, -dir, lns, lng);
    if max3(f) <= 0.0 {
        return c;
    }
    let cos_c = abs(dot(ns, dir));
    let cos_l = abs(dot(lns, dir));
    c.term = f * (cos_c * cos_l / dist2);
    if (frame.techniques & TECHNIQUE_NO_MIS) != 0u {
        c.w = 1.0;
    } else {
        let cam_rev = bsdf_pdf(m, ns, dir, wo);
        let light_rev = bsdf_pdf(lm, lns, -dir, lwo);
        let cam_to_light_a = cam.w * cos_l / dist2;
        let light_to_cam_a = lf.w * cos_c / dist2;
        c.w = weight_connect(vec2<f32>(lv.normal.w, lv.geo_normal.w), mq, cam_to_light_a, light_to_cam_a, light_rev, cam_rev);
    }
    c.valid = true;
    return c;
}
