// Sampling routines: an orthonormal frame around a normal, warps from the unit square to the
// hemisphere, sphere, cone and triangle, and GGX visible-normal sampling. Every warp states the
// density it samples and its measure: pdf_w is per unit solid angle (sr⁻¹), pdf_a per unit
// area. Local directions have the normal along +z.
#import math

// An orthonormal basis (t, b, n) as the columns of a matrix, by Duff et al., "Building an
// Orthonormal Basis, Revisited" (JCGT 6(1), 2017), listing 3: branchless, continuous except
// across n.z = 0. world = frame * local, local = world * frame (the transpose).
fn frame_from_normal(n: vec3<f32>) -> mat3x3<f32> {
    let s = select(-1.0, 1.0, n.z >= 0.0);
    let a = -1.0 / (s + n.z);
    let b = n.x * n.y * a;
    let t = vec3<f32>(1.0 + s * n.x * n.x * a, s * b, -s * n.x);
    let bt = vec3<f32>(b, s + n.y * n.y * a, -n.y);
    return mat3x3<f32>(t, bt, n);
}

fn to_local(frame: mat3x3<f32>, w: vec3<f32>) -> vec3<f32> {
    return w * frame;
}

fn to_world(frame: mat3x3<f32>, v: vec3<f32>) -> vec3<f32> {
    return frame * v;
}

// Uniform on the unit disk by Shirley & Chiu's concentric map ("A Low Distortion Map Between
// Disk and Square", 1997), in pbrt-v4's form. pdf_a = 1/π.
fn sample_uniform_disk_concentric(u: vec2<f32>) -> vec2<f32> {
    let o = 2.0 * u - vec2<f32>(1.0);
    if o.x == 0.0 && o.y == 0.0 {
        return vec2<f32>(0.0);
    }
    var r: f32;
    var theta: f32;
    if abs(o.x) > abs(o.y) {
        r = o.x;
        theta = (PI / 4.0) * (o.y / o.x);
    } else {
        r = o.y;
        theta = PI / 2.0 - (PI / 4.0) * (o.x / o.y);
    }
    return r * vec2<f32>(cos(theta), sin(theta));
}

// Cosine-weighted hemisphere around +z (Malley's method: the concentric disk lifted to the
// hemisphere). pdf_w = cos θ / π (cosine_hemisphere_pdf).
fn sample_cosine_hemisphere(u: vec2<f32>) -> vec3<f32> {
    let d = sample_uniform_disk_concentric(u);
    let z = sqrt(max(0.0, 1.0 - dot(d, d)));
    return vec3<f32>(d, z);
}

// pdf_w of sample_cosine_hemisphere for a direction with cos θ = cos_theta (0 below).
fn cosine_hemisphere_pdf(cos_theta: f32) -> f32 {
    return max(cos_theta, 0.0) * INV_PI;
}

// Uniform on the unit sphere. pdf_w = 1 / (4π).
fn sample_uniform_sphere(u: vec2<f32>) -> vec3<f32> {
    let z = 1.0 - 2.0 * u.x;
    let r = sqrt(max(0.0, 1.0 - z * z));
    let phi = 2.0 * PI * u.y;
    return vec3<f32>(r * cos(phi), r * sin(phi), z);
}

fn uniform_sphere_pdf() -> f32 {
    return 0.25 * INV_PI;
}

// Uniform on the hemisphere around +z. pdf_w = 1 / (2π).
fn sample_uniform_hemisphere(u: vec2<f32>) -> vec3<f32> {
    let z = u.x;
    let r = sqrt(max(0.0, 1.0 - z * z));
    let phi = 2.0 * PI * u.y;
    return vec3<f32>(r * cos(phi), r * sin(phi), z);
}

fn uniform_hemisphere_pdf() -> f32 {
    return 0.5 * INV_PI;
}

// Uniform in the cone around +z of half-angle θmax, cos θmax = cos_max < 1.
// pdf_w = 1 / (2π (1 − cos θmax)) (uniform_cone_pdf).
fn sample_uniform_cone(u: vec2<f32>, cos_max: f32) -> vec3<f32> {
    let z = (1.0 - u.x) + u.x * cos_max;
    let r = sqrt(max(0.0, 1.0 - z * z));
    let phi = 2.0 * PI * u.y;
    return vec3<f32>(r * cos(phi), r * sin(phi), z);
}

fn uniform_cone_pdf(cos_max: f32) -> f32 {
    return 1.0 / max(2.0 * PI * (1.0 - cos_max), 1e-30);
}

// Uniform on a triangle: barycentrics (b0, b1, b2) of the sampled point, by Heitz's
// low-distortion square-to-triangle map ("A Low-Distortion Map Between Triangle and Square",
// 2019), as pbrt-v4's SampleUniformTriangle. pdf_a = 1 / area.
fn sample_uniform_triangle(u: vec2<f32>) -> vec3<f32> {
    var b0: f32;
    var b1: f32;
    if u.x < u.y {
        b0 = u.x / 2.0;
        b1 = u.y - b0;
    } else {
        b1 = u.y / 2.0;
        b0 = u.x - b1;
    }
    return vec3<f32>(b0, b1, 1.0 - b0 - b1);
}

// ---- GGX (Trowbridge–Reitz), isotropic α ----

// The GGX normal distribution D(h) for a unit local half vector h (z = normal), written with
// sin²θ = x² + y² so that it stays accurate for small α (1 − cos²θ would cancel):
//   D = α² / (π (sin²θ + α² cos²θ)²)   (Walter et al. 2007, eq. 33), per sr of h.
fn ggx_d(h: vec3<f32>, alpha: f32) -> f32 {
    if h.z <= 0.0 {
        return 0.0;
    }
    let a2 = alpha * alpha;
    let s2 = h.x * h.x + h.y * h.y;
    let den = s2 + a2 * h.z * h.z;
    return a2 / max(PI * den * den, 1e-30);
}

// The same D from cos²θ and sin²θ computed by the caller (e.g. sin²θ = |n × h|²).
fn ggx_d_cs(cos2: f32, sin2: f32, alpha: f32) -> f32 {
    let a2 = alpha * alpha;
    let den = sin2 + a2 * cos2;
    return a2 / max(PI * den * den, 1e-30);
}

// Smith's masking G1(v) for GGX divided by cos θv = |c| (finite at the horizon):
//   G1(v) / cos θv = 2 / (cos θv + sqrt(α² + (1 − α²) cos² θv)).
fn ggx_g1_over_cos(c: f32, alpha: f32) -> f32 {
    let a2 = alpha * alpha;
    let ac = abs(c);
    return 2.0 / max(ac + sqrt(a2 + (1.0 - a2) * ac * ac), 1e-30);
}

// Smith's masking G1(v) for GGX (glTF 2.0 Appendix B's separable form takes G1(l)·G1(v)).
fn ggx_g1(c: f32, alpha: f32) -> f32 {
    return abs(c) * ggx_g1_over_cos(c, alpha);
}

// Samples a visible normal of GGX seen from the local direction v (v.z ≥ 0), by Heitz,
// "Sampling the GGX Distribution of Visible Normals" (JCGT 7(4), 2018), listing 1, isotropic
// α. The density of h is D_v(h) = G1(v) max(0, v·h) D(h) / cos θv; the reflected direction
// wi = reflect(−v, h) then has (ggx_vndf_reflect_pdf)
//   pdf_w(wi) = D_v(h) / (4 v·h) = D(h) G1(v) / (4 cos θv).
fn ggx_sample_vndf(v: vec3<f32>, alpha: f32, u: vec2<f32>) -> vec3<f32> {
    // The hemisphere configuration: stretch v to α = 1.
    let vh = normalize(vec3<f32>(alpha * v.x, alpha * v.y, max(v.z, 0.0)));
    let lensq = vh.x * vh.x + vh.y * vh.y;
    let t1 = select(vec3<f32>(1.0, 0.0, 0.0), vec3<f32>(-vh.y, vh.x, 0.0) * inverseSqrt(lensq),
        lensq > 0.0);
    let t2 = cross(vh, t1);
    // A uniform point on the disk, projected onto the visible half.
    let r = sqrt(u.x);
    let phi = 2.0 * PI * u.y;
    let p1 = r * cos(phi);
    let s = 0.5 * (1.0 + vh.z);
    let p2 = (1.0 - s) * sqrt(max(0.0, 1.0 - p1 * p1)) + s * (r * sin(phi));
    let nh = p1 * t1 + p2 * t2 + sqrt(max(0.0, 1.0 - p1 * p1 - p2 * p2)) * vh;
    // Unstretch back to the ellipsoid configuration.
    return normalize(vec3<f32>(alpha * nh.x, alpha * nh.y, max(0.0, nh.z)));
}

// pdf_w of the direction reflected about a VNDF-sampled h (see ggx_sample_vndf), from
// D(h) and cos θv: D(h) G1(v) / (4 cos θv).
fn ggx_vndf_reflect_pdf(d: f32, cos_v: f32, alpha: f32) -> f32 {
    return 0.25 * d * ggx_g1_over_cos(cos_v, alpha);
}
