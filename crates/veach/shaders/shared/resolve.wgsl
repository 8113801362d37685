// Film resolve (its own bind group 0): the mean image — per-pixel sums over their sample
// count plus the splats over the passes, as Film::read computes it on the CPU — for output
// into a caller's buffer or texture without a CPU round trip.
#import constants
#import film

struct ResolveParams {
    width: u32,
    height: u32,
    passes: u32,
    // 1 if the film has a splat image (light tracing, bidirectional), else 0: its binding is
    // then a placeholder, not read.
    splats: u32,
}

@group(0) @binding(0) var<uniform> params: ResolveParams;
// Per pixel: rgb sums as fixed point, then the sample count (film.wgsl).
@group(0) @binding(1) var<storage, read> resolve_sum: array<vec4<u32>>;
// Per pixel: rgb splat sums (three f32 per pixel).
@group(0) @binding(2) var<storage, read> resolve_splat: array<f32>;

// The mean of pixel i (rgb).
fn resolved(i: u32) -> vec3<f32> {
    let b = i * (FILM_SUM_WORDS / 4u);
    let s = vec4<f32>(fixed_value(resolve_sum[b]), fixed_value(resolve_sum[b + 1u]), fixed_value(resolve_sum[b + 2u]), f32(resolve_sum[b + 3u].x));
    var v = vec3<f32>(0.0);
    if params.splats != 0u {
        v = vec3<f32>(resolve_splat[3u * i], resolve_splat[3u * i + 1u], resolve_splat[3u * i + 2u]) / f32(max(params.passes, 1u));
    }
    if s.w > 0.0 {
        v += s.xyz / s.w;
    }
    return v;
}

// Whether invocation `gid` of the 8×8-workgroup grid lies inside the image.
fn in_image(gid: vec3<u32>) -> bool {
    return gid.x < params.width && gid.y < params.height;
}

// The resolved pixel of invocation `gid` (rgb, a = 1).
fn resolved_at(gid: vec3<u32>) -> vec4<f32> {
    return vec4<f32>(resolved(gid.y * params.width + gid.x), 1.0);
}
