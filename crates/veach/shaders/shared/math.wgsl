// Small numeric helpers.

const PI: f32 = 3.14159265358979323846;
const INV_PI: f32 = 0.31830988618379067154;
const F32_MAX: f32 = 3.40282346638528859812e+38;

// Spawn-point offset along the geometric normal n (pointing to the side the new ray leaves
// towards), by the integer-ULP method of Wächter & Binder, "A Fast and Robust Method for
// Avoiding Self-Intersection" (Ray Tracing Gems, ch. 6, 2019): far from the origin the point
// moves a fixed number of ULPs, near it a fixed absolute distance.
fn offset_ray_origin(p: vec3<f32>, n: vec3<f32>) -> vec3<f32> {
    let int_scale = 256.0;
    let float_scale = 1.0 / 65536.0;
    let origin = 1.0 / 32.0;
    let of_i = vec3<i32>(int_scale * n);
    let p_i = bitcast<vec3<f32>>(bitcast<vec3<i32>>(p) + select(of_i, -of_i, p < vec3<f32>(0.0)));
    return select(p_i, p + float_scale * n, abs(p) < vec3<f32>(origin));
}

// True if x is NaN or ±Inf, tested on the bit pattern (a compiler may fold `x != x` away).
fn is_non_finite(x: f32) -> bool {
    return (bitcast<u32>(x) & 0x7f800000u) == 0x7f800000u;
}

// The NaN/Inf screen of every sample before it reaches the film: any component non-finite.
fn is_non_finite3(v: vec3<f32>) -> bool {
    return is_non_finite(v.x) || is_non_finite(v.y) || is_non_finite(v.z);
}
