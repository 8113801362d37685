// Splat film (bind group 1, binding 13) without f32 atomics: the f32 bit patterns in u32
// atomics, added to by a compare-exchange loop.
#import frame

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

fn atomic_add_f32_at(i: u32, v: f32) {
    var old = atomicLoad(&film_techniques[i]);
    for (var tries = 0u; tries < 1024u; tries++) {
        let r = atomicCompareExchangeWeak(&film_techniques[i], old, bitcast<u32>(bitcast<f32>(old) + v));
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

// Per-technique images (binding 15): per tag and pixel, the MIS-weighted rgb, then the
// unweighted rgb (the technique alone, contribution / weight).
@group(1) @binding(15) var<storage, read_write> film_techniques: array<atomic<u32>>;

fn technique_add(tag: u32, pixel: u32, contrib: vec3<f32>, w: f32) {
    if !TECHNIQUE_IMAGES || tag == 0xffffffffu || w <= 0.0 {
        return;
    }
    let base = (tag * frame.width * frame.height + pixel) * 6u;
    let unweighted = contrib / w;
    for (var c = 0u; c < 3u; c++) {
        atomic_add_f32_at(base + c, contrib[c]);
    }
    for (var c = 0u; c < 3u; c++) {
        atomic_add_f32_at(base + 3u + c, unweighted[c]);
    }
}
