// The rays of a RayCaster batch (crates/veach/src/gpu/raycast.rs), as texels of a read-only
// storage texture laid out like the BVH's (TEXEL_ROW texels per row): ray i is texels 2i
// (origin, t_min) and 2i + 1 (direction, t_max), as f32 bits. A texture because the persistent
// cast kernels load a new ray whenever one of their lanes finishes: on lavapipe a storage-
// buffer load at an index that differs between lanes is a loop over the lanes with a branch
// per lane and component (8 of them for a ray), where a texel fetch is one vectorised gather.
#import scene

@group(1) @binding(1) var ray_texels: texture_storage_2d<rgba32uint, read>;

fn ray_texel(i: u32) -> vec4<f32> {
    return bitcast<vec4<f32>>(textureLoad(ray_texels, texel_coords(i)));
}

fn cast_ray(i: u32) -> Ray {
    return Ray(ray_texel(2u * i), ray_texel(2u * i + 1u));
}
