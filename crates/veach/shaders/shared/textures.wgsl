// Textures, vertex attributes and alpha (crates/veach/src/scene/texture.rs), in sections of the
// shading texture (scene.wgsl) that only a scene with textures, vertex colours or alpha has:
//   attributes + 3v:        vertex v's (uv0, uv1), tangent (xyz, w the bitangent sign; 0: none),
//                           colour (rgba);
//   material_textures + m:  material m's (first slot record, slot mask | alpha mode << 8,
//                           alpha cutoff, baseColorFactor alpha);
//   slot records, 2 texels: (texture | flags << 24, scale, T00, T01), (T02, T10, T11, T12) with
//                           flags: bit 0 TEXCOORD_1, bits 1-2 wrap s, 3-4 wrap t, 5 nearest,
//                           6 sRGB, and uv' = T · (u, v, 1) (KHR_texture_transform);
//   textures + i:           texture i's (first texel of its pixels, width, height): RGBA8
//                           pixels, 4 per texel (shading_word), row-major from the top.
// Filtering and wrapping are done here, as glTF defines them: UV (0, 0) is the top-left corner
// of the first texel, texel centres at (i + 0.5) / width; sRGB is decoded before filtering.
// Mirrors gpu::scene_buffers::texture_texels.
#import scene

const TEX_BASE_COLOR: u32 = 0u;
const TEX_METALLIC_ROUGHNESS: u32 = 1u;
const TEX_NORMAL: u32 = 2u;
const TEX_EMISSIVE: u32 = 3u;
const TEX_TRANSMISSION: u32 = 4u;
const TEX_SPECULAR: u32 = 5u;
const TEX_SPECULAR_COLOR: u32 = 6u;

const ALPHA_OPAQUE: u32 = 0u;
const ALPHA_MASK: u32 = 1u;
const ALPHA_BLEND: u32 = 2u;
// Set on a BVH triangle's index (v0.w) whose material is alpha-tested.
const ALPHA_TESTED: u32 = 0x80000000u;

const WRAP_REPEAT: u32 = 0u;
const WRAP_MIRRORED_REPEAT: u32 = 1u;
const WRAP_CLAMP_TO_EDGE: u32 = 2u;

struct VertexData {
    uv0: vec2<f32>,
    uv1: vec2<f32>,
    color: vec4<f32>,
}

// The attributes at barycentrics (b1, b2) of the triangle whose shading texel (vertex indices,
// material: scene_triangle) is `tri`: texture coordinates and colour.
fn triangle_attributes(tri: vec4<u32>, b1: f32, b2: f32) -> VertexData {
    let b0 = 1.0 - b1 - b2;
    let a = shading_info.attributes;
    let uv = b0 * bitcast<vec4<f32>>(shading_texel(a + 3u * tri.x))
        + b1 * bitcast<vec4<f32>>(shading_texel(a + 3u * tri.y))
        + b2 * bitcast<vec4<f32>>(shading_texel(a + 3u * tri.z));
    let c = b0 * bitcast<vec4<f32>>(shading_texel(a + 3u * tri.x + 2u))
        + b1 * bitcast<vec4<f32>>(shading_texel(a + 3u * tri.y + 2u))
        + b2 * bitcast<vec4<f32>>(shading_texel(a + 3u * tri.z + 2u));
    return VertexData(uv.xy, uv.zw, c);
}

// The interpolated tangent there (xyz), with the first vertex's bitangent sign (w; MikkTSpace
// gives a triangle's corners one): read only where a normal texture needs it.
fn triangle_tangent(tri: vec4<u32>, b1: f32, b2: f32) -> vec4<f32> {
    let a = shading_info.attributes;
    let t0 = bitcast<vec4<f32>>(shading_texel(a + 3u * tri.x + 1u));
    let t1 = bitcast<vec4<f32>>(shading_texel(a + 3u * tri.y + 1u));
    let t2 = bitcast<vec4<f32>>(shading_texel(a + 3u * tri.z + 1u));
    return vec4<f32>((1.0 - b1 - b2) * t0.xyz + b1 * t1.xyz + b2 * t2.xyz, t0.w);
}

struct MaterialTextures {
    slots: u32,
    mask: u32,
    alpha_mode: u32,
    cutoff: f32,
    alpha: f32,
}

fn material_textures(m: u32) -> MaterialTextures {
    let t = shading_texel(shading_info.material_textures + m);
    return MaterialTextures(t.x, t.y & 0xffu, t.y >> 8u, bitcast<f32>(t.z), bitcast<f32>(t.w));
}

fn has_slot(mt: MaterialTextures, k: u32) -> bool {
    return (mt.mask & (1u << k)) != 0u;
}

// The texel of slot k's record (present slots are packed in slot order).
fn slot_record(mt: MaterialTextures, k: u32) -> u32 {
    return mt.slots + 2u * countOneBits(mt.mask & ((1u << k) - 1u));
}

fn srgb_decode(c: vec3<f32>) -> vec3<f32> {
    return select(pow((c + 0.055) / 1.055, vec3<f32>(2.4)), c / 12.92, c <= vec3<f32>(0.04045));
}

fn wrap_coord(i: i32, n: u32, mode: u32) -> u32 {
    let ni = i32(n);
    if mode == WRAP_CLAMP_TO_EDGE {
        return u32(clamp(i, 0, ni - 1));
    }
    if mode == WRAP_MIRRORED_REPEAT {
        let m = ((i % (2 * ni)) + 2 * ni) % (2 * ni);
        return u32(select(2 * ni - 1 - m, m, m < ni));
    }
    return u32(((i % ni) + ni) % ni);
}

// Texel (x, y) of the texture whose pixels start at texel `start`, `width` wide.
fn texture_texel(start: u32, width: u32, x: u32, y: u32, srgb: bool) -> vec4<f32> {
    let c = unpack4x8unorm(shading_word(start, y * width + x));
    if srgb {
        return vec4<f32>(srgb_decode(c.rgb), c.a);
    }
    return c;
}

// The value of the slot whose record is at texel `rec`, at the point with attributes `a`.
fn texture_sample(rec: u32, a: VertexData) -> vec4<f32> {
    let r0 = shading_texel(rec);
    let r1 = bitcast<vec4<f32>>(shading_texel(rec + 1u));
    let flags = r0.x >> 24u;
    let uv = select(a.uv0, a.uv1, (flags & 1u) != 0u);
    let u = bitcast<f32>(r0.z) * uv.x + bitcast<f32>(r0.w) * uv.y + r1.x;
    let v = r1.y * uv.x + r1.z * uv.y + r1.w;
    let desc = shading_texel(shading_info.textures + (r0.x & 0xffffffu));
    let w = desc.y;
    let h = desc.z;
    let ws = (flags >> 1u) & 3u;
    let wt = (flags >> 3u) & 3u;
    let srgb = (flags & 64u) != 0u;
    // Far outside [0, 1] only the wrapped position matters; the clamp keeps i32 in range.
    let s = clamp(u * f32(w), -1e9, 1e9);
    let t = clamp(v * f32(h), -1e9, 1e9);
    if (flags & 32u) != 0u {
        let x = wrap_coord(i32(floor(s)), w, ws);
        let y = wrap_coord(i32(floor(t)), h, wt);
        return texture_texel(desc.x, w, x, y, srgb);
    }
    let fs = s - 0.5;
    let ft = t - 0.5;
    let i0 = floor(fs);
    let j0 = floor(ft);
    let fx = fs - i0;
    let fy = ft - j0;
    let x0 = wrap_coord(i32(i0), w, ws);
    let x1 = wrap_coord(i32(i0) + 1, w, ws);
    let y0 = wrap_coord(i32(j0), h, wt);
    let y1 = wrap_coord(i32(j0) + 1, h, wt);
    let top = mix(texture_texel(desc.x, w, x0, y0, srgb), texture_texel(desc.x, w, x1, y0, srgb), fx);
    let bottom = mix(texture_texel(desc.x, w, x0, y1, srgb), texture_texel(desc.x, w, x1, y1, srgb), fx);
    return mix(top, bottom, fy);
}

// A material as it is at a point (barycentrics b1, b2) of the triangle whose shading texel is
// `tri` (vertex indices, material): its factors times its textures and the vertex colour, and
// the shading normal `ns` (unit, unflipped) bent by its normal texture.
struct TexturedMaterial {
    m: Material,
    ns: vec3<f32>,
}

fn textured_material(base: Material, tri: vec4<u32>, b1: f32, b2: f32, ns: vec3<f32>) -> TexturedMaterial {
    var m = base;
    var n = ns;
    let mt = material_textures(tri.w);
    let a = triangle_attributes(tri, b1, b2);
    m.base_color = vec4<f32>(m.base_color.rgb * a.color.rgb, m.base_color.w);
    if mt.mask == 0u {
        return TexturedMaterial(m, n);
    }
    if has_slot(mt, TEX_BASE_COLOR) {
        let t = texture_sample(slot_record(mt, TEX_BASE_COLOR), a);
        m.base_color = vec4<f32>(m.base_color.rgb * t.rgb, m.base_color.w);
    }
    if has_slot(mt, TEX_METALLIC_ROUGHNESS) {
        let t = texture_sample(slot_record(mt, TEX_METALLIC_ROUGHNESS), a);
        m.base_color.w *= t.b;
        m.params.x *= t.g;
    }
    if has_slot(mt, TEX_EMISSIVE) {
        let t = texture_sample(slot_record(mt, TEX_EMISSIVE), a);
        m.emission = vec4<f32>(m.emission.rgb * t.rgb, m.emission.w);
    }
    if has_slot(mt, TEX_TRANSMISSION) {
        m.params.z *= texture_sample(slot_record(mt, TEX_TRANSMISSION), a).r;
    }
    if has_slot(mt, TEX_SPECULAR) {
        m.specular.w *= texture_sample(slot_record(mt, TEX_SPECULAR), a).a;
    }
    if has_slot(mt, TEX_SPECULAR_COLOR) {
        let t = texture_sample(slot_record(mt, TEX_SPECULAR_COLOR), a);
        m.specular = vec4<f32>(m.specular.rgb * t.rgb, m.specular.w);
    }
    let tangent = select(vec4<f32>(0.0), triangle_tangent(tri, b1, b2), has_slot(mt, TEX_NORMAL));
    let tl = length(tangent.xyz);
    if tl > 0.0 && tangent.w != 0.0 {
        let rec = slot_record(mt, TEX_NORMAL);
        let scale = bitcast<f32>(shading_texel(rec).y);
        let t = texture_sample(rec, a).rgb * 2.0 - 1.0;
        let local = vec3<f32>(t.xy * scale, t.z);
        // The tangent made orthogonal to the interpolated normal; bitangent = w · n × t.
        let tt = tangent.xyz / tl;
        let tan = tt - ns * dot(ns, tt);
        let len = length(tan);
        if len > 1e-6 {
            let tu = tan / len;
            let bt = cross(ns, tu) * sign(tangent.w);
            let bent = tu * local.x + bt * local.y + ns * local.z;
            let bl = length(bent);
            if bl > 1e-6 {
                n = bent / bl;
            }
        }
    }
    return TexturedMaterial(m, n);
}

// The material at a stored light vertex: triangle `prim`, barycentrics packed as two unorm16.
fn material_at(prim: u32, packed: u32) -> Material {
    let b = unpack2x16unorm(packed);
    let tri = scene_triangle(prim);
    return textured_material(scene_material(tri.w), tri, b.x, b.y, vec3<f32>(0.0, 0.0, 1.0)).m;
}

// The emissive texture's value (rgb) at a point of triangle `prim`, white without one: what
// multiplies a triangle light's emission there.
fn emissive_texture_at(prim: u32, b1: f32, b2: f32) -> vec3<f32> {
    let tri = scene_triangle(prim);
    let mt = material_textures(tri.w);
    var c = vec3<f32>(1.0);
    if has_slot(mt, TEX_EMISSIVE) {
        c = texture_sample(slot_record(mt, TEX_EMISSIVE), triangle_attributes(tri, b1, b2)).rgb;
    }
    return c;
}

// Alpha at a point of the triangle whose shading texel is `tri`: baseColorFactor alpha ×
// vertex colour alpha × the base colour texture's alpha.
fn alpha_at(mt: MaterialTextures, tri: vec4<u32>, b1: f32, b2: f32) -> f32 {
    let a = triangle_attributes(tri, b1, b2);
    var alpha = mt.alpha * a.color.a;
    if has_slot(mt, TEX_BASE_COLOR) {
        alpha *= texture_sample(slot_record(mt, TEX_BASE_COLOR), a).a;
    }
    return alpha;
}

// Whether a candidate hit of triangle `prim` at (b1, b2) stops the ray: MASK where alpha ≥ the
// cutoff, BLEND with probability alpha (a hash of the ray and the triangle: deterministic, and
// independent between rays), OPAQUE always.
fn alpha_opaque(prim: u32, b1: f32, b2: f32, o: vec3<f32>, inv_d: vec3<f32>) -> bool {
    let tri = scene_triangle(prim);
    let mt = material_textures(tri.w);
    if mt.alpha_mode == ALPHA_OPAQUE {
        return true;
    }
    let alpha = alpha_at(mt, tri, b1, b2);
    if mt.alpha_mode == ALPHA_MASK {
        return alpha >= mt.cutoff;
    }
    let bits = bitcast<vec3<u32>>(o) ^ (bitcast<vec3<u32>>(inv_d) * vec3<u32>(0x9e3779b9u, 0x85ebca6bu, 0xc2b2ae35u));
    var h = bits.x ^ (bits.y * 0x27d4eb2du) ^ (bits.z * 0x165667b1u) ^ (prim * 0xd3a2646cu);
    h ^= h >> 16u;
    h *= 0x7feb352du;
    h ^= h >> 15u;
    h *= 0x846ca68bu;
    h ^= h >> 16u;
    let u = f32(h >> 8u) * (1.0 / 16777216.0);
    return u < alpha;
}
