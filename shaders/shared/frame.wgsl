// Per-pass parameters (bind group 1, binding 0) and the pinhole camera.
// Mirrors GpuFrame in crates/veach/src/gpu/layout.rs.

struct Frame {
    world_from_camera: mat4x4<f32>,
    width: u32,
    height: u32,
    pixel_offset: u32,
    path_count: u32,
    pass_index: u32,
    seed: u32,
    max_depth: u32,
    light_count: u32,
    tan_half_fov: f32,
    aspect: f32,
    pad0: u32,
    pad1: u32,
}

@group(1) @binding(0) var<uniform> frame: Frame;

// The primary ray through image point (x, y) in pixels (y down), box filter over the pixel:
// the camera looks down its local −Z with +Y up (glTF).
fn camera_ray_direction(film: vec2<f32>) -> vec3<f32> {
    let ndc = vec2<f32>(2.0 * film.x / f32(frame.width) - 1.0, 1.0 - 2.0 * film.y / f32(frame.height));
    let dir_cam = vec3<f32>(ndc.x * frame.tan_half_fov * frame.aspect, ndc.y * frame.tan_half_fov, -1.0);
    return normalize((frame.world_from_camera * vec4<f32>(dir_cam, 0.0)).xyz);
}

fn camera_position() -> vec3<f32> {
    return frame.world_from_camera[3].xyz;
}
