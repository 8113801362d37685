// Film resolve (its own bind group 0): the mean image — per-pixel sums over their sample
// count, as Film::read computes it on the CPU (splats are folded into the sums at the end of
// every pass) — for output into a caller's buffer or texture without a CPU round trip.
#import constants
#import film

struct ResolveParams {
    width: u32,
    height: u32,
    pad0: u32,
    pad1: u32,
}

@group(0) @binding(0) var<uniform> params: ResolveParams;
// Per pixel: rgb sums as fixed point, then the sample count (film.wgsl).
@group(0) @binding(1) var<storage, read> resolve_sum: array<vec4<u32>>;

// The mean of pixel i (rgb).
fn resolved(i: u32) -> vec3<f32> {
    let b = i * (FILM_SUM_WORDS / 4u);
    let n = f32(resolve_sum[b + 3u].x);
    if n == 0.0 {
        return vec3<f32>(0.0);
    }
    return vec3<f32>(fixed_value(resolve_sum[b]), fixed_value(resolve_sum[b + 1u]), fixed_value(resolve_sum[b + 2u])) / n;
}

// Whether invocation `gid` of the 8×8-workgroup grid lies inside the image.
fn in_image(gid: vec3<u32>) -> bool {
    return gid.x < params.width && gid.y < params.height;
}

// The resolved pixel of invocation `gid` (rgb, a = 1).
fn resolved_at(gid: vec3<u32>) -> vec4<f32> {
    return vec4<f32>(resolved(gid.y * params.width + gid.x), 1.0);
}
