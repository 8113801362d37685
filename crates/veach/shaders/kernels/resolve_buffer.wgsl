// Writes the film's mean image into a caller's storage buffer: one vec4<f32> (rgb, a = 1) per
// pixel, row-major from the top-left.
// Dispatch: one invocation per pixel, workgroups of 8×8 over width × height.
// Reads: params, resolve_sum (the film's sums). Writes: resolve_out.
#import resolve

@group(0) @binding(3) var<storage, read_write> resolve_out: array<vec4<f32>>;

@compute @workgroup_size(8, 8)
fn main(@builtin(global_invocation_id) gid: vec3<u32>) {
    if in_image(gid) {
        resolve_out[gid.y * params.width + gid.x] = resolved_at(gid);
    }
}
