//! Procedural meshes for tests, benchmarks and scenes built in code.

use glam::Vec3;

/// A closed UV sphere: `rings` ≥ 2 latitude bands and `segments` ≥ 3 longitude segments,
/// with single pole vertices so that the mesh is watertight (every edge is shared by exactly
/// two triangles). Triangles are counter-clockwise seen from outside. Returns positions,
/// outward normals and triangles; `2 · segments · (rings − 1)` triangles.
pub fn uv_sphere(
    center: Vec3,
    radius: f32,
    rings: u32,
    segments: u32,
) -> (Vec<Vec3>, Vec<Vec3>, Vec<[u32; 3]>) {
    let rings = rings.max(2);
    let segments = segments.max(3);
    let mut normals = vec![Vec3::Y];
    for r in 1..rings {
        let theta = std::f32::consts::PI * r as f32 / rings as f32;
        for s in 0..segments {
            let phi = std::f32::consts::TAU * s as f32 / segments as f32;
            normals.push(Vec3::new(
                theta.sin() * phi.cos(),
                theta.cos(),
                -theta.sin() * phi.sin(),
            ));
        }
    }
    normals.push(-Vec3::Y);
    let positions = normals.iter().map(|n| center + *n * radius).collect();
    let bottom = normals.len() as u32 - 1;
    let ring = |r: u32, s: u32| 1 + (r - 1) * segments + s % segments;
    let mut tris = Vec::new();
    for s in 0..segments {
        tris.push([0, ring(1, s), ring(1, s + 1)]);
    }
    for r in 1..rings - 1 {
        for s in 0..segments {
            let (a, b) = (ring(r, s), ring(r, s + 1));
            let (c, d) = (ring(r + 1, s), ring(r + 1, s + 1));
            tris.push([a, c, d]);
            tris.push([a, d, b]);
        }
    }
    for s in 0..segments {
        tris.push([bottom, ring(rings - 1, s + 1), ring(rings - 1, s)]);
    }
    (positions, normals, tris)
}

/// An axis-aligned quad in the plane through `center` spanned by `u` and `v` (half-extents),
/// counter-clockwise seen from `u × v`.
pub fn quad(center: Vec3, u: Vec3, v: Vec3) -> (Vec<Vec3>, Vec<[u32; 3]>) {
    (
        vec![
            center - u - v,
            center + u - v,
            center + u + v,
            center - u + v,
        ],
        vec![[0, 1, 2], [0, 2, 3]],
    )
}

/// About `target` triangles as a grid of UV spheres in the cube [-1, 1]³ (a benchmark scene
/// with realistic, clustered geometry).
pub fn sphere_field(target: usize) -> (Vec<Vec3>, Vec<[u32; 3]>) {
    let per_sphere = 2 * 32 * 15; // rings 16, segments 32
    let count = target.div_ceil(per_sphere).max(1);
    let side = (count as f64).cbrt().ceil() as usize;
    let spacing = 2.0 / side as f32;
    let mut positions = Vec::new();
    let mut tris = Vec::new();
    for i in 0..count {
        let (x, y, z) = (i % side, (i / side) % side, i / (side * side));
        let c =
            Vec3::new(x as f32, y as f32, z as f32) * spacing - Vec3::splat(1.0 - spacing * 0.5);
        let (p, _, t) = uv_sphere(c, spacing * 0.4, 16, 32);
        let base = positions.len() as u32;
        positions.extend(p);
        tris.extend(t.into_iter().map(|t| t.map(|i| i + base)));
    }
    (positions, tris)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::HashMap;

    #[test]
    fn uv_sphere_is_closed_and_outward() {
        let (p, _, t) = uv_sphere(Vec3::ZERO, 1.0, 8, 12);
        assert_eq!(t.len(), 2 * 12 * 7);
        let mut edges: HashMap<(u32, u32), i32> = HashMap::new();
        for tri in &t {
            for k in 0..3 {
                let (a, b) = (tri[k], tri[(k + 1) % 3]);
                *edges.entry((a.min(b), a.max(b))).or_default() += if a < b { 1 } else { -1 };
            }
            let [a, b, c] = tri.map(|i| p[i as usize]);
            let n = (b - a).cross(c - a);
            assert!(n.dot(a + b + c) > 0.0, "triangle {tri:?} faces inward");
        }
        // Each undirected edge used twice, once in each direction.
        assert!(edges.values().all(|&v| v == 0));
    }
}
