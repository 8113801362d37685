// Splat film (bind group 1, binding 13) without f32 atomics: the f32 bit patterns in u32
// atomics, added to by a compare-exchange loop.
@group(1) @binding(13) var<storage, read_write> film_splat: array<atomic<u32>>;

fn atomic_add_f32(i: u32, v: f32) {
    var old = atomicLoad(&film_splat[i]);
    for (var tries = 0u; tries < 1024u; tries++) {
        let r = atomicCompareExchangeWeak(&film_splat[i], old, bitcast<u32>(bitcast<f32>(old) + v));
        if r.exchanged {
            return;
        }
        old = r.old_value;
    }
}

fn splat_add(pixel: u32, v: vec3<f32>) {
    atomic_add_f32(3u * pixel, v.x);
    atomic_add_f32(3u * pixel + 1u, v.y);
    atomic_add_f32(3u * pixel + 2u, v.z);
}
