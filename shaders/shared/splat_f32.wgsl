// Splat film (bind group 1, binding 13) with f32 atomics (SHADER_FLOAT32_ATOMIC): rgb per
// pixel, added to from any invocation (light tracing, connections).
@group(1) @binding(13) var<storage, read_write> film_splat: array<atomic<f32>>;

fn splat_add(pixel: u32, v: vec3<f32>) {
    atomicAdd(&film_splat[3u * pixel], v.x);
    atomicAdd(&film_splat[3u * pixel + 1u], v.y);
    atomicAdd(&film_splat[3u * pixel + 2u], v.z);
}
