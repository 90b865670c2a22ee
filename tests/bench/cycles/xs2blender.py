# xs2blender.py: builds an xsfarm scene (SCENE.md JSON) as a Blender scene and renders it with
# Cycles on the CPU into a float32 OpenEXR of raw linear radiance. Runs inside Blender:
#
#   blender -b --factory-startup --python-exit-code 1 --python xs2blender.py -- \
#       SCENE.json OUT.exr --spp N [--seed S] [--threads T] [--width W] [--save-blend F]
#
# Axes: our world is Y-up, Blender's Z-up; a point (x, y, z) of ours is (x, -z, y) in Blender
# (a rotation, so handedness and lengths are kept). Unit factors (README.md in this folder,
# each measured): point/spot energy = 4*pi*I; area light energy = 4*A*L; sun strength = E;
# emission and background strength = radiance; volume densities = sigma per unit.
import argparse
import json
import math
import os
import struct
import sys

import bpy

# Measured unit conventions (tests/bench/cycles/README.md).
POINT_W_PER_I = 4.0 * math.pi  # Blender point/spot "W" per W/sr of radiant intensity
SPOT_UNDO_COS = True  # divide out Cycles' extra cos factor of spot lights (README.md)
LIGHT_BLOCKERS = True  # a black quad behind each area light, as ours is opaque (README.md)
AREA_W_PER_LA = 4.0  # Blender area "W" per (radiance * area), measured (README.md)


def conv(p):
    """Our Y-up point or vector to Blender's Z-up frame."""
    return (p[0], -p[2], p[1])


def sub(a, b):
    return [a[i] - b[i] for i in range(3)]


def cross(a, b):
    return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]


def dot(a, b):
    return sum(a[i] * b[i] for i in range(3))


def norm(a):
    n = math.sqrt(dot(a, a))
    return [x / n for x in a]


def frame_matrix(x, y, z, t):
    """4x4 matrix (mathutils) with columns x, y, z (Blender frame) and translation t."""
    from mathutils import Matrix
    return Matrix(((x[0], y[0], z[0], t[0]), (x[1], y[1], z[1], t[1]),
                   (x[2], y[2], z[2], t[2]), (0, 0, 0, 1)))


def rgb_split(v):
    """An RGB triple as (colour with max 1, scale)."""
    m = max(v)
    if m <= 0:
        return (0.0, 0.0, 0.0), 0.0
    return tuple(c / m for c in v), m


# ---------------------------------------------------------------- materials (surfaces)

def new_material(name):
    m = bpy.data.materials.new(name)
    m.use_nodes = True
    nt = m.node_tree
    for n in list(nt.nodes):
        nt.nodes.remove(n)
    out = nt.nodes.new("ShaderNodeOutputMaterial")
    out.target = "CYCLES"
    return m, nt, out


def surface_material(name, d):
    m, nt, out = new_material(name)
    t = d["type"]
    if t == "diffuse":
        b = nt.nodes.new("ShaderNodeBsdfDiffuse")
        b.inputs["Color"].default_value = (*d["albedo"], 1)
        b.inputs["Roughness"].default_value = 0.0
        nt.links.new(b.outputs[0], out.inputs["Surface"])
    elif t == "conductor":
        # Ours: GGX, alpha = roughness^2, Schlick F(cos(wo,h)) tinted by albedo. Cycles' Glossy
        # GGX takes the same roughness (alpha = r^2) and a constant colour; we feed it
        # albedo + (1 - albedo) (1 - cos(wo, n))^5, Schlick at the normal (exact for mirrors).
        rough = d.get("roughness", 0.0)
        b = nt.nodes.new("ShaderNodeBsdfGlossy")
        b.distribution = "SHARP" if rough == 0 else "GGX"
        b.inputs["Roughness"].default_value = rough
        lw = nt.nodes.new("ShaderNodeLayerWeight")
        lw.inputs["Blend"].default_value = 0.5
        pw = nt.nodes.new("ShaderNodeMath")
        pw.operation = "POWER"
        pw.inputs[1].default_value = 5.0
        nt.links.new(lw.outputs["Facing"], pw.inputs[0])
        mix = nt.nodes.new("ShaderNodeMixRGB")
        mix.blend_type = "MIX"
        nt.links.new(pw.outputs[0], mix.inputs["Fac"])
        mix.inputs["Color1"].default_value = (*d["albedo"], 1)
        mix.inputs["Color2"].default_value = (1, 1, 1, 1)
        nt.links.new(mix.outputs[0], b.inputs["Color"])
        nt.links.new(b.outputs[0], out.inputs["Surface"])
    elif t == "dielectric":
        b = nt.nodes.new("ShaderNodeBsdfGlass")
        b.distribution = "SHARP"
        b.inputs["IOR"].default_value = d.get("ior", 1.5)
        nt.links.new(b.outputs[0], out.inputs["Surface"])
    elif t == "emissive":
        col, s = rgb_split(d["radiance"])
        e = nt.nodes.new("ShaderNodeEmission")
        e.inputs["Color"].default_value = (*col, 1)
        e.inputs["Strength"].default_value = s
        nt.links.new(e.outputs[0], out.inputs["Surface"])
        if hasattr(m.cycles, "emission_sampling"):
            m.cycles.emission_sampling = "BOTH"
        if hasattr(m.cycles, "sample_as_light"):
            m.cycles.sample_as_light = True
    else:
        raise SystemExit("xs2blender: material type %s not supported" % t)
    return m


# ---------------------------------------------------------------- geometry

def mesh_object(name, verts, faces, mat, smooth=False):
    me = bpy.data.meshes.new(name)
    me.from_pydata([conv(v) for v in verts], [], faces)
    me.update()
    if smooth:
        for p in me.polygons:
            p.use_smooth = True
    ob = bpy.data.objects.new(name, me)
    bpy.context.scene.collection.objects.link(ob)
    if mat is not None:
        me.materials.append(mat)
    return ob


def uv_sphere(center, r, seg=256, rings=128):
    verts = [[center[0], center[1] + r, center[2]]]
    for i in range(1, rings):
        th = math.pi * i / rings
        for j in range(seg):
            ph = 2 * math.pi * j / seg
            verts.append([center[0] + r * math.sin(th) * math.cos(ph),
                          center[1] + r * math.cos(th),
                          center[2] + r * math.sin(th) * math.sin(ph)])
    verts.append([center[0], center[1] - r, center[2]])
    faces = []
    bot = len(verts) - 1
    for j in range(seg):
        faces.append((0, 1 + (j + 1) % seg, 1 + j))
    for i in range(rings - 2):
        a, b = 1 + i * seg, 1 + (i + 1) * seg
        for j in range(seg):
            k = (j + 1) % seg
            faces.append((a + j, a + k, b + k, b + j))
    a = 1 + (rings - 2) * seg
    for j in range(seg):
        faces.append((a + j, a + (j + 1) % seg, bot))
    return verts, faces


def read_ply(path):
    with open(path, "rb") as f:
        data = f.read()
    end = data.index(b"end_header") + len(b"end_header")
    while data[end:end + 1] in (b"\r", b"\n"):
        end += 1
        if data[end - 1:end] == b"\n":
            break
    header = data[:end].decode("ascii", "replace").split("\n")
    fmt, elems = "ascii", []
    for line in header:
        w = line.split()
        if not w:
            continue
        if w[0] == "format":
            fmt = w[1]
        elif w[0] == "element":
            elems.append([w[1], int(w[2]), []])
        elif w[0] == "property":
            elems[-1][2].append(w[1:])
    sizes = {"char": "b", "uchar": "B", "int8": "b", "uint8": "B", "short": "h", "ushort": "H",
             "int16": "h", "uint16": "H", "int": "i", "uint": "I", "int32": "i", "uint32": "I",
             "float": "f", "float32": "f", "double": "d", "float64": "d"}
    verts, faces, has_n = [], [], False
    if fmt == "ascii":
        toks = data[end:].split()
        pos = 0
        for name, count, props in elems:
            for _ in range(count):
                rec = {}
                for p in props:
                    if p[0] == "list":
                        k = int(toks[pos]); pos += 1
                        rec[p[-1]] = [int(t) for t in toks[pos:pos + k]]; pos += k
                    else:
                        rec[p[-1]] = float(toks[pos]); pos += 1
                store_ply(name, rec, verts, faces)
    else:
        bo = "<" if fmt == "binary_little_endian" else ">"
        pos = end
        for name, count, props in elems:
            for _ in range(count):
                rec = {}
                for p in props:
                    if p[0] == "list":
                        k = struct.unpack_from(bo + sizes[p[1]], data, pos)[0]
                        pos += struct.calcsize(sizes[p[1]])
                        c = sizes[p[2]]
                        rec[p[-1]] = list(struct.unpack_from(bo + c * k, data, pos))
                        pos += k * struct.calcsize(c)
                    else:
                        c = sizes[p[0]]
                        rec[p[-1]] = struct.unpack_from(bo + c, data, pos)[0]
                        pos += struct.calcsize(c)
                store_ply(name, rec, verts, faces)
    for name, count, props in elems:
        if name == "vertex" and any(p[-1] == "nx" for p in props):
            has_n = True
    return verts, faces, has_n


def store_ply(name, rec, verts, faces):
    if name == "vertex":
        verts.append([rec["x"], rec["y"], rec["z"]])
    elif name == "face":
        faces.append(tuple(rec.get("vertex_indices", rec.get("vertex_index", []))))


def read_obj(path):
    verts, faces, has_n = [], [], False
    with open(path) as f:
        for line in f:
            w = line.split()
            if not w:
                continue
            if w[0] == "v":
                verts.append([float(x) for x in w[1:4]])
            elif w[0] == "vn":
                has_n = True
            elif w[0] == "f":
                idx = [int(t.split("/")[0]) for t in w[1:]]
                faces.append(tuple(i - 1 if i > 0 else len(verts) + i for i in idx))
    return verts, faces, has_n


def transform_points(verts, t):
    s = t.get("scale", 1)
    s = [s, s, s] if not isinstance(s, list) else s
    rx, ry, rz = [math.radians(a) for a in t.get("rotate_deg", [0, 0, 0])]
    tr = t.get("translate", [0, 0, 0])
    out = []
    for v in verts:
        x, y, z = v[0] * s[0], v[1] * s[1], v[2] * s[2]
        y, z = y * math.cos(rx) - z * math.sin(rx), y * math.sin(rx) + z * math.cos(rx)
        x, z = x * math.cos(ry) + z * math.sin(ry), -x * math.sin(ry) + z * math.cos(ry)
        x, y = x * math.cos(rz) - y * math.sin(rz), x * math.sin(rz) + y * math.cos(rz)
        out.append([x + tr[0], y + tr[1], z + tr[2]])
    return out


# ---------------------------------------------------------------- lights

def add_light(kind, name, matrix, color, energy):
    ld = bpy.data.lights.new(name, kind)
    ld.color = color
    ld.energy = energy
    ld.cycles.cast_shadow = True
    ld.cycles.use_multiple_importance_sampling = True
    ob = bpy.data.objects.new(name, ld)
    ob.matrix_world = matrix
    bpy.context.scene.collection.objects.link(ob)
    return ld, ob


def aim_matrix(pos, d):
    """Blender frame whose -Z is direction d (both already in Blender axes)."""
    z = norm([-c for c in d])
    a = [1, 0, 0] if abs(z[0]) < 0.9 else [0, 1, 0]
    x = norm(cross(a, z))
    y = cross(z, x)
    return frame_matrix(x, y, z, pos)


def undo_spot_cos(ld, axis):
    """Cycles 3.4 multiplies a spot's intensity by cos(angle to its axis); ours does not. The
    light's shader divides it out: at a light sample, Geometry's Normal is the unit direction
    from the light to the shading point (measured: README.md)."""
    ld.use_nodes = True
    nt = ld.node_tree
    em = nt.nodes.get("Emission")
    geo = nt.nodes.new("ShaderNodeNewGeometry")
    dp = nt.nodes.new("ShaderNodeVectorMath")
    dp.operation = "DOT_PRODUCT"
    nt.links.new(geo.outputs["Normal"], dp.inputs[0])
    dp.inputs[1].default_value = axis
    inv = node_math(nt, "DIVIDE", 1.0, node_math(nt, "ABSOLUTE", dp.outputs["Value"]))
    nt.links.new(inv, em.inputs["Strength"])


def black_material():
    m = bpy.data.materials.get("xs_black")
    if m is None:
        m = surface_material("xs_black", {"type": "diffuse", "albedo": [0, 0, 0]})
    return m


def build_lights(scene_json, world_nt, bg):
    env = [0.0, 0.0, 0.0]
    for i, l in enumerate(scene_json.get("lights", [])):
        t = l["type"]
        if t in ("point", "spot"):
            col, s = rgb_split(l["intensity"])
            p = conv(l["position"])
            if t == "point":
                ld, _ = add_light("POINT", "point%d" % i, aim_matrix(p, [0, 0, -1]), col,
                                  POINT_W_PER_I * s)
            else:
                ld, _ = add_light("SPOT", "spot%d" % i, aim_matrix(p, conv(l["direction"])), col,
                                  POINT_W_PER_I * s)
                cone = math.radians(l["cone_deg"])
                inner = math.radians(max(0.0, l["cone_deg"] - l.get("falloff_deg", 0.0)))
                ld.spot_size = 2 * cone
                # Cycles: smoothstep over cos in [cos(cone), cos(cone) + (1-cos(cone))*blend]
                ld.spot_blend = (math.cos(inner) - math.cos(cone)) / (1 - math.cos(cone))
                ld.show_cone = False
                if SPOT_UNDO_COS:
                    undo_spot_cos(ld, conv(norm(l["direction"])))
            ld.shadow_soft_size = 0.0
        elif t == "quad":
            u, v = l["edge_u"], l["edge_v"]
            lu, lv = math.sqrt(dot(u, u)), math.sqrt(dot(v, v))
            if abs(dot(u, v)) > 1e-6 * lu * lv:
                raise SystemExit("xs2blender: quad light %d: edges not orthogonal" % i)
            c = [l["origin"][k] + 0.5 * (u[k] + v[k]) for k in range(3)]
            n = norm(cross(u, v))
            # Blender area lights emit along local -Z: X = u, Y = -v, Z = -n.
            bu, bv, bn = conv(norm(u)), conv(norm(v)), conv(n)
            m = frame_matrix(bu, [-x for x in bv], [-x for x in bn], conv(c))
            col, s = rgb_split(l["radiance"])
            ld, ob = add_light("AREA", "quad%d" % i, m, col, AREA_W_PER_LA * s * lu * lv)
            ld.shape = "RECTANGLE"
            ld.size, ld.size_y = lu, lv
            if hasattr(ld, "spread"):
                ld.spread = math.pi
            if hasattr(ob, "visible_camera"):
                ob.visible_camera = True
            if LIGHT_BLOCKERS:
                # Our quad light is an opaque surface (emitting in front, black behind) that
                # ends paths and blocks shadow rays; a Cycles area light is not geometry. A
                # black quad just behind it makes Cycles see the same (README.md).
                off = [-1e-4 * max(lu, lv) * x for x in n]
                o = [l["origin"][k] + off[k] for k in range(3)]
                verts = [o, [o[k] + u[k] for k in range(3)], [o[k] + u[k] + v[k] for k in range(3)],
                         [o[k] + v[k] for k in range(3)]]
                mesh_object("quad%d_blocker" % i, verts, [(0, 1, 2, 3)], black_material())
        elif t == "directional":
            col, s = rgb_split(l["irradiance"])
            ld, _ = add_light("SUN", "sun%d" % i, aim_matrix([0, 0, 0], conv(l["direction"])),
                              col, s)
            ld.angle = 0.0
        elif t == "environment":
            env = [env[k] + l["radiance"][k] for k in range(3)]
    col, s = rgb_split(env)
    bg.inputs["Color"].default_value = (*col, 1)
    bg.inputs["Strength"].default_value = s
    return env


# ---------------------------------------------------------------- media

def node_math(nt, op, a, b=None):
    n = nt.nodes.new("ShaderNodeMath")
    n.operation = op
    for k, x in enumerate((a, b)):
        if x is None:
            continue
        if isinstance(x, (int, float)):
            n.inputs[k].default_value = x
        else:
            nt.links.new(x, n.inputs[k])
    return n.outputs[0]


def density_socket(nt, d):
    """Shader nodes computing our density at the shading point; None if not expressible."""
    t = d["type"]
    if t == "constant":
        return None, d.get("value", 1.0)
    geo = nt.nodes.new("ShaderNodeNewGeometry")
    # Back to our axes: ours = (bx, bz, -by).
    sep = nt.nodes.new("ShaderNodeSeparateXYZ")
    nt.links.new(geo.outputs["Position"], sep.inputs[0])
    X, Y = sep.outputs["X"], sep.outputs["Z"]
    Z = node_math(nt, "MULTIPLY", sep.outputs["Y"], -1.0)
    if t == "height_exp":
        e = node_math(nt, "MULTIPLY", node_math(nt, "SUBTRACT", Y, d.get("y0", 0.0)),
                      -d["falloff"])
        return node_math(nt, "MULTIPLY", node_math(nt, "EXPONENT", e), d["base"]), None
    if t == "linear":
        g = d["gradient"]
        s = node_math(nt, "MULTIPLY", X, g[0])
        s = node_math(nt, "ADD", s, node_math(nt, "MULTIPLY", Y, g[1]))
        s = node_math(nt, "ADD", s, node_math(nt, "MULTIPLY", Z, g[2]))
        s = node_math(nt, "ADD", s, d.get("offset", 0.0))
        return node_math(nt, "MAXIMUM", s, 0.0), None
    if t == "blobs":
        total = None
        for b in d["blobs"]:
            c = conv(b["center"])
            dist = nt.nodes.new("ShaderNodeVectorMath")
            dist.operation = "DISTANCE"
            nt.links.new(geo.outputs["Position"], dist.inputs[0])
            dist.inputs[1].default_value = c
            q = node_math(nt, "DIVIDE", dist.outputs["Value"], b["radius"])
            term = node_math(nt, "MULTIPLY",
                             node_math(nt, "EXPONENT",
                                       node_math(nt, "MULTIPLY",
                                                 node_math(nt, "MULTIPLY", q, q), -1.0)),
                             b["density"])
            total = term if total is None else node_math(nt, "ADD", total, term)
        return total, None
    raise SystemExit("xs2blender: density type %s is not expressible in Cycles nodes" % t)


def volume_material(name, med, step_rate):
    """Volume Absorption + Scatter (+ Emission): sigma_a, sigma_s per unit density, HG g."""
    m, nt, out = new_material(name)
    sa, ss = med.get("sigma_a", [0, 0, 0]), med.get("sigma_s", [0, 0, 0])
    le = med.get("emission", [0, 0, 0])
    dens, const = density_socket(nt, med.get("density", {"type": "constant", "value": 1.0}))
    if const is not None:
        m.cycles.homogeneous_volume = True
    shaders = []
    for kind, sig in (("abs", sa), ("sca", ss), ("emi", [sa[k] * le[k] for k in range(3)])):
        D = max(sig)
        if D <= 0:
            continue
        if kind == "abs":
            n = nt.nodes.new("ShaderNodeVolumeAbsorption")
            # Cycles: sigma_a = (1 - colour) * density
            n.inputs["Color"].default_value = (*[1 - s / D for s in sig], 1)
            dsock = n.inputs["Density"]
        elif kind == "sca":
            n = nt.nodes.new("ShaderNodeVolumeScatter")
            n.inputs["Color"].default_value = (*[s / D for s in sig], 1)
            n.inputs["Anisotropy"].default_value = med.get("g", 0.0)
            dsock = n.inputs["Density"]
        else:
            # Ours: dL/ds gains sigma_a * Le * density; Cycles emission: colour * strength.
            n = nt.nodes.new("ShaderNodeEmission")
            n.inputs["Color"].default_value = (*[s / D for s in sig], 1)
            dsock = n.inputs["Strength"]
        if const is not None:
            dsock.default_value = D * const
        else:
            nt.links.new(node_math(nt, "MULTIPLY", dens, D), dsock)
        shaders.append(n.outputs[0])
    acc = shaders[0] if shaders else None
    for s in shaders[1:]:
        add = nt.nodes.new("ShaderNodeAddShader")
        nt.links.new(acc, add.inputs[0])
        nt.links.new(s, add.inputs[1])
        acc = add.outputs[0]
    if acc is not None:
        nt.links.new(acc, out.inputs["Volume"])
    m.cycles.volume_sampling = "MULTIPLE_IMPORTANCE"
    m.cycles.volume_interpolation = "LINEAR"
    # Cycles marches procedural volumes in steps of 0.1 * the mean box side times this rate.
    m.cycles.volume_step_rate = step_rate
    return m


def scene_bounds(sj, extra_pts):
    pts = list(extra_pts)
    pts.append(sj["camera"]["eye"])
    for l in sj.get("lights", []):
        if l["type"] in ("point", "spot"):
            pts.append(l["position"])
        elif l["type"] == "quad":
            o, u, v = l["origin"], l["edge_u"], l["edge_v"]
            pts += [o, [o[k] + u[k] + v[k] for k in range(3)]]
    lo = [min(p[k] for p in pts) for k in range(3)]
    hi = [max(p[k] for p in pts) for k in range(3)]
    pad = 0.05 * math.sqrt(dot(sub(hi, lo), sub(hi, lo))) + 1e-6
    return [x - pad for x in lo], [x + pad for x in hi]


def box_object(name, lo, hi, mat):
    v = [[lo[0], lo[1], lo[2]], [hi[0], lo[1], lo[2]], [hi[0], hi[1], lo[2]],
         [lo[0], hi[1], lo[2]], [lo[0], lo[1], hi[2]], [hi[0], lo[1], hi[2]],
         [hi[0], hi[1], hi[2]], [lo[0], hi[1], hi[2]]]
    # Outward normals in our frame; conv() is a rotation, so they stay outward.
    f = [(0, 3, 2, 1), (4, 5, 6, 7), (0, 1, 5, 4), (2, 3, 7, 6), (1, 2, 6, 5), (0, 4, 7, 3)]
    return mesh_object(name, v, f, mat)


# ---------------------------------------------------------------- main

def main():
    argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []
    ap = argparse.ArgumentParser(prog="xs2blender.py")
    ap.add_argument("scene")
    ap.add_argument("out")
    ap.add_argument("--spp", type=int, required=True)
    ap.add_argument("--seed", type=int, default=None)
    ap.add_argument("--threads", type=int, default=0)
    ap.add_argument("--width", type=int, default=None)
    ap.add_argument("--save-blend", default=None)
    ap.add_argument("--volume-step", type=float, default=0.03,
                    help="ray-marching step of heterogeneous media, scene units")
    a = ap.parse_args(argv)
    with open(a.scene) as f:
        sj = json.load(f)
    base = os.path.dirname(os.path.abspath(a.scene))

    bpy.ops.wm.read_factory_settings(use_empty=True)
    sc = bpy.context.scene
    film = sj.get("film", {})
    w, h = film.get("width", 512), film.get("height", 384)
    if a.width:
        h, w = max(1, round(h * a.width / w)), a.width
    r = sc.render
    r.engine = "CYCLES"
    r.resolution_x, r.resolution_y, r.resolution_percentage = w, h, 100
    r.pixel_aspect_x = r.pixel_aspect_y = 1
    r.film_transparent = False
    r.use_persistent_data = False
    if a.threads:
        r.threads_mode, r.threads = "FIXED", a.threads
    c = sc.cycles
    c.device = "CPU"
    c.samples = a.spp
    c.seed = a.seed if a.seed is not None else film.get("seed", 1)
    c.use_animated_seed = False
    c.use_adaptive_sampling = False
    c.use_denoising = False
    c.pixel_filter_type = "BOX"
    c.filter_width = 1.0
    c.sample_clamp_direct = c.sample_clamp_indirect = 0.0
    c.blur_glossy = 0.0
    c.caustics_reflective = c.caustics_refractive = True
    c.light_sampling_threshold = 0.0
    c.volume_step_rate = 1.0
    c.volume_max_steps = 4096
    depth = sj.get("integrator", {}).get("max_depth", 8)
    nb = max(0, depth - 1)
    c.max_bounces = nb
    c.diffuse_bounces = c.glossy_bounces = c.transmission_bounces = c.volume_bounces = nb
    c.transparent_max_bounces = 64
    c.min_light_bounces = nb  # Russian roulette off below max_bounces
    c.min_transparent_bounces = 64
    vs = sc.view_settings
    sc.display_settings.display_device = "sRGB"
    vs.view_transform, vs.look, vs.exposure, vs.gamma = "Standard", "None", 0.0, 1.0
    sc.sequencer_colorspace_settings.name = "Linear"
    im = r.image_settings
    im.file_format, im.color_depth, im.color_mode, im.exr_codec = "OPEN_EXR", "32", "RGBA", "ZIP"

    # Camera: -Z looks along (look_at - eye), +Y is up.
    cam = sj["camera"]
    eye, la = cam["eye"], cam["look_at"]
    fwd = norm(conv(sub(la, eye)))
    up = norm(conv(cam.get("up", [0, 1, 0])))
    right = norm(cross(fwd, up))
    up2 = cross(right, fwd)
    cd = bpy.data.cameras.new("cam")
    cd.type = "PERSP"
    cd.sensor_fit = "VERTICAL"
    cd.angle_y = math.radians(cam["fov_deg"])
    cd.clip_start, cd.clip_end = 1e-4, 1e6
    cd.shift_x = cd.shift_y = 0.0
    co = bpy.data.objects.new("cam", cd)
    co.matrix_world = frame_matrix(right, up2, [-x for x in fwd], conv(eye))
    sc.collection.objects.link(co)
    sc.camera = co

    world = bpy.data.worlds.new("world")
    world.use_nodes = True
    wnt = world.node_tree
    bg = wnt.nodes.get("Background") or wnt.nodes.new("ShaderNodeBackground")
    wout = wnt.nodes.get("World Output") or wnt.nodes.new("ShaderNodeOutputWorld")
    wnt.links.new(bg.outputs[0], wout.inputs["Surface"])
    sc.world = world
    env = build_lights(sj, wnt, bg)
    world.cycles.sampling_method = "MANUAL" if max(env) > 0 else "NONE"
    world.cycles.sample_map_resolution = 64

    mats = {k: surface_material(k, v) for k, v in sj.get("materials", {}).items()}
    geo_pts = []
    for i, s in enumerate(sj.get("shapes", [])):
        mat = mats[s["material"]]
        if s["type"] == "sphere":
            verts, faces = uv_sphere(s["center"], s["radius"])
            mesh_object("sphere%d" % i, verts, faces, mat, smooth=True)
            geo_pts += [[s["center"][k] + sg * s["radius"] for k in range(3)] for sg in (-1, 1)]
        elif s["type"] == "quad":
            o, u, v = s["origin"], s["edge_u"], s["edge_v"]
            verts = [o, [o[k] + u[k] for k in range(3)], [o[k] + u[k] + v[k] for k in range(3)],
                     [o[k] + v[k] for k in range(3)]]
            mesh_object("quad%d" % i, verts, [(0, 1, 2, 3)], mat)
            geo_pts += verts
        elif s["type"] == "mesh":
            p = os.path.join(base, s["file"])
            verts, faces, has_n = (read_obj if p.lower().endswith(".obj") else read_ply)(p)
            verts = transform_points(verts, s.get("transform", {}))
            mesh_object("mesh%d" % i, verts, faces, mat, smooth=has_n)
            geo_pts += verts
        else:
            raise SystemExit("xs2blender: shape type %s not supported" % s["type"])
    for i, med in enumerate(sj.get("media", [])):
        if "transform" in med:
            raise SystemExit("xs2blender: media[%d].transform is not supported yet" % i)
        if "bounds" in med:
            lo, hi = med["bounds"]["min"], med["bounds"]["max"]
        else:
            lo, hi = scene_bounds(sj, geo_pts)
        mean_side = sum(hi[k] - lo[k] for k in range(3)) / 3
        vm = volume_material("medium%d" % i, med, a.volume_step / (0.1 * mean_side))
        box_object("medium%d" % i, lo, hi, vm)

    if a.save_blend:
        bpy.ops.wm.save_as_mainfile(filepath=os.path.abspath(a.save_blend))
    r.filepath = os.path.abspath(a.out)
    r.use_file_extension = False
    bpy.ops.render.render(write_still=True)


main()
