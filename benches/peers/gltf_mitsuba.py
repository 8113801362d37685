"""Veach's glTF scenes as Mitsuba 3 scenes.

Reads the glTF 2.0 subset that `assets/scenes/` uses (one embedded or external buffer,
triangle primitives with POSITION, NORMAL and indices, node trees with matrices or TRS, one
perspective camera, emissive materials, KHR_lights_punctual) and returns a dictionary for
`mitsuba.load_dict`, writing each primitive as a PLY file.

Materials map onto Mitsuba's plugins where the two models agree exactly, and are flagged
`approximate` where they do not (`convert` returns the list of such notes):

- Lambert (metallic 0, no transmission, KHR_materials_specular.specularFactor 0): `diffuse`.
- Metal (metallic 1): `principled` with metallic 1, which is glTF's f_metal: GGX with
  alpha = roughness^2, the separable Smith G, Schlick's Fresnel from F0 = baseColor to 1.
  Mitsuba clamps alpha to 1e-3, so roughness 0 is a very narrow lobe, not Veach's mirror.
- Smooth glass (transmission 1, roughness 0): `dielectric` (`thindielectric` without
  KHR_materials_volume), baseColor as its transmittance.
- Anything else (a glossy dielectric layer over Lambert, mixtures): `principled` with the
  same base colour, roughness and F0: approximate (its diffuse is Disney's, not glTF's
  (1 - F) Lambert).

Reflecting BSDFs are wrapped in `twosided`: Veach shades both faces of a surface. Area lights
emit from the front face (the shading normal's side), as Veach's one-sided emission does;
double-sided emitters are flagged. Punctual intensities are radiometric in Veach's scenes
(W/sr for point and spot lights, W/m^2 for directional ones), which is what Mitsuba takes.
"""

import base64
import json
import math
import os
import struct

import numpy as np

COMPONENTS = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT4": 16}
DTYPES = {5120: np.int8, 5121: np.uint8, 5122: np.int16, 5123: np.uint16, 5125: np.uint32, 5126: np.float32}


def _buffers(gltf, base_dir):
    out = []
    for b in gltf["buffers"]:
        uri = b["uri"]
        if uri.startswith("data:"):
            out.append(base64.b64decode(uri.split(",", 1)[1]))
        else:
            with open(os.path.join(base_dir, uri), "rb") as f:
                out.append(f.read())
    return out


def _accessor(gltf, buffers, index):
    a = gltf["accessors"][index]
    view = gltf["bufferViews"][a["bufferView"]]
    dtype = np.dtype(DTYPES[a["componentType"]])
    n = COMPONENTS[a["type"]]
    stride = view.get("byteStride", dtype.itemsize * n)
    start = view.get("byteOffset", 0) + a.get("byteOffset", 0)
    data = buffers[view["buffer"]]
    rows = []
    for i in range(a["count"]):
        o = start + i * stride
        rows.append(np.frombuffer(data, dtype=dtype, count=n, offset=o))
    return np.array(rows).reshape(a["count"], n)


def _local(node):
    if "matrix" in node:
        return np.array(node["matrix"], dtype=np.float64).reshape(4, 4).T
    t = np.array(node.get("translation", [0, 0, 0]), dtype=np.float64)
    x, y, z, w = node.get("rotation", [0, 0, 0, 1])
    s = np.array(node.get("scale", [1, 1, 1]), dtype=np.float64)
    r = np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )
    m = np.eye(4)
    m[:3, :3] = r * s
    m[:3, 3] = t
    return m


def _walk(gltf):
    """(node, world matrix) for every node of the default scene."""
    scene = gltf["scenes"][gltf.get("scene", 0)]
    stack = [(i, np.eye(4)) for i in scene["nodes"]]
    while stack:
        i, parent = stack.pop()
        node = gltf["nodes"][i]
        world = parent @ _local(node)
        yield node, world
        stack.extend((c, world) for c in node.get("children", []))


def _write_ply(path, positions, normals, faces):
    with open(path, "wb") as f:
        head = ["ply", "format binary_little_endian 1.0", f"element vertex {len(positions)}"]
        head += ["property float x", "property float y", "property float z"]
        if normals is not None:
            head += ["property float nx", "property float ny", "property float nz"]
        head += [f"element face {len(faces)}", "property list uchar int vertex_indices", "end_header"]
        f.write(("\n".join(head) + "\n").encode())
        verts = positions if normals is None else np.hstack([positions, normals])
        f.write(verts.astype("<f4").tobytes())
        for tri in faces:
            f.write(struct.pack("<Biii", 3, *(int(v) for v in tri)))


def _rgb(v):
    return {"type": "rgb", "value": [float(c) for c in v[:3]]}


def _material(m, notes):
    """(bsdf, area-light radiance or None) of glTF material `m`."""
    ext = m.get("extensions", {})
    pbr = m.get("pbrMetallicRoughness", {})
    base = pbr.get("baseColorFactor", [1, 1, 1, 1])
    metallic = pbr.get("metallicFactor", 1.0)
    rough = pbr.get("roughnessFactor", 1.0)
    transmission = ext.get("KHR_materials_transmission", {}).get("transmissionFactor", 0.0)
    ior = ext.get("KHR_materials_ior", {}).get("ior", 1.5)
    spec = ext.get("KHR_materials_specular", {}).get("specularFactor", 1.0)
    strength = ext.get("KHR_materials_emissive_strength", {}).get("emissiveStrength", 1.0)
    emissive = [c * strength for c in m.get("emissiveFactor", [0, 0, 0])]
    name = m.get("name", "?")
    if metallic == 1.0:
        bsdf = {"type": "principled", "base_color": _rgb(base), "metallic": 1.0, "roughness": rough}
    elif metallic == 0.0 and transmission == 1.0 and rough == 0.0:
        thin = "KHR_materials_volume" not in ext
        bsdf = {
            "type": "thindielectric" if thin else "dielectric",
            "int_ior": ior,
            "ext_ior": 1.0,
            "specular_transmittance": _rgb(base),
        }
    elif metallic == 0.0 and transmission == 0.0 and spec == 0.0:
        bsdf = {"type": "diffuse", "reflectance": _rgb(base)}
    else:
        f0 = ((ior - 1) / (ior + 1)) ** 2 * spec
        bsdf = {
            "type": "principled",
            "base_color": _rgb(base),
            "metallic": float(metallic),
            "roughness": float(rough),
            "spec_trans": float(transmission),
        }
        if transmission > 0:
            bsdf["eta"] = ior
        else:
            bsdf["specular"] = f0 / 0.08
        notes.append(f"material {name!r}: approximate (Mitsuba's principled BSDF)")
    if bsdf["type"] in ("diffuse", "principled") and transmission == 0.0:
        bsdf = {"type": "twosided", "bsdf": bsdf}
    light = None
    if max(emissive) > 0:
        light = _rgb(emissive)
        if m.get("doubleSided"):
            notes.append(f"material {name!r}: double-sided emission, Mitsuba emits from the front only")
    return bsdf, light


def convert(path, work_dir, width, height, max_depth, integrator="path", spp=16, sampler="independent"):
    """Mitsuba scene dictionary of the glTF at `path` (PLY files written to `work_dir`),
    and the list of notes on what is approximate."""
    base_dir = os.path.dirname(os.path.abspath(path))
    with open(path) as f:
        gltf = json.load(f)
    buffers = _buffers(gltf, base_dir)
    os.makedirs(work_dir, exist_ok=True)
    notes = []
    materials = [_material(m, notes) for m in gltf.get("materials", [])]
    lights = gltf.get("extensions", {}).get("KHR_lights_punctual", {}).get("lights", [])
    scene = {"type": "scene"}
    camera = None
    count = 0
    for node, world in _walk(gltf):
        if "camera" in node and camera is None:
            camera = (gltf["cameras"][node["camera"]], world)
        if "mesh" in node:
            for p in gltf["meshes"][node["mesh"]]["primitives"]:
                if p.get("mode", 4) != 4:
                    notes.append("a non-triangle primitive was skipped")
                    continue
                pos = _accessor(gltf, buffers, p["attributes"]["POSITION"]).astype(np.float64)
                pos = (world[:3, :3] @ pos.T).T + world[:3, 3]
                nrm = None
                if "NORMAL" in p["attributes"]:
                    nrm = _accessor(gltf, buffers, p["attributes"]["NORMAL"]).astype(np.float64)
                    nrm = (np.linalg.inv(world[:3, :3]).T @ nrm.T).T
                    nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
                if "indices" in p:
                    idx = _accessor(gltf, buffers, p["indices"]).reshape(-1, 3)
                else:
                    idx = np.arange(len(pos)).reshape(-1, 3)
                if np.linalg.det(world[:3, :3]) < 0:
                    idx = idx[:, ::-1]
                ply = os.path.join(work_dir, f"mesh{count}.ply")
                _write_ply(ply, pos, nrm, idx)
                bsdf, light = materials[p["material"]] if "material" in p else (
                    {"type": "twosided", "bsdf": {"type": "diffuse"}}, None)
                shape = {"type": "ply", "filename": ply, "bsdf": bsdf}
                if light is not None:
                    shape["emitter"] = {"type": "area", "radiance": light}
                scene[f"shape{count}"] = shape
                count += 1
        ext = node.get("extensions", {}).get("KHR_lights_punctual")
        if ext is not None:
            l = lights[ext["light"]]
            power = [c * l.get("intensity", 1.0) for c in l.get("color", [1, 1, 1])]
            origin = world[:3, 3]
            forward = -world[:3, 2] / np.linalg.norm(world[:3, 2])
            key = f"light{len(scene)}"
            if l["type"] == "point":
                scene[key] = {"type": "point", "position": origin.tolist(), "intensity": _rgb(power)}
            elif l["type"] == "directional":
                scene[key] = {"type": "directional", "direction": forward.tolist(), "irradiance": _rgb(power)}
            else:
                spot = l.get("spot", {})
                outer = math.degrees(spot.get("outerConeAngle", math.pi / 4))
                inner = math.degrees(spot.get("innerConeAngle", 0.0))
                import mitsuba as mi

                scene[key] = {
                    "type": "spot",
                    "intensity": _rgb(power),
                    "cutoff_angle": outer,
                    "beam_width": inner,
                    "to_world": mi.ScalarTransform4f().look_at(
                        origin=origin.tolist(), target=(origin + forward).tolist(), up=[0, 1, 0]
                    ),
                }
                notes.append("spot light: approximate (Mitsuba's falloff differs from glTF's)")
    if camera is None:
        raise ValueError(f"{path}: no camera")
    cam, world = camera
    yfov = cam["perspective"]["yfov"]
    # glTF cameras look down -Z with +X right; Mitsuba's look down +Z with +X left: the same
    # frame turned half a turn about Y.
    to_world = world @ np.diag([-1.0, 1.0, -1.0, 1.0])
    import mitsuba as mi

    scene["sensor"] = {
        "type": "perspective",
        "fov": math.degrees(yfov),
        "fov_axis": "y",
        "near_clip": 1e-3,
        "to_world": mi.ScalarTransform4f(to_world.tolist()),
        "film": {
            "type": "hdrfilm",
            "width": width,
            "height": height,
            "rfilter": {"type": "box"},
            "pixel_format": "rgb",
        },
        "sampler": {"type": sampler, "sample_count": spp},
    }
    scene["integrator"] = {"type": integrator, "max_depth": max_depth}
    return scene, notes
