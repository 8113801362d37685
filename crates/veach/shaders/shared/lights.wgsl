// Lights (in the shading texture of scene.wgsl): emissive triangles, KHR_lights_punctual lights
// and the environment in one table, chosen by power through a CDF; a triangle light's point is
// uniform by area, the environment's direction by luminance × solid angle.
// Mirrors GpuLight in crates/veach/src/gpu/layout.rs. Punctual lights' code is between
// `#if HAS_PUNCTUAL` and `#endif`, the environment's between `#if HAS_ENVIRONMENT` and
// `#endif`: a kernel built for a scene without them has none of it.
#import scene
#import textures
#import sampling
#import math
#import rng

const LIGHT_TRIANGLE: u32 = 0u;
const LIGHT_POINT: u32 = 1u;
const LIGHT_SPOT: u32 = 2u;
const LIGHT_DIRECTIONAL: u32 = 3u;
const LIGHT_ENVIRONMENT: u32 = 4u;
const NO_LIGHT: u32 = 0xffffffffu;

struct Light {
    kind: u32,
    triangle: u32,
    pick_pdf: f32,
    // Triangle area; for directional lights the scene's bounding radius.
    area: f32,
    position: vec4<f32>,
    // Spot/directional direction; w = cos(outer cone) for spots.
    direction: vec4<f32>,
    // Radiance / intensity / irradiance; w = cos(inner cone) for spots, double-sided flag for
    // triangles.
    emission: vec4<f32>,
}

// Light l (scene.wgsl, shading_texels).
fn scene_light(l: u32) -> Light {
    let t = shading_texels4(shading_info.lights + 4u * l);
    return Light(
        t.t0.x,
        t.t0.y,
        bitcast<f32>(t.t0.z),
        bitcast<f32>(t.t0.w),
        bitcast<vec4<f32>>(t.t1),
        bitcast<vec4<f32>>(t.t2),
        bitcast<vec4<f32>>(t.t3),
    );
}

// Entry i of the inclusive prefix sums of pick_pdf (the last entry is 1).
fn light_cdf(i: u32) -> f32 {
    return bitcast<f32>(shading_word(shading_info.light_cdf, i));
}

// Triangle t's index among the lights, or NO_LIGHT.
fn triangle_light(t: u32) -> u32 {
    return shading_word(shading_info.triangle_lights, t);
}

// The light whose CDF interval contains u (binary search for the first cdf > u).
fn pick_light(u: f32, count: u32) -> u32 {
    var lo = 0u;
    var hi = count - 1u;
    while lo < hi {
        let mid = (lo + hi) / 2u;
        if light_cdf(mid) > u {
            hi = mid;
        } else {
            lo = mid + 1u;
        }
    }
    return lo;
}

// pick_light, with u rescaled to [0, 1) within the picked light's interval of the CDF: a 2-D
// sample whose first coordinate picks the light places the point on it with the rescaled
// coordinate and its second, so that the sample's stratification (the sobol sampler's) covers
// the lights together, not each light with a random subset of the passes.
struct LightPick {
    index: u32,
    u: f32,
}

fn pick_light_rescaled(u: f32, count: u32) -> LightPick {
    let i = pick_light(u, count);
    let lo = select(0.0, light_cdf(max(i, 1u) - 1u), i > 0u);
    let w = light_cdf(i) - lo;
    var r = 0.0;
    if w > 0.0 {
        r = clamp((u - lo) / w, 0.0, 0.99999994);
    }
    return LightPick(i, r);
}

// A light picked by power and a 2-D sample for the point on it, from `rng`: with `sobol`
// one 2-D draw (pick_light_rescaled), else the pick and then the point, three numbers, as
// the independent sampler has always drawn them.
struct LightDraw {
    index: u32,
    u: vec2<f32>,
}

fn draw_light(rng: ptr<function, Rng>, sobol: bool, count: u32) -> LightDraw {
    if sobol {
        let u = rng_next_2d(rng);
        let pick = pick_light_rescaled(u.x, count);
        return LightDraw(pick.index, vec2<f32>(pick.u, u.y));
    }
    let index = pick_light(rng_next_f32(rng), count);
    return LightDraw(index, rng_next_2d(rng));
}

// A light sample seen from a shading point (SmallVCM's `Illuminate` conventions): direction
// to the light, distance, the emitted quantity (radiance for area lights, intensity for point
// and spot lights, irradiance for directional ones), and `pdf_w`, the solid-angle pdf of the
// sample including the pick probability — for point and spot lights pick · d² (so that
// li / pdf_w = intensity / d² / pick), for directional ones the pick probability. The
// contribution is f · |cos| · li / pdf_w in every case.
struct LightSample {
    wi: vec3<f32>,
    dist: f32,
    li: vec3<f32>,
    pdf_w: f32,
    point: vec3<f32>,
    is_delta: bool,
    // Normal at the light point (area lights) for offsetting the shadow ray's end.
    n: vec3<f32>,
    valid: bool,
    // Pdf (with the pick probability) that the light emits this sample's ray when it starts a
    // light subpath: area · solid angle for area lights (bidirectional MIS).
    emission_pdf_w: f32,
    // |cos| at the light (1 for punctual lights).
    cos_light: f32,
}

// Spot falloff of KHR_lights_punctual: t² with t = clamp((cos θ − cos outer) / (cos inner −
// cos outer), 0, 1).
fn spot_falloff(l: Light, cos_theta: f32) -> f32 {
    let t = clamp((cos_theta - l.direction.w) / max(l.emission.w - l.direction.w, 1e-4), 0.0, 1.0);
    return t * t;
}

// Emitted radiance of a triangle light seen from direction w (pointing away from the light).
fn triangle_emission(l: Light, ng: vec3<f32>, w: vec3<f32>) -> vec3<f32> {
    let front = dot(ng, w) > 0.0;
    return select(vec3<f32>(0.0), l.emission.xyz, front || l.emission.w > 0.5);
}


#if HAS_ENVIRONMENT
// ---- The environment (crates/veach/src/scene/environment.rs): an equirectangular map, +Y
// up; the map's direction m = R_y(−rotation) d has u = 0.5 + atan2(m.x, −m.z) / 2π,
// v = acos(m.y) / π, (0, 0) at the top-left. Texel (i, j) of the map is at
// light.triangle + j·width + i: rgb radiance (with the strength), w the inclusive CDF of
// luminance within row j; the marginal CDF over rows is at texel emission.x, 4 words a texel.
// Each texel is constant over its cell, and sampling picks a cell by luminance × solid angle
// and a direction uniform in solid angle within it, so pdf_w = luminance · position.w
// (position.w = 1 / ∫ luminance dω).

const INV_TWO_PI: f32 = 0.15915494309189533577;

fn env_luminance(c: vec3<f32>) -> f32 {
    return dot(c, vec3<f32>(0.2126, 0.7152, 0.0722));
}

fn env_width(l: Light) -> u32 {
    return bitcast<u32>(l.direction.z);
}

fn env_height(l: Light) -> u32 {
    return bitcast<u32>(l.direction.w);
}

// Radiance arriving from world direction d and its solid-angle pdf (without the pick
// probability).
struct EnvLookup {
    le: vec3<f32>,
    pdf_w: f32,
}

fn env_lookup(l: Light, d: vec3<f32>) -> EnvLookup {
    let c = l.direction.x;
    let s = l.direction.y;
    let m = vec3<f32>(c * d.x - s * d.z, d.y, s * d.x + c * d.z);
    let u = 0.5 + atan2(m.x, -m.z) * INV_TWO_PI;
    // atan2 rather than acos: lavapipe's acos is off by ~1e-5 near ±0.5.
    let v = atan2(length(m.xz), m.y) * INV_PI;
    let w = env_width(l);
    let h = env_height(l);
    let i = min(u32(max(u, 0.0) * f32(w)), w - 1u);
    let j = min(u32(max(v, 0.0) * f32(h)), h - 1u);
    let le = bitcast<vec3<f32>>(shading_texel(l.triangle + j * w + i).xyz);
    return EnvLookup(le, env_luminance(le) * l.position.w);
}

// The first of n CDF values cdf(k) (k < n) above u, by binary search; `row` ≥ 0 reads row
// `row`'s conditional CDF (texel w components), else the marginal CDF (words).
fn env_cdf(l: Light, row: i32, k: u32) -> f32 {
    if row < 0 {
        return bitcast<f32>(shading_word(bitcast<u32>(l.emission.x), k));
    }
    return bitcast<f32>(shading_texel(l.triangle + u32(row) * env_width(l) + k).w);
}

fn env_search(l: Light, row: i32, n: u32, u: f32) -> u32 {
    var lo = 0u;
    var hi = n - 1u;
    while lo < hi {
        let mid = (lo + hi) / 2u;
        if env_cdf(l, row, mid) > u {
            hi = mid;
        } else {
            lo = mid + 1u;
        }
    }
    return lo;
}

// u rescaled to [0, 1) within the CDF interval of entry k.
fn env_remap(l: Light, row: i32, k: u32, u: f32) -> f32 {
    var lo = 0.0;
    if k > 0u {
        lo = env_cdf(l, row, k - 1u);
    }
    let hi = env_cdf(l, row, k);
    return clamp((u - lo) / max(hi - lo, 1e-30), 0.0, 0.99999994);
}

// A world direction towards the environment, its radiance and pdf (solid angle, without the
// pick probability; 0 where the map is black).
struct EnvSample {
    d: vec3<f32>,
    le: vec3<f32>,
    pdf_w: f32,
}

fn env_sample(l: Light, u: vec2<f32>) -> EnvSample {
    let w = env_width(l);
    let h = env_height(l);
    let j = env_search(l, -1, h, u.y);
    let uy = env_remap(l, -1, j, u.y);
    let i = env_search(l, i32(j), w, u.x);
    let ux = env_remap(l, i32(j), i, u.x);
    let t = shading_texel(l.triangle + j * w + i);
    let le = bitcast<vec3<f32>>(t.xyz);
    // Uniform in solid angle within the cell: φ uniform, cos θ uniform between the row's edges.
    let phi = 2.0 * PI * ((f32(i) + ux) / f32(w) - 0.5);
    let c0 = cos(PI * f32(j) / f32(h));
    let c1 = cos(PI * f32(j + 1u) / f32(h));
    let cos_t = mix(c0, c1, uy);
    let sin_t = sqrt(max(0.0, 1.0 - cos_t * cos_t));
    let m = vec3<f32>(sin_t * sin(phi), cos_t, -sin_t * cos(phi));
    let c = l.direction.x;
    let s = l.direction.y;
    let d = vec3<f32>(c * m.x + s * m.z, m.y, -s * m.x + c * m.z);
    return EnvSample(d, le, env_luminance(le) * l.position.w);
}

// The environment light (shading_info.environment is set when the scene has one).
fn environment_light() -> Light {
    return scene_light(shading_info.environment);
}
#endif

fn sample_light(index: u32, p: vec3<f32>, u: vec2<f32>) -> LightSample {
    let l = scene_light(index);
    var s: LightSample;
    s.valid = false;
    s.is_delta = true;
    s.pdf_w = l.pick_pdf;
    if l.kind == LIGHT_TRIANGLE {
        let v = triangle_positions(l.triangle);
        let p0 = v.p0;
        let p1 = v.p1;
        let p2 = v.p2;
        let b = sample_uniform_triangle(u);
        let q = b.x * p0 + b.y * p1 + b.z * p2;
        let ng = normalize(cross(p1 - p0, p2 - p0));
        let d = q - p;
        let dist2 = dot(d, d);
        if dist2 <= 0.0 {
            return s;
        }
        let dist = sqrt(dist2);
        let wi = d / dist;
        let cos_l = abs(dot(ng, wi));
        var le = triangle_emission(l, ng, -wi);
#if HAS_TEXTURES
        le *= emissive_texture_at(l.triangle, b.y, b.z);
#endif
        if cos_l <= 1e-7 || max(le.x, max(le.y, le.z)) <= 0.0 {
            return s;
        }
        s.wi = wi;
        s.dist = dist;
        s.li = le;
        s.pdf_w = l.pick_pdf * dist2 / (l.area * cos_l);
        s.emission_pdf_w = l.pick_pdf / l.area * cos_l * INV_PI * select(1.0, 0.5, l.emission.w > 0.5);
        s.cos_light = cos_l;
        s.point = q;
        s.n = select(-ng, ng, dot(ng, wi) < 0.0);
        s.is_delta = false;
        s.valid = true;
        return s;
    }
#if HAS_ENVIRONMENT
    if l.kind == LIGHT_ENVIRONMENT {
        let e = env_sample(l, u);
        s.wi = e.d;
        s.dist = F32_MAX;
        s.li = e.le;
        s.pdf_w = l.pick_pdf * e.pdf_w;
        s.point = p + s.wi * (4.0 * l.area + length(p - l.position.xyz));
        s.n = -e.d;
        s.emission_pdf_w = s.pdf_w / (PI * l.area * l.area);
        s.cos_light = 1.0;
        s.is_delta = false;
        s.valid = s.pdf_w > 0.0;
        return s;
    }
#endif
#if HAS_PUNCTUAL
    if l.kind == LIGHT_DIRECTIONAL {
        s.wi = -l.direction.xyz;
        s.dist = F32_MAX;
        s.li = l.emission.xyz;
        s.point = p + s.wi * (4.0 * l.area + length(p - l.position.xyz));
        s.n = l.direction.xyz;
        s.emission_pdf_w = l.pick_pdf / (PI * l.area * l.area);
        s.cos_light = 1.0;
        s.valid = true;
        return s;
    }
    // Point and spot lights.
    let d = l.position.xyz - p;
    let dist2 = dot(d, d);
    if dist2 <= 0.0 {
        return s;
    }
    let dist = sqrt(dist2);
    s.wi = d / dist;
    s.dist = dist;
    var li = l.emission.xyz;
    s.emission_pdf_w = l.pick_pdf * uniform_sphere_pdf();
    if l.kind == LIGHT_SPOT {
        li *= spot_falloff(l, dot(l.direction.xyz, -s.wi));
        s.emission_pdf_w = l.pick_pdf * uniform_cone_pdf(l.direction.w);
    }
    s.li = li;
    s.pdf_w = l.pick_pdf * dist2;
    s.cos_light = 1.0;
    s.point = l.position.xyz;
    s.n = -s.wi;
    s.valid = max(li.x, max(li.y, li.z)) > 0.0;
#endif
    return s;
}

// Solid-angle pdf (with the pick probability) with which sample_light would have produced the
// point `q` with geometric normal `ng` on triangle light `index`, seen from `p`.
fn light_pdf_w(index: u32, p: vec3<f32>, q: vec3<f32>, ng: vec3<f32>) -> f32 {
    let l = scene_light(index);
    let d = q - p;
    let dist2 = dot(d, d);
    let cos_l = abs(dot(ng, d)) / sqrt(max(dist2, 1e-30));
    return l.pick_pdf * dist2 / max(l.area * cos_l, 1e-30);
}

// Emission pdfs of a triangle light at a point with geometric normal ng, emitting along w
// (unit, away from the light): (direct_pdf_a, emission_pdf_w), both with the pick
// probability — the pdfs of light sampling (area measure) and of starting a light subpath
// there in that direction (area · solid angle), for bidirectional MIS at emission hits.
fn triangle_emission_pdfs(index: u32, ng: vec3<f32>, w: vec3<f32>) -> vec2<f32> {
    let l = scene_light(index);
    let a = l.pick_pdf / l.area;
    return vec2<f32>(a, a * abs(dot(ng, w)) * INV_PI * select(1.0, 0.5, l.emission.w > 0.5));
}

// A light subpath's first vertex and direction (SmallVCM's `Emit`): origin, unit direction,
// emitted quantity along it (radiance, or intensity), pdfs with the pick probability.
struct EmissionSample {
    origin: vec3<f32>,
    dir: vec3<f32>,
    le: vec3<f32>,
    // Pdf of this (point, direction): area × solid angle (area lights), solid angle (point,
    // spot), area of the disk (directional).
    emission_pdf_w: f32,
    // Pdf that light sampling picks this point (area measure; punctual: the pick probability).
    direct_pdf_a: f32,
    // |cos| between the direction and the light's normal (1 for punctual lights).
    cos_light: f32,
    // Geometric normal at the origin, on the emitting side (area lights), for offsetting.
    n: vec3<f32>,
    is_delta: bool,
    is_finite: bool,
    valid: bool,
}

// Where a light subpath of an infinitely far light (directional, environment) travelling along
// unit `d` starts: uniformly on a disk of the scene's bounding radius (l.area) centred on the
// bounding sphere's centre (l.position), facing d and pushed 2 radii back beyond the scene;
// its area pdf is 1 / (π r²).
fn infinite_light_origin(l: Light, d: vec3<f32>, u: vec2<f32>) -> vec3<f32> {
    let f = frame_from_normal(d);
    let disk = sample_uniform_disk_concentric(u) * l.area;
    return l.position.xyz - d * (2.0 * l.area) + f[0] * disk.x + f[1] * disk.y;
}

fn sample_emission(index: u32, u_pos: vec2<f32>, u_dir: vec2<f32>, u_side: f32) -> EmissionSample {
    let l = scene_light(index);
    var e: EmissionSample;
    e.valid = false;
    e.is_delta = l.kind != LIGHT_TRIANGLE;
    e.is_finite = l.kind != LIGHT_DIRECTIONAL && l.kind != LIGHT_ENVIRONMENT;
    e.cos_light = 1.0;
    e.direct_pdf_a = l.pick_pdf;
    if l.kind == LIGHT_TRIANGLE {
        let v = triangle_positions(l.triangle);
        let p0 = v.p0;
        let p1 = v.p1;
        let p2 = v.p2;
        let b = sample_uniform_triangle(u_pos);
        e.origin = b.x * p0 + b.y * p1 + b.z * p2;
        var ng = normalize(cross(p1 - p0, p2 - p0));
        let double_sided = l.emission.w > 0.5;
        if double_sided && u_side < 0.5 {
            ng = -ng;
        }
        let local = sample_cosine_hemisphere(u_dir);
        e.dir = to_world(frame_from_normal(ng), local);
        e.cos_light = local.z;
        e.n = ng;
        e.le = l.emission.xyz;
#if HAS_TEXTURES
        e.le *= emissive_texture_at(l.triangle, b.y, b.z);
#endif
        e.direct_pdf_a = l.pick_pdf / l.area;
        e.emission_pdf_w = e.direct_pdf_a * cosine_hemisphere_pdf(local.z) * select(1.0, 0.5, double_sided);
        e.valid = local.z > 1e-7;
        return e;
    }
#if HAS_ENVIRONMENT
    if l.kind == LIGHT_ENVIRONMENT {
        // A direction from the map; the subpath travels against it, from a disk of the scene's
        // bounding radius facing it, pushed back beyond the scene (as for directional lights).
        let s = env_sample(l, u_dir);
        let d = -s.d;
        e.origin = infinite_light_origin(l, d, u_pos);
        e.dir = d;
        e.n = d;
        e.le = s.le;
        e.is_delta = false;
        e.direct_pdf_a = l.pick_pdf * s.pdf_w;
        e.emission_pdf_w = e.direct_pdf_a / (PI * l.area * l.area);
        e.valid = s.pdf_w > 0.0;
        return e;
    }
#endif
#if HAS_PUNCTUAL
    if l.kind == LIGHT_DIRECTIONAL {
        // A disk of the scene's bounding radius, facing the light, pushed back beyond the scene.
        let d = l.direction.xyz;
        e.origin = infinite_light_origin(l, d, u_pos);
        e.dir = d;
        e.n = d;
        e.le = l.emission.xyz;
        e.emission_pdf_w = l.pick_pdf / (PI * l.area * l.area);
        e.valid = true;
        return e;
    }
    e.origin = l.position.xyz;
    e.n = vec3<f32>(0.0, 0.0, 1.0);
    if l.kind == LIGHT_SPOT {
        let local = sample_uniform_cone(u_dir, l.direction.w);
        e.dir = to_world(frame_from_normal(l.direction.xyz), local);
        e.le = l.emission.xyz * spot_falloff(l, local.z);
        e.emission_pdf_w = l.pick_pdf * uniform_cone_pdf(l.direction.w);
    } else {
        e.dir = sample_uniform_sphere(u_dir);
        e.le = l.emission.xyz;
        e.emission_pdf_w = l.pick_pdf * uniform_sphere_pdf();
    }
    e.valid = max(e.le.x, max(e.le.y, e.le.z)) > 0.0;
#endif
    return e;
}
