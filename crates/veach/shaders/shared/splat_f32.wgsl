// Splat film (bind group 1, binding 13) with f32 atomics (SHADER_FLOAT32_ATOMIC): rgb per
// pixel, added to from any invocation (light tracing, connections).
#import frame

@group(1) @binding(13) var<storage, read_write> film_splat: array<atomic<f32>>;

fn splat_add(pixel: u32, v: vec3<f32>) {
    atomicAdd(&film_splat[3u * pixel], v.x);
    atomicAdd(&film_splat[3u * pixel + 1u], v.y);
    atomicAdd(&film_splat[3u * pixel + 2u], v.z);
}

// Per-technique images (binding 15): per tag and pixel, the MIS-weighted rgb, then the
// unweighted rgb (the technique alone, contribution / weight).
@group(1) @binding(15) var<storage, read_write> film_techniques: array<atomic<f32>>;

fn technique_add(tag: u32, pixel: u32, contrib: vec3<f32>, w: f32) {
    if !TECHNIQUE_IMAGES || tag == 0xffffffffu || w <= 0.0 {
        return;
    }
    let base = (tag * frame.width * frame.height + pixel) * 6u;
    let unweighted = contrib / w;
    for (var c = 0u; c < 3u; c++) {
        atomicAdd(&film_techniques[base + c], contrib[c]);
    }
    for (var c = 0u; c < 3u; c++) {
        atomicAdd(&film_techniques[base + 3u + c], unweighted[c]);
    }
}
