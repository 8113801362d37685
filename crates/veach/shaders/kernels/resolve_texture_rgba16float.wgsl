// Writes the film's mean image into a caller's rgba16float storage texture (rgb, a = 1).
// Dispatch: one invocation per pixel, workgroups of 8×8 over width × height.
// Reads: params, resolve_sum (the film's sums).
// Writes: resolve_texture.
#import resolve

@group(0) @binding(3) var resolve_texture: texture_storage_2d<rgba16float, write>;

@compute @workgroup_size(8, 8)
fn main(@builtin(global_invocation_id) gid: vec3<u32>) {
    if in_image(gid) {
        textureStore(resolve_texture, gid.xy, resolved_at(gid));
    }
}
