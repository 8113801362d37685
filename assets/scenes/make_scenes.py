#!/usr/bin/env python3
"""Writes Veach's glTF scenes and the glTF importer's test files.

    python3 assets/scenes/make_scenes.py

Outputs (paths relative to the repository root; the output is deterministic):

    assets/scenes/cornell-box.gltf   the Cornell box (see assets/scenes/README.md)
    assets/scenes/cornell-specular.gltf, caustic-point.gltf, indirect-room.gltf,
        veach-mis.gltf, glossy-corner.gltf, furnace.gltf, sds-caustic.gltf
        (see assets/scenes/README.md)
    tests/data/*.gltf, *.glb, *.bin  small valid files for tests/import.rs
    tests/data/malformed/*           one malformed file per importer error case

Only the Python 3 standard library is used. Every file is glTF 2.0 with one buffer, embedded
as a base64 data URI (.gltf) or as the GLB BIN chunk (.glb), except where a test needs
otherwise (external and missing buffer files).
"""

import base64
import json
import math
import os
import struct

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

FLOAT = 5126
UNSIGNED_SHORT = 5123
UNSIGNED_INT = 5125
ARRAY_BUFFER = 34962
ELEMENT_ARRAY_BUFFER = 34963


def f32(x):
    """x rounded to the nearest float32, as the file will store it."""
    return struct.unpack("<f", struct.pack("<f", x))[0]


def sub(a, b):
    return [a[0] - b[0], a[1] - b[1], a[2] - b[2]]


def cross(a, b):
    return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]


def dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def normalize(a):
    n = math.sqrt(dot(a, a))
    return [a[0] / n, a[1] / n, a[2] / n]


class Builder:
    """Accumulates one binary buffer and the glTF JSON that describes it."""

    def __init__(self, generator="veach assets/scenes/make_scenes.py"):
        self.bin = bytearray()
        self.doc = {"asset": {"version": "2.0", "generator": generator}}

    def _list(self, key):
        return self.doc.setdefault(key, [])

    def _add(self, key, item):
        items = self._list(key)
        items.append(item)
        return len(items) - 1

    def view(self, data, target=None):
        while len(self.bin) % 4:
            self.bin.append(0)
        view = {"buffer": 0, "byteOffset": len(self.bin), "byteLength": len(data)}
        if target is not None:
            view["target"] = target
        self.bin += data
        return self._add("bufferViews", view)

    def accessor(self, view, component_type, count, type_, **extra):
        acc = {"bufferView": view, "componentType": component_type, "count": count, "type": type_}
        acc.update(extra)
        return self._add("accessors", acc)

    def vec3(self, points, with_bounds):
        data = b"".join(struct.pack("<3f", *p) for p in points)
        extra = {}
        if with_bounds:
            finite = [p for p in points if all(math.isfinite(c) for c in p)] or [[0, 0, 0]]
            extra["min"] = [f32(min(p[i] for p in finite)) for i in range(3)]
            extra["max"] = [f32(max(p[i] for p in finite)) for i in range(3)]
        return self.accessor(self.view(data, ARRAY_BUFFER), FLOAT, len(points), "VEC3", **extra)

    def positions(self, points):
        return self.vec3(points, True)

    def normals(self, normals):
        return self.vec3(normals, False)

    def indices(self, indices):
        if max(indices) < 65536:
            data, ty = struct.pack("<%dH" % len(indices), *indices), UNSIGNED_SHORT
        else:
            data, ty = struct.pack("<%dI" % len(indices), *indices), UNSIGNED_INT
        view = self.view(data, ELEMENT_ARRAY_BUFFER)
        return self.accessor(view, ty, len(indices), "SCALAR")

    def primitive(self, positions, indices, normals=None, material=None):
        attributes = {"POSITION": self.positions(positions)}
        if normals is not None:
            attributes["NORMAL"] = self.normals(normals)
        prim = {"attributes": attributes, "indices": self.indices(indices)}
        if material is not None:
            prim["material"] = material
        return prim

    def mesh(self, name, primitives):
        return self._add("meshes", {"name": name, "primitives": primitives})

    def material(self, material):
        return self._add("materials", material)

    def node(self, node):
        return self._add("nodes", node)

    def scene(self, nodes, name="scene"):
        self.doc["scenes"] = [{"name": name, "nodes": nodes}]
        self.doc["scene"] = 0

    def padded_bin(self):
        return bytes(self.bin) + b"\0" * (-len(self.bin) % 4)

    def document(self, uri="embed"):
        """The JSON document; its one buffer is a data URI ("embed"), an external file (a
        string) or the GLB BIN chunk (None)."""
        doc = dict(self.doc)
        buffer = {"byteLength": len(self.bin)}
        if uri == "embed":
            encoded = base64.b64encode(bytes(self.bin)).decode("ascii")
            buffer["uri"] = "data:application/octet-stream;base64," + encoded
        elif uri is not None:
            buffer["uri"] = uri
        doc["buffers"] = [buffer]
        return doc

    def gltf(self, uri="embed"):
        return dumps(self.document(uri))

    def glb(self):
        text = json.dumps(self.document(None), separators=(",", ":"), allow_nan=False)
        return glb_container(text.encode("utf-8"), self.padded_bin())


def dumps(doc):
    return (json.dumps(doc, indent=1, allow_nan=False) + "\n").encode("utf-8")


def glb_container(json_bytes, bin_bytes):
    """A GLB: 12-byte header, the JSON chunk padded with spaces, the BIN chunk with zeros."""
    json_bytes += b" " * (-len(json_bytes) % 4)
    bin_bytes += b"\0" * (-len(bin_bytes) % 4)
    chunks = struct.pack("<I4s", len(json_bytes), b"JSON") + json_bytes
    if bin_bytes:
        chunks += struct.pack("<I4s", len(bin_bytes), b"BIN\0") + bin_bytes
    return struct.pack("<4sII", b"glTF", 2, 12 + len(chunks)) + chunks


def write(relative, data):
    path = os.path.join(REPO, relative)
    os.makedirs(os.path.dirname(path), exist_ok=True)
    with open(path, "wb") as f:
        f.write(data)
    print("wrote %s (%d bytes)" % (relative, len(data)))


# ---------------------------------------------------------------------------------------------
# The Cornell box

# The measured Cornell box (https://www.graphics.cornell.edu/online/box/data.html), in mm: the
# room is x in [0, 555] (red wall at x = 555), y in [0, 548.8], z in [0, 559.2] (open at
# z = 0, the camera at z = -800 looking along +z). The room walls are squared up; the light
# and the two blocks are the measured vertices.
ROOM = (555.0, 548.8, 559.2)
CENTER = (277.5, 274.4, 279.6)
SCALE = 279.6  # mm per unit: the room fits in [-1, 1]^3
SHORT_BLOCK = [  # top at y = 165, then four walls, each a measured quad
    [(130.0, 165.0, 65.0), (82.0, 165.0, 225.0), (240.0, 165.0, 272.0), (290.0, 165.0, 114.0)],
    [(290.0, 0.0, 114.0), (290.0, 165.0, 114.0), (240.0, 165.0, 272.0), (240.0, 0.0, 272.0)],
    [(130.0, 0.0, 65.0), (130.0, 165.0, 65.0), (290.0, 165.0, 114.0), (290.0, 0.0, 114.0)],
    [(82.0, 0.0, 225.0), (82.0, 165.0, 225.0), (130.0, 165.0, 65.0), (130.0, 0.0, 65.0)],
    [(240.0, 0.0, 272.0), (240.0, 165.0, 272.0), (82.0, 165.0, 225.0), (82.0, 0.0, 225.0)],
]
TALL_BLOCK = [  # top at y = 330
    [(423.0, 330.0, 247.0), (265.0, 330.0, 296.0), (314.0, 330.0, 456.0), (472.0, 330.0, 406.0)],
    [(423.0, 0.0, 247.0), (423.0, 330.0, 247.0), (472.0, 330.0, 406.0), (472.0, 0.0, 406.0)],
    [(472.0, 0.0, 406.0), (472.0, 330.0, 406.0), (314.0, 330.0, 456.0), (314.0, 0.0, 456.0)],
    [(314.0, 0.0, 456.0), (314.0, 330.0, 456.0), (265.0, 330.0, 296.0), (265.0, 0.0, 296.0)],
    [(265.0, 0.0, 296.0), (265.0, 330.0, 296.0), (423.0, 330.0, 247.0), (423.0, 0.0, 247.0)],
]
LIGHT_Y = 548.8 - 1.0  # 1 mm below the ceiling
LIGHT = [(213.0, LIGHT_Y, 227.0), (343.0, LIGHT_Y, 227.0), (343.0, LIGHT_Y, 332.0), (213.0, LIGHT_Y, 332.0)]
CAMERA_Z = -800.0
# 35 mm lens on a 25 mm film: yfov = 2 atan(12.5 / 35) = 0.686 rad = 39.3 degrees.
YFOV = 2.0 * math.atan(12.5 / 35.0)
RADIANCE = (17.0, 12.0, 4.0)


def to_gltf(p):
    """Measured mm to glTF: a half turn about y (the camera then looks down -z with red on the
    left, as glTF cameras do), centred and scaled into [-1, 1]^3."""
    return [(CENTER[0] - p[0]) / SCALE, (p[1] - CENTER[1]) / SCALE, (CENTER[2] - p[2]) / SCALE]


class Quads:
    """Planar quads with flat normals, each wound counter-clockwise seen from its front."""

    def __init__(self):
        self.positions, self.normals, self.indices = [], [], []

    def add(self, corners, front):
        """`corners` in perimeter order (glTF units); `front(normal, corner)` tells whether a
        unit normal points to the side the quad faces. The winding is chosen to match."""
        n = normalize(cross(sub(corners[1], corners[0]), sub(corners[2], corners[0])))
        if not front(n, corners[0]):
            corners = corners[::-1]
            n = [-c for c in n]
        base = len(self.positions)
        self.positions += corners
        self.normals += [n] * 4
        self.indices += [base, base + 1, base + 2, base, base + 2, base + 3]


def toward(point):
    return lambda n, corner: dot(n, sub(point, corner)) > 0


def away_from(point):
    return lambda n, corner: dot(n, sub(point, corner)) < 0


def diffuse(name, rgb):
    return {
        "name": name,
        "pbrMetallicRoughness": {"baseColorFactor": list(rgb) + [1.0], "metallicFactor": 0.0, "roughnessFactor": 1.0},
        "extensions": {"KHR_materials_specular": {"specularFactor": 0.0}},
    }


def cornell_room(b, extensions, contents, name, path):
    """Writes the Cornell box room (walls and ceiling light) to `path`; `contents(b, white)`
    adds the meshes between the walls and the light and returns their nodes' (name, mesh)."""
    b.doc["extensionsUsed"] = extensions
    white = b.material(diffuse("white", (0.725, 0.71, 0.68)))
    red = b.material(diffuse("red", (0.63, 0.065, 0.05)))
    green = b.material(diffuse("green", (0.14, 0.45, 0.091)))
    light = b.material(emitter("light", (0.78, 0.78, 0.78), RADIANCE))

    x, y, z = ROOM
    inside = toward(to_gltf(CENTER))

    def wall(*corners):
        return [to_gltf(c) for c in corners]

    walls = {white: Quads(), red: Quads(), green: Quads()}
    walls[white].add(wall((0, 0, 0), (x, 0, 0), (x, 0, z), (0, 0, z)), inside)  # floor
    walls[white].add(wall((0, y, 0), (x, y, 0), (x, y, z), (0, y, z)), inside)  # ceiling
    walls[white].add(wall((0, 0, z), (x, 0, z), (x, y, z), (0, y, z)), inside)  # back wall
    walls[red].add(wall((x, 0, 0), (x, 0, z), (x, y, z), (x, y, 0)), inside)  # left (x = 555)
    walls[green].add(wall((0, 0, 0), (0, 0, z), (0, y, z), (0, y, 0)), inside)  # right (x = 0)
    wall_mesh = b.mesh(
        "walls",
        [b.primitive(q.positions, q.indices, q.normals, m) for m, q in walls.items()],
    )

    middle = contents(b, white)

    lamp = Quads()
    lamp.add([to_gltf(c) for c in LIGHT], lambda n, _: n[1] < 0)  # emits downward
    light_mesh = b.mesh("light", [b.primitive(lamp.positions, lamp.indices, lamp.normals, light)])

    b.doc["cameras"] = [
        {"name": "camera", "type": "perspective", "perspective": {"yfov": YFOV, "aspectRatio": 1.0, "znear": 0.01}}
    ]
    camera = b.node({"name": "camera", "camera": 0, "translation": to_gltf((CENTER[0], CENTER[1], CAMERA_Z))})
    nodes = [camera, b.node({"name": "walls", "mesh": wall_mesh})]
    nodes += [b.node({"name": n, "mesh": m}) for n, m in middle]
    nodes.append(b.node({"name": "light", "mesh": light_mesh}))
    b.scene(nodes, name)
    write(path, b.gltf())


def cornell_box():
    def blocks(b, white):
        def block(name, faces):
            q = Quads()
            corners = [to_gltf(c) for face in faces for c in face]
            centre = [sum(c[i] for c in corners) / len(corners) for i in range(3)]
            for face in faces:
                q.add([to_gltf(c) for c in face], away_from(centre))
            return b.mesh(name, [b.primitive(q.positions, q.indices, q.normals, white)])

        return [("short block", block("short block", SHORT_BLOCK)), ("tall block", block("tall block", TALL_BLOCK))]

    extensions = ["KHR_materials_specular", "KHR_materials_emissive_strength"]
    cornell_room(Builder(), extensions, blocks, "Cornell box", "assets/scenes/cornell-box.gltf")


# ---------------------------------------------------------------------------------------------
# Primitives and materials for the other scenes

GLASS_EXTENSIONS = ["KHR_materials_transmission", "KHR_materials_ior", "KHR_materials_volume"]


def emitter(name, albedo, radiance, double_sided=False):
    """A Lambertian emitter of `radiance` (RGB): emissiveFactor peaks at 1, the strength is the
    peak."""
    m = diffuse(name, albedo)
    peak = max(radiance)
    m["emissiveFactor"] = [c / peak for c in radiance]
    m["extensions"]["KHR_materials_emissive_strength"] = {"emissiveStrength": peak}
    if double_sided:
        m["doubleSided"] = True
    return m


def mirror(name="mirror", rgb=(0.95, 0.95, 0.95)):
    return {
        "name": name,
        "pbrMetallicRoughness": {"baseColorFactor": list(rgb) + [1.0], "metallicFactor": 1.0, "roughnessFactor": 0.0},
    }


def glass(name, thickness):
    """Smooth clear glass bounding a solid of index 1.5 (KHR_materials_volume present)."""
    return {
        "name": name,
        "pbrMetallicRoughness": {"baseColorFactor": [1.0, 1.0, 1.0, 1.0], "metallicFactor": 0.0, "roughnessFactor": 0.0},
        "extensions": {
            "KHR_materials_transmission": {"transmissionFactor": 1.0},
            "KHR_materials_ior": {"ior": 1.5},
            "KHR_materials_volume": {"thicknessFactor": thickness},
        },
    }


def uv_sphere(centre, radius, rings=24, segments=48, inward=False, flat=False):
    """A UV sphere: positions, normals, indices. Smooth (shared vertices, radial normals) or
    flat (three unshared vertices per triangle with its face normal). Each triangle is wound
    counter-clockwise seen from its front: outside, or inside when `inward`."""
    dirs = [[0.0, 1.0, 0.0]]
    for i in range(1, rings):
        theta = math.pi * i / rings
        for j in range(segments):
            phi = 2.0 * math.pi * j / segments
            dirs.append([math.sin(theta) * math.cos(phi), math.cos(theta), math.sin(theta) * math.sin(phi)])
    dirs.append([0.0, -1.0, 0.0])
    south = len(dirs) - 1

    def ring(i, j):  # vertex j of ring i (1 <= i < rings)
        return 1 + (i - 1) * segments + j % segments

    tris = []
    for j in range(segments):
        tris.append((0, ring(1, j), ring(1, j + 1)))
        tris.append((south, ring(rings - 1, j + 1), ring(rings - 1, j)))
    for i in range(1, rings - 1):
        for j in range(segments):
            a, b, c, d = ring(i, j), ring(i, j + 1), ring(i + 1, j + 1), ring(i + 1, j)
            tris += [(a, d, c), (a, c, b)]
    pts = [[centre[k] + radius * d[k] for k in range(3)] for d in dirs]
    sign = -1.0 if inward else 1.0
    fixed = []
    for t in tris:
        p = [pts[v] for v in t]
        n = cross(sub(p[1], p[0]), sub(p[2], p[0]))
        mid = [sum(q[k] for q in p) / 3.0 - centre[k] for k in range(3)]
        fixed.append(t if dot(n, mid) * sign > 0 else (t[0], t[2], t[1]))
    if not flat:
        normals = [[sign * c for c in d] for d in dirs]
        return pts, normals, [v for t in fixed for v in t]
    positions, normals = [], []
    for t in fixed:
        p = [pts[v] for v in t]
        n = normalize(cross(sub(p[1], p[0]), sub(p[2], p[0])))
        positions += p
        normals += [n] * 3
    return positions, normals, list(range(len(positions)))


def look_at(eye, target, up=(0.0, 1.0, 0.0)):
    """The unit quaternion (x, y, z, w) turning a glTF camera (looking down −Z, +Y up) at `eye`
    toward `target`."""
    f = normalize(sub(target, eye))
    r = normalize(cross(f, list(up)))
    u = cross(r, f)
    m = [[r[0], u[0], -f[0]], [r[1], u[1], -f[1]], [r[2], u[2], -f[2]]]  # columns r, u, −f
    tr = m[0][0] + m[1][1] + m[2][2]
    if tr > 0:
        s = 2.0 * math.sqrt(tr + 1.0)
        q = [(m[2][1] - m[1][2]) / s, (m[0][2] - m[2][0]) / s, (m[1][0] - m[0][1]) / s, s / 4.0]
    elif m[0][0] > m[1][1] and m[0][0] > m[2][2]:
        s = 2.0 * math.sqrt(1.0 + m[0][0] - m[1][1] - m[2][2])
        q = [s / 4.0, (m[0][1] + m[1][0]) / s, (m[0][2] + m[2][0]) / s, (m[2][1] - m[1][2]) / s]
    elif m[1][1] > m[2][2]:
        s = 2.0 * math.sqrt(1.0 + m[1][1] - m[0][0] - m[2][2])
        q = [(m[0][1] + m[1][0]) / s, s / 4.0, (m[1][2] + m[2][1]) / s, (m[0][2] - m[2][0]) / s]
    else:
        s = 2.0 * math.sqrt(1.0 + m[2][2] - m[0][0] - m[1][1])
        q = [(m[0][2] + m[2][0]) / s, (m[1][2] + m[2][1]) / s, s / 4.0, (m[1][0] - m[0][1]) / s]
    n = math.sqrt(sum(c * c for c in q))
    return [c / n for c in q]


def camera(b, eye, target, yfov, aspect, up=(0.0, 1.0, 0.0)):
    """Camera 0 and its node at `eye` looking at `target`; returns the node."""
    b.doc["cameras"] = [
        {"name": "camera", "type": "perspective", "perspective": {"yfov": yfov, "aspectRatio": aspect, "znear": 0.01}}
    ]
    return b.node({"name": "camera", "camera": 0, "translation": list(eye), "rotation": look_at(eye, target, up)})


def mesh_node(b, name, parts):
    """A node with a mesh of `parts`: (positions, normals, indices, material) tuples."""
    mesh = b.mesh(name, [b.primitive(p, i, n, m) for p, n, i, m in parts])
    return b.node({"name": name, "mesh": mesh})


def quads_part(quads, material):
    return (quads.positions, quads.normals, quads.indices, material)


def box_room(lo, hi):
    """The six inward-facing walls of the box [lo, hi]: floor, ceiling, then the four sides."""
    (x0, y0, z0), (x1, y1, z1) = lo, hi
    inside = toward([(lo[k] + hi[k]) / 2.0 for k in range(3)])
    q = Quads()
    q.add([[x0, y0, z0], [x1, y0, z0], [x1, y0, z1], [x0, y0, z1]], inside)  # floor
    q.add([[x0, y1, z0], [x1, y1, z0], [x1, y1, z1], [x0, y1, z1]], inside)  # ceiling
    q.add([[x0, y0, z0], [x1, y0, z0], [x1, y1, z0], [x0, y1, z0]], inside)  # z = z0
    q.add([[x0, y0, z1], [x1, y0, z1], [x1, y1, z1], [x0, y1, z1]], inside)  # z = z1
    q.add([[x0, y0, z0], [x0, y0, z1], [x0, y1, z1], [x0, y1, z0]], inside)  # x = x0
    q.add([[x1, y0, z0], [x1, y0, z1], [x1, y1, z1], [x1, y1, z0]], inside)  # x = x1
    return q


# ---------------------------------------------------------------------------------------------
# The other scenes

SPHERE_RADIUS = 0.33  # the Cornell spheres, in glTF units (92 mm)


def cornell_specular():
    def spheres(b, white):
        floor = to_gltf((0.0, 0.0, 0.0))[1]
        chrome = b.material(mirror())
        clear = b.material(glass("glass", 2.0 * SPHERE_RADIUS))
        out = []
        for name, material, (x, z) in (("mirror sphere", chrome, (-0.45, -0.3)), ("glass sphere", clear, (0.45, 0.35))):
            p, n, i = uv_sphere([x, floor + SPHERE_RADIUS, z], SPHERE_RADIUS)
            out.append((name, b.mesh(name, [b.primitive(p, i, n, material)])))
        return out

    extensions = ["KHR_materials_specular", "KHR_materials_emissive_strength"] + GLASS_EXTENSIONS
    cornell_room(Builder(), extensions, spheres, "Cornell box, specular", "assets/scenes/cornell-specular.gltf")


def caustic_point():
    b = Builder()
    b.doc["extensionsUsed"] = ["KHR_materials_specular", "KHR_lights_punctual"] + GLASS_EXTENSIONS
    floor_m = b.material(diffuse("floor", (0.8, 0.8, 0.8)))
    glass_m = b.material(glass("glass", 1.0))
    b.doc["extensions"] = {"KHR_lights_punctual": {"lights": [{"name": "point", "type": "point", "color": [1.0, 1.0, 1.0], "intensity": 10.0}]}}
    floor = Quads()
    floor.add([[-3.0, 0.0, -3.0], [3.0, 0.0, -3.0], [3.0, 0.0, 3.0], [-3.0, 0.0, 3.0]], lambda n, _: n[1] > 0)
    p, n, i = uv_sphere([0.0, 1.0, 0.0], 0.5)
    nodes = [
        camera(b, [0.0, 2.5, 4.5], [0.0, 0.0, 0.0], 0.7, 1.0),
        mesh_node(b, "floor", [quads_part(floor, floor_m)]),
        mesh_node(b, "glass sphere", [(p, n, i, glass_m)]),
        b.node({"name": "point light", "translation": [0.0, 3.0, 0.0], "extensions": {"KHR_lights_punctual": {"light": 0}}}),
    ]
    b.scene(nodes, "caustic from a point light")
    write("assets/scenes/caustic-point.gltf", b.gltf())


def indirect_room():
    b = Builder()
    b.doc["extensionsUsed"] = ["KHR_materials_specular", "KHR_materials_emissive_strength"]
    white = b.material(diffuse("white", (0.8, 0.8, 0.8)))
    lamp_m = b.material(emitter("light", (0.8, 0.8, 0.8), (50.0, 50.0, 50.0)))
    room = box_room([-2.0, 0.0, -2.0], [2.0, 2.5, 2.0])
    lamp = Quads()  # 0.1 in front of the z = −2 wall, facing it
    h = 0.15
    lamp.add([[-h, 1.25 - h, -1.9], [h, 1.25 - h, -1.9], [h, 1.25 + h, -1.9], [-h, 1.25 + h, -1.9]], lambda n, _: n[2] < 0)
    nodes = [
        camera(b, [0.0, 1.25, -1.0], [0.0, 1.0, 2.0], 1.0, 1.0),
        mesh_node(b, "room", [quads_part(room, white)]),
        mesh_node(b, "light", [quads_part(lamp, lamp_m)]),
    ]
    b.scene(nodes, "indirectly lit room")
    write("assets/scenes/indirect-room.gltf", b.gltf())


MIS_EYE = [0.0, 2.0, 15.0]
MIS_TARGET = [0.0, -2.0, 2.5]
MIS_LIGHTS = [(-3.75, 0.03), (-1.25, 0.1), (1.25, 0.3), (3.75, 0.9)]  # (x, radius) at y = 0, z = 0
MIS_PLATES = [(0.05, [0.0, -3.3, 6.0]), (0.1, [0.0, -2.8, 4.6]), (0.25, [0.0, -2.2, 3.2]), (0.5, [0.0, -1.5, 1.8])]


def veach_mis():
    b = Builder()
    b.doc["extensionsUsed"] = ["KHR_materials_specular", "KHR_materials_emissive_strength"]
    wall_m = b.material(diffuse("back wall", (0.1, 0.1, 0.1)))
    nodes = [camera(b, MIS_EYE, MIS_TARGET, 0.6, 1.5)]
    wall = Quads()
    wall.add([[-10.0, -6.0, -2.0], [10.0, -6.0, -2.0], [10.0, 6.0, -2.0], [-10.0, 6.0, -2.0]], lambda n, _: n[2] > 0)
    nodes.append(mesh_node(b, "back wall", [quads_part(wall, wall_m)]))
    for k, (roughness, centre) in enumerate(MIS_PLATES):
        m = b.material({
            "name": "plate %d" % (k + 1),
            "pbrMetallicRoughness": {"baseColorFactor": [0.8, 0.8, 0.8, 1.0], "metallicFactor": 1.0, "roughnessFactor": roughness},
        })
        # Tilted so that the mirror direction from the camera hits the middle of the lights.
        n = normalize([a + c for a, c in zip(normalize(sub(MIS_EYE, centre)), normalize(sub([0.0, 0.0, 0.0], centre)))])
        along = [1.0, 0.0, 0.0]
        across = cross(n, along)  # in the plate's plane, perpendicular to x
        w, d = 4.0, 0.6
        corners = [[centre[i] + sx * w * along[i] + sz * d * across[i] for i in range(3)] for sx, sz in ((-1, -1), (1, -1), (1, 1), (-1, 1))]
        q = Quads()
        q.add(corners, lambda nn, _, n=n: dot(nn, n) > 0)
        nodes.append(mesh_node(b, "plate %d" % (k + 1), [quads_part(q, m)]))
    for k, (x, r) in enumerate(MIS_LIGHTS):
        radiance = 100.0 * (0.1 / r) ** 2  # the same power for every sphere: 4 pi^2 r^2 L
        m = b.material(emitter("light %d" % (k + 1), (0.0, 0.0, 0.0), (radiance,) * 3))
        p, nn, i = uv_sphere([x, 0.0, 0.0], r)
        nodes.append(mesh_node(b, "light %d" % (k + 1), [(p, nn, i, m)]))
    b.scene(nodes, "Veach MIS")
    write("assets/scenes/veach-mis.gltf", b.gltf())


def glossy_corner():
    b = Builder()
    b.doc["extensionsUsed"] = ["KHR_materials_specular", "KHR_materials_emissive_strength"]
    floor_m = b.material({
        "name": "glossy floor",
        "pbrMetallicRoughness": {"baseColorFactor": [0.5, 0.5, 0.5, 1.0], "metallicFactor": 0.0, "roughnessFactor": 0.15},
        "extensions": {"KHR_materials_specular": {"specularFactor": 1.0}},
    })
    wall_m = b.material(diffuse("white", (0.8, 0.8, 0.8)))
    lamp_m = b.material(emitter("light", (0.8, 0.8, 0.8), (20.0, 20.0, 20.0)))
    inside = toward([1.5, 1.0, 1.5])
    floor, walls, lamp = Quads(), Quads(), Quads()
    floor.add([[0.0, 0.0, 0.0], [3.0, 0.0, 0.0], [3.0, 0.0, 3.0], [0.0, 0.0, 3.0]], inside)
    walls.add([[0.0, 0.0, 0.0], [0.0, 0.0, 3.0], [0.0, 2.0, 3.0], [0.0, 2.0, 0.0]], inside)  # x = 0
    walls.add([[0.0, 0.0, 0.0], [3.0, 0.0, 0.0], [3.0, 2.0, 0.0], [0.0, 2.0, 0.0]], inside)  # z = 0
    lamp.add([[0.3, 1.6, 0.3], [0.7, 1.6, 0.3], [0.7, 1.6, 0.7], [0.3, 1.6, 0.7]], lambda n, _: n[1] < 0)
    nodes = [
        camera(b, [3.2, 1.3, 3.2], [0.3, 0.4, 0.3], 0.9, 1.0),
        mesh_node(b, "floor", [quads_part(floor, floor_m)]),
        mesh_node(b, "walls", [quads_part(walls, wall_m)]),
        mesh_node(b, "light", [quads_part(lamp, lamp_m)]),
    ]
    b.scene(nodes, "glossy corner")
    write("assets/scenes/glossy-corner.gltf", b.gltf())


def furnace():
    b = Builder()
    b.doc["extensionsUsed"] = ["KHR_materials_specular", "KHR_materials_emissive_strength"]
    m = b.material(emitter("furnace", (0.5, 0.5, 0.5), (1.0, 1.0, 1.0)))
    p, n, i = uv_sphere([0.0, 0.0, 0.0], 1.0, inward=True, flat=True)
    nodes = [
        camera(b, [0.0, 0.0, 0.0], [0.0, 0.0, -1.0], 1.0, 1.0),
        mesh_node(b, "sphere", [(p, n, i, m)]),
    ]
    b.scene(nodes, "furnace")
    write("assets/scenes/furnace.gltf", b.gltf())


SDS_EYE = [0.0, 2.2, 4.5]
SDS_TARGET = [0.0, 0.7, 0.0]
SDS_LIGHT_Y, SDS_LIGHT_HALF = 3.0, 0.075  # the light quad: 0.15 × 0.15 at Y = 3, facing −Y
SDS_SPHERE = ([0.0, 1.5, 0.0], 0.5)  # f = 1.5 R = 0.75: light and floor both 2f from the centre
SDS_SLAB = (0.3, 0.05, 0.25)  # the slab's centre distance from the eye, thickness, half-size


def sds_caustic():
    b = Builder()
    b.doc["extensionsUsed"] = ["KHR_materials_specular", "KHR_materials_emissive_strength"] + GLASS_EXTENSIONS
    white = b.material(diffuse("white", (0.75, 0.75, 0.75)))
    clear = b.material(glass("glass", 2.0 * SDS_SPHERE[1]))
    pane = b.material(glass("glass slab", SDS_SLAB[1]))
    lamp_m = b.material(emitter("light", (0.8, 0.8, 0.8), (500.0, 500.0, 500.0)))
    room = Quads()
    room.add([[-3.0, 0.0, -2.0], [3.0, 0.0, -2.0], [3.0, 0.0, 3.0], [-3.0, 0.0, 3.0]], lambda n, _: n[1] > 0)  # floor
    room.add([[-3.0, 0.0, -2.0], [3.0, 0.0, -2.0], [3.0, 4.0, -2.0], [-3.0, 4.0, -2.0]], lambda n, _: n[2] > 0)  # back wall
    lamp = Quads()
    y, h = SDS_LIGHT_Y, SDS_LIGHT_HALF
    lamp.add([[-h, y, -h], [h, y, -h], [h, y, h], [-h, y, h]], lambda n, _: n[1] < 0)
    # The slab: a closed box square to the line of sight, covering the whole field of view, so
    # that the camera sees everything through two smooth glass interfaces.
    f = normalize(sub(SDS_TARGET, SDS_EYE))
    r = normalize(cross(f, [0.0, 1.0, 0.0]))
    u = cross(r, f)
    d, t, w = SDS_SLAB
    centre = [SDS_EYE[k] + d * f[k] for k in range(3)]

    def corner(sf, sr, su):
        return [centre[k] + sf * t / 2.0 * f[k] + sr * w * r[k] + su * w * u[k] for k in range(3)]

    slab, square, out = Quads(), [(-1, -1), (1, -1), (1, 1), (-1, 1)], away_from(centre)
    for side in (-1, 1):
        slab.add([corner(side, a, c) for a, c in square], out)  # across the line of sight
        slab.add([corner(a, side, c) for a, c in square], out)  # the sides across r
        slab.add([corner(a, c, side) for a, c in square], out)  # across u
    p, n, i = uv_sphere(*SDS_SPHERE)
    nodes = [
        camera(b, SDS_EYE, SDS_TARGET, 0.7, 1.0),
        mesh_node(b, "room", [quads_part(room, white)]),
        mesh_node(b, "glass sphere", [(p, n, i, clear)]),
        mesh_node(b, "glass slab", [quads_part(slab, pane)]),
        mesh_node(b, "light", [quads_part(lamp, lamp_m)]),
    ]
    b.scene(nodes, "caustic seen through glass")
    write("assets/scenes/sds-caustic.gltf", b.gltf())


# ---------------------------------------------------------------------------------------------
# Test files

TRI = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]
UP = [[0.0, 0.0, 1.0]] * 3


def triangle(name="triangle", positions=TRI, indices=(0, 1, 2), normals=UP, mode=None):
    """A one-mesh, one-node scene."""
    b = Builder()
    prim = b.primitive(positions, list(indices), normals)
    if mode is not None:
        prim["mode"] = mode
    b.node({"mesh": b.mesh(name, [prim])})
    b.scene([0])
    return b


def test_files():
    d = "tests/data/"
    m = d + "malformed/"

    glb = triangle().glb()
    write(d + "triangle.glb", glb)
    write(d + "triangle-external.gltf", triangle().gltf("triangle.bin"))
    write(d + "triangle.bin", triangle().padded_bin())

    # transforms.gltf: mesh 0 (with normals) instanced by a mirrored node and by a child of a
    # rotated parent; mesh 1 has no normals (they are generated).
    b = Builder()
    tri = b.mesh("Tri", [b.primitive(TRI, [0, 1, 2], UP)])
    bare = b.mesh("TriNoNormals", [b.primitive(TRI, [0, 1, 2])])
    s = math.sqrt(0.5)
    b.node({"name": "Mirror", "mesh": tri, "translation": [3.0, 0.0, 0.0], "scale": [-1.0, 1.0, 1.0]})
    b.node({"name": "Parent", "translation": [0.0, 2.0, 0.0], "rotation": [0.0, 0.0, s, s], "children": [2]})
    b.node({"name": "Child", "mesh": tri, "translation": [1.0, 0.0, 0.0], "scale": [2.0, 2.0, 2.0]})
    b.node({"name": "NoNormals", "mesh": bare, "translation": [0.0, 0.0, -1.0]})
    b.scene([0, 1, 3])
    write(d + "transforms.gltf", b.gltf())

    # degenerate.gltf: one good triangle, one zero-area, one with a repeated index.
    # A second mesh, "Flat", has only degenerate triangles: counted, and no error since the
    # scene keeps a triangle.
    pts = TRI + [[2.0, 0.0, 0.0], [3.0, 0.0, 0.0], [4.0, 0.0, 0.0]]
    b = triangle("Mixed", pts, (0, 1, 2, 3, 4, 5, 0, 0, 1), UP * 2)
    flat = b.mesh("Flat", [b.primitive(pts[3:], [0, 1, 2, 1, 1, 2])])
    b.node({"mesh": flat})
    b.scene([0, 1])
    write(d + "degenerate.gltf", b.gltf())

    # textured.gltf: two materials with base colour textures (one warning), image never read.
    b = triangle("Textured")
    b.doc["meshes"][0]["primitives"][0]["material"] = 0
    b.doc["images"] = [{"uri": "checker.png"}]
    b.doc["textures"] = [{"source": 0}]
    for name in ("wood", "stone"):
        b.material({"name": name, "pbrMetallicRoughness": {"baseColorTexture": {"index": 0}}})
    write(d + "textured.gltf", b.gltf())

    # lights.gltf: every punctual light kind on transformed nodes, an orthographic camera.
    b = triangle("Floor")
    b.doc["extensionsUsed"] = ["KHR_lights_punctual"]
    b.doc["extensions"] = {
        "KHR_lights_punctual": {
            "lights": [
                {"type": "point", "color": [1.0, 0.5, 0.25], "intensity": 4.0},
                {"type": "spot", "intensity": 10.0, "spot": {"innerConeAngle": 0.1, "outerConeAngle": 0.5}},
                {"type": "directional", "color": [0.5, 0.5, 1.0], "intensity": 2.0},
                {"type": "spot", "spot": {}},
            ]
        }
    }
    b.doc["cameras"] = [{"type": "orthographic", "orthographic": {"xmag": 1.0, "ymag": 1.0, "zfar": 10.0, "znear": 0.1}}]
    ext = lambda i: {"KHR_lights_punctual": {"light": i}}
    b.node({"name": "Point", "translation": [1.0, 2.0, 3.0], "extensions": ext(0)})
    down = [-s, 0.0, 0.0, s]  # -90 degrees about x: local -z becomes world -y
    b.node({"name": "Spot", "translation": [0.0, 5.0, 0.0], "rotation": down, "extensions": ext(1)})
    b.node({"name": "Scaled", "scale": [3.0, 3.0, 3.0], "children": [4]})
    b.node({"name": "Sun", "extensions": ext(2)})
    b.node({"name": "DefaultSpot", "translation": [0.0, 1.0, 0.0], "extensions": ext(3)})
    b.node({"name": "Ortho", "camera": 0})
    b.scene([0, 1, 2, 3, 5, 6])
    write(d + "lights.gltf", b.gltf())

    # sparse.gltf: POSITION is all sparse (no buffer view): zeros with vertices 1 and 2 set.
    b = Builder()
    sparse_indices = b.view(struct.pack("<2H", 1, 2) + b"\0\0")
    sparse_values = b.view(struct.pack("<6f", *TRI[1], *TRI[2]))
    pos = b._add("accessors", {
        "componentType": FLOAT, "count": 3, "type": "VEC3", "min": [0.0, 0.0, 0.0], "max": [1.0, 1.0, 0.0],
        "sparse": {
            "count": 2,
            "indices": {"bufferView": sparse_indices, "componentType": UNSIGNED_SHORT},
            "values": {"bufferView": sparse_values},
        },
    })
    b.node({"mesh": b.mesh("Sparse", [{"attributes": {"POSITION": pos}, "mode": 5}])})  # a strip
    b.scene([0])
    write(d + "sparse.gltf", b.gltf())

    # ---- malformed corpus ----
    write(m + "truncated.glb", glb[: len(glb) // 2])
    bad = bytearray(glb)
    json_length = struct.unpack_from("<I", glb, 12)[0]
    struct.pack_into("<I", bad, 20 + json_length, 0x10000)  # the BIN chunk's length field
    write(m + "glb-chunk-past-end.glb", bytes(bad))

    # accessor 2 (POSITION) starts 24 bytes into a 36-byte view.
    b = Builder()
    idx = b.indices([0, 1, 2])
    nrm = b.normals(UP)
    pos = b.positions(TRI)
    b.doc["accessors"][pos]["byteOffset"] = 24
    prim = {"attributes": {"POSITION": pos, "NORMAL": nrm}, "indices": idx}
    b.node({"mesh": b.mesh("Past", [prim])})
    b.scene([0])
    write(m + "accessor-past-view.gltf", b.gltf())

    write(m + "index-out-of-range.gltf", triangle("Tri", indices=(0, 1, 7)).gltf())
    nan = [[0.0, 0.0, 0.0], [float("nan"), 0.0, 0.0], [0.0, 1.0, 0.0]]
    write(m + "nan-position.gltf", triangle("NaN", nan).gltf())
    inf = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, float("inf"), 0.0]]
    write(m + "inf-position.gltf", triangle("Inf", inf).gltf())
    flat = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [2.0, 0.0, 0.0]]
    write(m + "zero-area-only.gltf", triangle("Flat", flat, (0, 1, 2, 0, 0, 1)).gltf())

    b = triangle("Loop")
    b.doc["nodes"] = [{"name": "A", "children": [1]}, {"name": "B", "mesh": 0, "children": [0]}]
    write(m + "node-cycle.gltf", b.gltf())

    write(m + "missing-buffer-file.gltf", triangle().gltf("missing.bin"))

    doc = triangle().document()
    uri = doc["buffers"][0]["uri"]
    comma = uri.index(",") + 1
    doc["buffers"][0]["uri"] = uri[: comma + 4] + "!!!!" + uri[comma + 8 :]  # right length
    write(m + "bad-base64.gltf", dumps(doc))

    for ext, name in (
        ("KHR_draco_mesh_compression", "draco-required.gltf"),
        ("KHR_mesh_quantization", "quantization-required.gltf"),
    ):
        doc = triangle().document()
        doc["extensionsUsed"] = [ext]
        doc["extensionsRequired"] = [ext]
        write(m + name, dumps(doc))

    text = triangle().gltf().replace(b"veach assets", b"veach \xff\xfe assets")
    write(m + "invalid-utf8.gltf", text)
    write(m + "empty.gltf", b"")

    doc = triangle().document()
    doc["buffers"][0]["byteLength"] = 10**15
    doc["buffers"][0]["uri"] = "data:application/octet-stream;base64,AAAAAAAAAAAAAAAA"
    write(m + "huge-buffer.gltf", dumps(doc))

    write(m + "points-mode.gltf", triangle("Dots", mode=0).gltf())

    doc = triangle("NoPosition").document()
    del doc["meshes"][0]["primitives"][0]["attributes"]["POSITION"]
    write(m + "missing-position.gltf", dumps(doc))


if __name__ == "__main__":
    cornell_box()
    cornell_specular()
    caustic_point()
    indirect_room()
    veach_mis()
    glossy_corner()
    furnace()
    sds_caustic()
    test_files()
