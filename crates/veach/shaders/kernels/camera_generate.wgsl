// Starts camera subpaths: one primary ray per pixel of this sub-pass (pinhole, box filter,
// uniform jitter in the pixel) and appends every path to the extension queue.
// Dispatch: one invocation per path slot (frame.path_count), 2D grid of 64-wide workgroups.
// It also starts the MIS quantities (SmallVCM's
// GenerateCameraSample): dVCM = mis(light_paths / pdf_camera_w), pdf_camera_w = d_img² / cos³,
// dVC = 0, keeping the slot's stored light vertex count.
// Reads: frame. Writes: paths (state and ray), path_mis (keeping the stored light vertex
// count), queues (the next one), counters (COUNT_NEXT).
#import bpt
#import rng
#import math

@compute @workgroup_size(WORKGROUP)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>) {
    let i = grid_index(gid, groups);
    if i == 0u {
        atomicStore(&counters[COUNT_NEXT], frame.path_count);
    }
    if i >= frame.path_count {
        return;
    }
    let pixel = frame.pixel_offset + i;
    let x = pixel % frame.width;
    let y = pixel / frame.width;
    var rng = path_rng(pixel, false);
    let jitter = rng_next_2d(&rng);
    let dir = camera_ray_direction(vec2<f32>(f32(x), f32(y)) + jitter);
    paths[i].ray = Ray(vec4<f32>(camera_position(), 0.0), vec4<f32>(dir, F32_MAX));
    paths[i].state = PathState(vec4<f32>(1.0), vec4<f32>(0.0), pixel, 0u, 0u, rng.state);
    queues[queue_base(true) + i] = i;
    let cos_cam = dot(dir, camera_forward());
    let d_img = image_plane_distance() / cos_cam;
    let pdf_camera_w = d_img * d_img / cos_cam;
    store_path_mis(i, PathMis(mis(f32(frame.light_paths) / pdf_camera_w), 0.0, path_mis_stored(i), 0u));
}
