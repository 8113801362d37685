// The glTF 2.0 metallic-roughness BSDF (Appendix B) with KHR_materials_specular, _ior and
// _transmission, as docs/architecture.md, Conventions states it, with importance sampling.
//
//   f = metallic · f_metal + (1 − metallic) · ((1 − transmission) · f_opaque + transmission · f_glass)
//
//   f_metal  = F_s(base, 1; v·h) · S                                                 GGX, Schlick
//   f_opaque = (1 − max(F)) · base / π + F · S,   F = F_s(F0, F90; v·h)       KHR_materials_specular
//              F0 = min(((ior − 1)/(ior + 1))² · specularColor, 1) · specularFactor,
//              F90 = specularFactor
//   f_glass  = min(F_r(n·wo), F_r(n·wi)) · S  +  (1 − F_r(n·wo)) · base · δ(wi − refract(wo))
//   S        = D(h) G1(l) G1(v) / (4 |n·l| |n·v|)
//
// with α = roughness², h = normalize(wo + wi), D = GGX, G1 = Smith GGX in the separable
// (uncorrelated) form the specification prints, F_s(F0, F90; c) = F0 + (F90 − F0)(1 − c)⁵ and
// F_r the exact unpolarised Fresnel reflectance of a dielectric of relative ior η (not Schlick).
// α < BSDF_SMOOTH_ALPHA makes S a perfect mirror (delta): then metal, specular layer and glass
// reflect as mirrors, and smooth glass reflects with probability exactly F_r(n·wo).
// specularFactor 0 makes f_opaque exactly Lambert (F0 = F90 = 0, so F = 0).
//
// Choices made where the specification leaves room, stated so they are not mistaken for bugs:
// - Glass transmission is always smooth: roughness is treated as 0 for the transmitted lobe,
//   which is a delta lobe (a rough glTF BTDF would need a microfacet transmission model). Its
//   reflection keeps the roughness, with the Fresnel factor min(F_r(n·wo), F_r(n·wi)) instead of
//   the microfacet F_r(v·h): it is reciprocal, tends to F_r(n·wo) as α → 0 (the smooth
//   interface), and its albedo never exceeds the F_r(n·wo) that the transmission leaves over, so
//   rough glass never gains energy (with F_r(v·h) it did from inside, where microfacets tilted
//   past the critical angle reflect totally while the transmission still takes 1 − F_r(n·wo)).
// - Transmitted light is tinted by baseColor (KHR_materials_transmission); reflected is not.
// - The glass interface uses ior alone; specularFactor and specularColorFactor scale only the
//   opaque layer's F.
// - Thin-walled glass (params.w = 1, no KHR_materials_volume) is a slab of two parallel
//   interfaces with incoherent inter-reflection (pbrt-v4's ThinDielectricBxDF): it transmits
//   without bending (wi = −wo, no 1/η² scaling) and reflects R' = R + T²R/(1 − R²) = 2R/(1 + R),
//   R = F_r with η = ior from either side.
// - The glTF model is not energy conserving for dielectrics: the Lambert term is weighted by
//   1 − F(v·h), which does not account for all the energy the specular layer reflects at grazing
//   wo, so a white dielectric can reflect more than it receives there. Implemented as printed.
//
// Glass code is between `#if HAS_TRANSMISSION` and `#endif`: a kernel built for a scene
// without transmissive materials contains none of it (shader.rs), and its w_glass is 0. The
// GGX and mirror lobes are between `#if HAS_SPECULAR` and `#endif`: in a scene whose every
// material is Lambertian (metallic, specular factor and transmission 0: SceneFeatures) they
// have weight 0, and only the diffuse lobe's code is built (lavapipe runs both sides of every
// branch, so code skipped at run time still costs its time).
//
// Conventions (world space): n is the unit shading normal; wo and wi are unit vectors pointing
// away from the surface, on either side of n. Reflection lobes use n flipped to wo's side and
// are 0 when wi is on the other side; cosines are |n·w|. Glass refracts from the side wo is on:
// wo on the front of n (n·wo ≥ 0) is outside (η = ior), on the back inside (η = 1/ior), η being
// η_t/η_i. `mode` is the transported quantity: BSDF_RADIANCE (camera subpaths) scales refracted
// throughput by 1/η² (pbrt-v3 §16.1), BSDF_IMPORTANCE (light subpaths) does not. wo within
// BSDF_MIN_COS of the horizon gives f = 0, pdf 0 and failed samples.
#import material
#import sampling
#import math

// BsdfSample.flags: the sampled lobe is a delta lobe (pdf_w is then a discrete probability).
const BSDF_DELTA: u32 = 1u;
// BsdfSample.flags: wi is on the other side of the surface than wo.
const BSDF_TRANSMISSION: u32 = 2u;
// Transport modes.
const BSDF_RADIANCE: u32 = 0u;
const BSDF_IMPORTANCE: u32 = 1u;
// α below which GGX is treated as a perfect mirror (pbrt-v4's
// TrowbridgeReitzDistribution::EffectivelySmooth uses the same bound): roughness < ~0.0316.
const BSDF_SMOOTH_ALPHA: f32 = 1e-3;
// |n·wo| below which wo counts as on the horizon.
const BSDF_MIN_COS: f32 = 1e-6;

struct BsdfSample {
    // Sampled direction (unit, away from the surface); zero for a failed sample.
    wi: vec3<f32>,
    // f · |n·wi| / pdf_w; for a delta lobe, that lobe's f · |cos| / (its selection probability).
    weight: vec3<f32>,
    // Solid-angle pdf of wi (non-delta samples: bsdf_pdf(wi), every non-delta lobe included
    // with its selection probability); for a delta lobe the discrete probability of choosing it.
    // 0 marks a failed sample (weight 0).
    pdf_w: f32,
    // BSDF_DELTA | BSDF_TRANSMISSION.
    flags: u32,
    // The factor that `weight` includes for radiance transport (BSDF_RADIANCE): 1/η² for a
    // refraction through a solid (not thin-walled) interface, 1 for every other sample and in
    // BSDF_IMPORTANCE mode. Russian roulette divides it back out (path.wgsl).
    radiance_scale: f32,
}

// The material's parameters, clamped and combined into lobe weights.
struct BsdfParams {
    base: vec3<f32>,
    alpha: f32,
    // F0 and F90 of the opaque dielectric's specular layer (KHR_materials_specular).
    spec_f0: vec3<f32>,
    spec_f90: f32,
    // Mixture weights: metallic, (1 − metallic)(1 − transmission), (1 − metallic) transmission.
    w_metal: f32,
    w_opaque: f32,
    w_glass: f32,
    ior: f32,
    thin: bool,
    is_smooth: bool,
}

fn bsdf_params(m: Material) -> BsdfParams {
    var p: BsdfParams;
    p.base = max(m.base_color.rgb, vec3<f32>(0.0));
    let metallic = clamp(m.base_color.w, 0.0, 1.0);
#if HAS_TRANSMISSION
    let transmission = clamp(m.params.z, 0.0, 1.0);
#else
    let transmission = 0.0;
#endif
    let roughness = clamp(m.params.x, 0.0, 1.0);
    p.alpha = roughness * roughness;
    p.is_smooth = p.alpha < BSDF_SMOOTH_ALPHA;
    p.ior = max(m.params.y, 1.0);
    p.thin = m.params.w > 0.5;
    let spec_factor = clamp(m.specular.w, 0.0, 1.0);
    let r = (p.ior - 1.0) / (p.ior + 1.0);
    p.spec_f0 = min(r * r * max(m.specular.rgb, vec3<f32>(0.0)), vec3<f32>(1.0)) * spec_factor;
    p.spec_f90 = spec_factor;
    p.w_metal = metallic;
    p.w_opaque = (1.0 - metallic) * (1.0 - transmission);
    p.w_glass = (1.0 - metallic) * transmission;
    return p;
}

fn max3(v: vec3<f32>) -> f32 {
    return max(v.x, max(v.y, v.z));
}

fn avg3(v: vec3<f32>) -> f32 {
    return (v.x + v.y + v.z) * (1.0 / 3.0);
}

// Schlick's Fresnel approximation F0 + (F90 − F0)(1 − c)⁵.
fn fresnel_schlick(f0: vec3<f32>, f90: f32, c: f32) -> vec3<f32> {
    let m = clamp(1.0 - c, 0.0, 1.0);
    let m2 = m * m;
    return f0 + (vec3<f32>(f90) - f0) * (m2 * m2 * m);
}

// Exact unpolarised Fresnel reflectance of a dielectric interface (pbrt-v4 FrDielectric):
// cos_i = cosine of the incident direction with the normal on its side (≥ 0), eta = η_t / η_i.
// Returns 1 under total internal reflection.
fn fresnel_dielectric(cos_i: f32, eta: f32) -> f32 {
    let c = clamp(cos_i, 0.0, 1.0);
    let sin2_i = max(0.0, 1.0 - c * c);
    let sin2_t = sin2_i / (eta * eta);
    if sin2_t >= 1.0 {
        return 1.0;
    }
    let cos_t = sqrt(max(0.0, 1.0 - sin2_t));
    let r_parl = (eta * c - cos_t) / max(eta * c + cos_t, 1e-30);
    let r_perp = (c - eta * cos_t) / max(c + eta * cos_t, 1e-30);
    return clamp(0.5 * (r_parl * r_parl + r_perp * r_perp), 0.0, 1.0);
}

// Reflectance of the glass interface seen from wo (cos_o ≥ 0 with the normal on wo's side;
// outside = wo on the front of the geometric orientation of n).
fn glass_reflectance(p: BsdfParams, cos_o: f32, outside: bool) -> f32 {
#if HAS_TRANSMISSION
    if p.thin {
        let r = fresnel_dielectric(cos_o, p.ior);
        return 2.0 * r / (1.0 + r);
    }
    let eta = select(1.0 / p.ior, p.ior, outside);
    return fresnel_dielectric(cos_o, eta);
#else
    return 0.0;
#endif
}

// Lobe selection probabilities. The glass interface as a whole gets probability proportional to
// its weight times its albedo estimate F_r + (1 − F_r)·avg(base), then splits it F_r : (1 − F_r)
// between its reflection and its transmission (F_r at n·wo), so that smooth glass reflects with
// probability exactly F_r.
struct LobeProbs {
    metal: f32,
    spec: f32,
    diffuse: f32,
    glass_r: f32,
    glass_t: f32,
}

// Lobe selection probabilities at |n·wo| = cos_o, proportional to each lobe's mixture weight
// times an estimate of its albedo (Fresnel at n·wo), the albedo floored at 0.02 so that no lobe
// that is on gets probability 0 (the split of glass between reflection and transmission is the
// exception: it is exactly F_r, which is 0 or 1 only where a side is off). Sums to 1.
fn bsdf_lobe_probs(p: BsdfParams, cos_o: f32, fr_glass: f32) -> LobeProbs {
    let floor_albedo = 0.02;
    let e_metal = p.w_metal * max(avg3(fresnel_schlick(p.base, 1.0, cos_o)), floor_albedo);
    let fs = max3(fresnel_schlick(p.spec_f0, p.spec_f90, cos_o));
    let e_spec = select(0.0, p.w_opaque * max(fs, floor_albedo), p.spec_f90 > 0.0);
    let e_diff = p.w_opaque * max((1.0 - fs) * avg3(p.base), floor_albedo);
    let e_glass = p.w_glass * max(fr_glass + (1.0 - fr_glass) * avg3(p.base), floor_albedo);
    let total = e_metal + e_spec + e_diff + e_glass;
    if !(total > 0.0) {
        return LobeProbs(0.0, 0.0, 1.0, 0.0, 0.0);
    }
    let g = e_glass / total;
    return LobeProbs(e_metal / total, e_spec / total, e_diff / total, g * fr_glass,
        g * (1.0 - fr_glass));
}

// The side and frame quantities of wo shared by eval, pdf and sample.
struct BsdfSide {
    // n flipped to wo's side.
    nf: vec3<f32>,
    // |n·wo|.
    cos_o: f32,
    // wo on the front of n (outside a refracting solid).
    outside: bool,
    // Reflectance of the glass interface at cos_o.
    fr_glass: f32,
}

fn bsdf_side(p: BsdfParams, n: vec3<f32>, wo: vec3<f32>) -> BsdfSide {
    let c = dot(n, wo);
    let outside = c >= 0.0;
    let cos_o = abs(c);
    return BsdfSide(select(-n, n, outside), cos_o, outside, glass_reflectance(p, cos_o, outside));
}

// True when the rough (GGX) reflection lobes are evaluated: the surface is not smooth and a
// metal, opaque-specular or glass lobe is on.
fn has_ggx(p: BsdfParams) -> bool {
    return !p.is_smooth
        && (p.w_metal > 0.0 || (p.w_opaque > 0.0 && p.spec_f90 > 0.0) || p.w_glass > 0.0);
}

// f (rgb, no cosine) and pdf_w (a) of the non-delta lobes for (wo, wi). Reflection only: 0
// when wi is not on wo's side. `mode` is unused (no non-delta lobe transmits).
fn bsdf_eval_pdf(m: Material, n: vec3<f32>, wo: vec3<f32>, wi: vec3<f32>, mode: u32) -> vec4<f32> {
    let p = bsdf_params(m);
    if !(abs(dot(n, wo)) >= BSDF_MIN_COS) {
        return vec4<f32>(0.0);
    }
    let side = bsdf_side(p, n, wo);
    let nf = side.nf;
    let cos_o = side.cos_o;
    let cos_i = dot(nf, wi);
    if !(cos_i > 0.0) {
        return vec4<f32>(0.0);
    }
    let probs = bsdf_lobe_probs(p, cos_o, side.fr_glass);
    // Half vector: wo and wi are both above the horizon of nf, so |wo + wi| > 0.
    let hv = wo + wi;
    let h = hv * inverseSqrt(max(dot(hv, hv), 1e-30));
    let v_h = clamp(dot(wo, h), 0.0, 1.0);
    var f = vec3<f32>(0.0);
    var pdf = 0.0;
#if HAS_SPECULAR
    if has_ggx(p) {
        let cos_h = dot(nf, h);
        let nxh = cross(nf, h);
        let d = ggx_d_cs(cos_h * cos_h, dot(nxh, nxh), p.alpha);
        let g1o = ggx_g1_over_cos(cos_o, p.alpha);
        let g1i = ggx_g1_over_cos(cos_i, p.alpha);
        // D G1(l) G1(v) / (4 |n·l| |n·v|), written with G1/cos (finite at the horizon).
        let spec = 0.25 * d * g1o * g1i;
        let refl_pdf = ggx_vndf_reflect_pdf(d, cos_o, p.alpha);
        if p.w_metal > 0.0 {
            f += p.w_metal * fresnel_schlick(p.base, 1.0, v_h) * spec;
            pdf += probs.metal * refl_pdf;
        }
        if p.w_opaque > 0.0 && p.spec_f90 > 0.0 {
            f += p.w_opaque * fresnel_schlick(p.spec_f0, p.spec_f90, v_h) * spec;
            pdf += probs.spec * refl_pdf;
        }
#if HAS_TRANSMISSION
        if p.w_glass > 0.0 {
            // min(F_r(n·wo), F_r(n·wi)): symmetric, the smooth limit F_r(n·wo) as α → 0, and
            // never more than the F_r(n·wo) the transmission leaves over (see the header).
            let fr = min(side.fr_glass, glass_reflectance(p, cos_i, side.outside));
            f += vec3<f32>(p.w_glass * fr * spec);
            pdf += probs.glass_r * refl_pdf;
        }
#endif
    }
#endif
    if p.w_opaque > 0.0 {
        let fd = max3(fresnel_schlick(p.spec_f0, p.spec_f90, v_h));
        f += p.w_opaque * (1.0 - fd) * p.base * INV_PI;
        pdf += probs.diffuse * cosine_hemisphere_pdf(cos_i);
    }
    return vec4<f32>(f, pdf);
}

// f of the non-delta lobes (no cosine factor).
fn bsdf_eval(m: Material, n: vec3<f32>, wo: vec3<f32>, wi: vec3<f32>, mode: u32) -> vec3<f32> {
    return bsdf_eval_pdf(m, n, wo, wi, mode).rgb;
}

// Solid-angle pdf with which bsdf_sample produces wi through a non-delta lobe (lobe selection
// probabilities included). Integrates over the sphere to 1 minus the delta lobes' selection
// probabilities minus the mass of VNDF samples reflected below the horizon.
fn bsdf_pdf(m: Material, n: vec3<f32>, wo: vec3<f32>, wi: vec3<f32>) -> f32 {
    return bsdf_eval_pdf(m, n, wo, wi, BSDF_RADIANCE).a;
}

fn bsdf_failed() -> BsdfSample {
    return BsdfSample(vec3<f32>(0.0), vec3<f32>(0.0), 0.0, 0u, 1.0);
}

// Samples wi for wo: u.z chooses a lobe by bsdf_lobe_probs (metal, specular, diffuse, glass
// reflection, glass transmission, in that order along [0, 1)), u.xy drive its warp.
fn bsdf_sample(m: Material, n: vec3<f32>, wo: vec3<f32>, u: vec3<f32>, mode: u32) -> BsdfSample {
    let p = bsdf_params(m);
    if !(abs(dot(n, wo)) >= BSDF_MIN_COS) {
        return bsdf_failed();
    }
    let side = bsdf_side(p, n, wo);
    let nf = side.nf;
    let cos_o = side.cos_o;
    let probs = bsdf_lobe_probs(p, cos_o, side.fr_glass);
    // Lobe choice: 0 metal, 1 specular, 2 diffuse, 3 glass reflection, 4 glass transmission.
    // Rounding can leave u.z above the last cumulative sum: it then goes to the last lobe with
    // non-zero probability.
    let pr = array<f32, 5>(probs.metal, probs.spec, probs.diffuse, probs.glass_r, probs.glass_t);
    var lobe = 0u;
    var last_on = 0u;
    var cdf = 0.0;
    var found = false;
    for (var k = 0u; k < 5u; k++) {
        if pr[k] > 0.0 {
            last_on = k;
            cdf += pr[k];
            if !found && u.z < cdf {
                lobe = k;
                found = true;
            }
        }
    }
    if !found {
        lobe = last_on;
    }
    let prob = pr[lobe];
    let mirror = 2.0 * cos_o * nf - wo;
#if HAS_TRANSMISSION
    if lobe == 4u {
        // Glass transmission: a smooth interface whatever the roughness (delta).
        var wi: vec3<f32>;
        var scale = 1.0;
        if p.thin {
            wi = -wo;
        } else {
            // Snell: wi = −wo/η + (cos_o/η − cos_t) nf, η = η_t/η_i (pbrt-v4 Refract).
            let eta = select(1.0 / p.ior, p.ior, side.outside);
            let sin2_t = max(0.0, 1.0 - cos_o * cos_o) / (eta * eta);
            if sin2_t >= 1.0 {
                return bsdf_failed();
            }
            let cos_t = sqrt(1.0 - sin2_t);
            wi = normalize(-wo / eta + (cos_o / eta - cos_t) * nf);
            if mode == BSDF_RADIANCE {
                scale = 1.0 / (eta * eta);
            }
        }
        // f·|cos| / prob = w_glass (1 − F_r) base scale / prob.
        let weight = p.w_glass * (1.0 - side.fr_glass) * p.base * (scale / prob);
        return BsdfSample(wi, weight, prob, BSDF_DELTA | BSDF_TRANSMISSION, scale);
    }
#endif
#if HAS_SPECULAR
    if p.is_smooth && lobe != 2u {
        // Perfect mirror of the metal, specular or glass lobe.
        var fr: vec3<f32>;
        var w: f32;
        if lobe == 0u {
            fr = fresnel_schlick(p.base, 1.0, cos_o);
            w = p.w_metal;
        } else if lobe == 1u {
            fr = fresnel_schlick(p.spec_f0, p.spec_f90, cos_o);
            w = p.w_opaque;
        } else {
            fr = vec3<f32>(side.fr_glass);
            w = p.w_glass;
        }
        return BsdfSample(normalize(mirror), w * fr / prob, prob, BSDF_DELTA, 1.0);
    }
#endif
    let frame = frame_from_normal(nf);
    var wi: vec3<f32>;
    if lobe == 2u {
        wi = to_world(frame, sample_cosine_hemisphere(u.xy));
    }
#if HAS_SPECULAR
    else {
        let wo_l = to_local(frame, wo);
        let h = ggx_sample_vndf(wo_l, p.alpha, u.xy);
        let wi_l = 2.0 * dot(wo_l, h) * h - wo_l;
        if !(wi_l.z > 0.0) {
            return bsdf_failed();
        }
        wi = to_world(frame, wi_l);
    }
#endif
    wi = normalize(wi);
    let fp = bsdf_eval_pdf(m, n, wo, wi, mode);
    let cos_i = dot(nf, wi);
    if !(fp.a > 0.0) || !(cos_i > 0.0) {
        return bsdf_failed();
    }
    let weight = fp.rgb * (cos_i / fp.a);
    if is_non_finite3(weight) || is_non_finite(fp.a) {
        return bsdf_failed();
    }
    return BsdfSample(wi, weight, fp.a, 0u, 1.0);
}

// True if the material has at least one non-delta lobe.
fn bsdf_has_non_delta(m: Material) -> bool {
    let p = bsdf_params(m);
    return has_ggx(p) || p.w_opaque > 0.0;
}

// Every lobe that is on is a delta lobe (mirror metal, smooth glass with transmission 1, ...):
// bsdf_eval and bsdf_pdf are 0 everywhere.
fn bsdf_is_delta(m: Material) -> bool {
    return !bsdf_has_non_delta(m);
}

// At least one lobe that is on is a delta lobe (a mirror, or any glass: its transmission is
// always delta).
fn bsdf_has_delta(m: Material) -> bool {
    let p = bsdf_params(m);
    return (p.is_smooth && (p.w_metal > 0.0 || (p.w_opaque > 0.0 && p.spec_f90 > 0.0)))
        || p.w_glass > 0.0;
}

// Probability that bsdf_sample chooses a delta lobe for wo: the glass transmission, and on a
// smooth surface the mirrors of the metal, specular and glass lobes (0 on the horizon, where
// every sample fails). A caller that splits its estimate between the delta and the non-delta
// lobes by bsdf_sample's own choice divides the non-delta part by 1 minus this.
fn bsdf_delta_probability(m: Material, n: vec3<f32>, wo: vec3<f32>) -> f32 {
    let p = bsdf_params(m);
    if !(abs(dot(n, wo)) >= BSDF_MIN_COS) {
        return 0.0;
    }
    let side = bsdf_side(p, n, wo);
    let probs = bsdf_lobe_probs(p, side.cos_o, side.fr_glass);
    var d = probs.glass_t;
    if p.is_smooth {
        d += probs.metal + probs.spec + probs.glass_r;
    }
    return d;
}
