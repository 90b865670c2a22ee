#!/usr/bin/env python3
"""Writes cases.txt, the hand-made inputs of the golden corpus (tests/unit/test_fields_golden.c).

  make_cases.py > cases.txt   (meson does it in the build folder: the file is some 7 MB)

Each line is "READER<TAB>WHAT<TAB>JSON": READER scene, job or batch, WHAT the change made. The inputs are a full scene, a
job and a batch (every object type and every field of each), and then each of them once with
one change: every value replaced by a value of the wrong type, out of range, not finite, the
wrong length; every object given an unknown key, a key twice, note keys ("_x", "comment",
"commentary"), a key in the wrong case, or replaced by a non-object. The files they name
(assets/tri.ply, assets/fog.nvdb, balls_a.json) are in the fuzzers' scratch scene root.
"""
import json

# A value that is written as raw JSON text (json.dumps cannot write 1e999 or duplicate keys).
class Raw:
    def __init__(self, text):
        self.text = text


# An object whose pairs are written in order, duplicates included.
class Pairs:
    def __init__(self, pairs):
        self.pairs = pairs


def dump(v):
    if isinstance(v, Raw):
        return v.text
    if isinstance(v, Pairs):
        return "{" + ",".join(json.dumps(k) + ":" + dump(x) for k, x in v.pairs) + "}"
    if isinstance(v, dict):
        return "{" + ",".join(json.dumps(k) + ":" + dump(x) for k, x in v.items()) + "}"
    if isinstance(v, list):
        return "[" + ",".join(dump(x) for x in v) + "]"
    return json.dumps(v)


SCENE = {
    "film": {"width": 8, "height": 6, "seed": 3},
    "camera": {"eye": [0, 1, 5], "look_at": [0, 1, 0], "up": [0, 1, 0], "fov_deg": 40},
    "materials": {
        "d": {"type": "diffuse", "albedo": [0.5, 0.5, 0.5]},
        "c": {"type": "conductor", "albedo": [0.9, 0.9, 0.9], "roughness": 0.1},
        "g": {"type": "dielectric", "albedo": [1, 1, 1], "roughness": 0, "ior": 1.5},
        "p": {"type": "plastic", "albedo": [0.5, 0.4, 0.3], "roughness": 0.3, "ior": 1.4},
        "e": {"type": "emissive", "radiance": [2, 2, 2]},
    },
    "shapes": [
        {"type": "sphere", "center": [0, 1, 0], "radius": 1, "material": "d"},
        {"type": "quad", "origin": [-2, 0, -2], "edge_u": [4, 0, 0], "edge_v": [0, 0, 4],
         "material": "p"},
        {"type": "mesh", "file": "assets/tri.ply", "material": "c",
         "transform": {"scale": 2, "rotate_deg": [0, 90, 0], "translate": [0, 0, -1]}},
    ],
    "lights": [
        {"type": "point", "position": [0, 4, 0], "intensity": [50, 50, 50]},
        {"type": "spot", "position": [0, 4, 0], "direction": [0, -1, 0],
         "intensity": [80, 80, 80], "cone_deg": 25, "falloff_deg": 5},
        {"type": "quad", "origin": [-1, 3.9, -1], "edge_u": [2, 0, 0], "edge_v": [0, 0, 2],
         "radiance": [10, 10, 10]},
        {"type": "directional", "direction": [0.3, -1, 0.2], "irradiance": [2, 2, 2]},
        {"type": "environment", "radiance": [0.05, 0.05, 0.08]},
    ],
    "media": [
        {"bounds": {"min": [-2, 0, -2], "max": [2, 2, 2]}, "sigma_a": [0.1, 0.1, 0.1],
         "sigma_s": [0.2, 0.2, 0.2], "g": 0.3, "emission": [0, 0, 0],
         "density": {"type": "constant", "value": 0.5},
         "transform": {"scale": [1, 2, 1], "rotate_deg": [0, 10, 0], "translate": [0, 1, 0]}},
        {"sigma_s": [0.1, 0.1, 0.1],
         "density": {"type": "height_exp", "base": 1, "falloff": 0.5, "y0": 0.2}},
        {"sigma_s": [0.1, 0.1, 0.1],
         "density": {"type": "linear", "offset": 0.1, "gradient": [0, 0.1, 0]}},
        {"sigma_s": [0.1, 0.1, 0.1],
         "density": {"type": "noise", "octaves": 3, "frequency": 0.6, "amplitude": 0.8,
                     "offset": 0.2, "seed": 7}},
        {"sigma_s": [0.1, 0.1, 0.1],
         "density": {"type": "blobs", "blobs": [{"center": [0, 1, 0], "radius": 0.5,
                                                 "density": 2}]}},
        {"sigma_s": [0.1, 0.1, 0.1],
         "density": {"type": "grid", "file": "assets/fog.nvdb", "scale": 2}},
    ],
    "integrator": {"max_depth": 5, "rr_depth": 2, "method": "marching", "step": 0.1,
                   "sample_clamp_direct": 10, "sample_clamp_indirect": 5,
                   "filter_glossy": 0.5, "estimator": "reference", "light_tracing": "off",
                   "light_paths": 2},
}

SMALL_SCENE = {
    "film": {"width": 8, "height": 6},
    "camera": {"eye": [0, 1, 5], "look_at": [0, 1, 0], "fov_deg": 40},
    "materials": {"red": {"type": "diffuse", "albedo": [0.8, 0.1, 0.1]}},
    "shapes": [{"type": "sphere", "center": [0, 1, 0], "radius": 1, "material": "red"}],
    "lights": [{"type": "point", "position": [0, 4, 0], "intensity": [50, 50, 50]}],
    "media": [{"sigma_s": [0.2, 0.2, 0.2], "g": 0.1}],
}

JOB = {
    "name": "n",
    "scene": SMALL_SCENE,
    "render": {"mode": "xs", "max_spp": 16, "min_spp": 2, "weights": [0.5, 0.5], "op": "add"},
    "film": {"width": 8, "height": 6, "seed": 2},
    "priority": 3,
}

JOB_PATH = {"name": "p", "scene_path": "balls_a.json", "render": {"mode": "gold", "max_spp": 2},
            "film": {"width": 4}, "priority": -2}

BATCH = {
    "name": "b",
    "jobs": [
        JOB_PATH,
        {"name": "g", "base": JOB_PATH, "sweep": {"field": "render.max_spp", "values": [1, 2]}},
        {"base": JOB_PATH,
         "sweep": [{"field": "scene.media[0].g", "from": 0, "to": 0.5, "steps": 2,
                    "spacing": "linear"},
                   {"field": "scene.media[0].sigma_s", "from": [0.1, 0.1, 0.1],
                    "to": [0.3, 0.3, 0.3], "steps": 2, "spacing": "log"}],
         "camera_path": {"frames": 2, "from": {"eye": [0, 1, 5], "fov_deg": 40},
                         "to": {"eye": [1, 1, 5], "fov_deg": 30}}},
    ],
}

LEAF_VALUES = ["x", None, True, -1, 0, 0.5, 2, 1e9, -1e9, Raw("1e999"), Raw("1e300"), []]
ARRAY_VALUES = [[1, 2], [1, 2, 3, 4], ["a", 0, 0], [0, 0, 0], [-1, 1, 1], [0.5, Raw("1e999"), 0],
                "x", 1, {}]
OBJECT_VALUES = ["x", [], None, 0]


def paths(v, path=()):
    """(path, value) of every object, array and leaf below v, v included."""
    yield path, v
    if isinstance(v, dict):
        for k, x in v.items():
            yield from paths(x, path + (k,))
    elif isinstance(v, list):
        for i, x in enumerate(v):
            yield from paths(x, path + (i,))


def replace(v, path, new):
    """v with the value at path replaced by new(old)."""
    if not path:
        return new(v)
    k = path[0]
    if isinstance(v, dict):
        return {kk: (replace(x, path[1:], new) if kk == k else x) for kk, x in v.items()}
    return [replace(x, path[1:], new) if i == k else x for i, x in enumerate(v)]


def object_mutations(obj):
    items = list(obj.items())
    if items:
        yield Pairs(items + [items[0]])  # the first key twice
        yield Pairs([items[-1]] + items)  # the last key twice, first
        yield Pairs(items + [(items[0][0][:1].upper() + items[0][0][1:], items[0][1])])
    for extra in [("bogus", 1), ("_x", 1), ("_", {"a": 1}), ("comment", "a note"),
                  ("commentary", [1, 2]), ("comment_2", {"x": 1}), ("Comment", 1), ("", 1)]:
        yield Pairs(items + [extra])
    yield Pairs([("_first", 1)] + items + [("bogus", 1), ("bogus", 2)])
    yield from OBJECT_VALUES


def spell(path):
    """The path as the readers spell it: a.b[2].c ("." for the document itself)."""
    s = ""
    for k in path:
        s += "[%d]" % k if isinstance(k, int) else ("." if s else "") + k
    return s or "."


def mutations(doc, skip=lambda path: False):
    """(what, changed document) for each change below doc."""
    for path, v in paths(doc):
        if skip(path):
            continue
        at = spell(path)
        if isinstance(v, dict):
            for m in object_mutations(v):
                yield at + " = " + dump(m)[:80], replace(doc, path, lambda old, m=m: m)
            if path:
                yield at + " dropped", replace(doc, path[:-1], lambda old, k=path[-1]: drop(old, k))
        elif isinstance(v, list):
            if v and all(isinstance(x, (int, float)) for x in v):
                ms = ARRAY_VALUES
            else:
                ms = [[], "x", [1], v + v[:1]]
            for m in ms:
                yield at + " = " + dump(m)[:80], replace(doc, path, lambda old, m=m: m)
        else:
            ms = [m for m in LEAF_VALUES if m != v]
            if isinstance(v, str):
                ms += ["", "bogus", v.upper(), v + "x"]
            for m in ms:
                yield at + " = " + dump(m), replace(doc, path, lambda old, m=m: m)
            if path and isinstance(path[-1], str):
                yield at + " dropped", replace(doc, path[:-1], lambda old, k=path[-1]: drop(old, k))


def drop(obj, key):
    if isinstance(obj, dict):
        return {k: x for k, x in obj.items() if k != key}
    return obj


def emit(reader, what, doc):
    print(reader + "\t" + what + "\t" + dump(doc))


def main():
    print("# Made by make_cases.py; see tests/unit/test_fields_golden.c.")
    emit("scene", "the full scene", SCENE)
    for what, m in mutations(SCENE):
        emit("scene", what, m)
    # Material types and shape, light and density types swapped for one another, so each
    # type meets the fields of the others.
    types = {("materials",): ["diffuse", "conductor", "dielectric", "plastic", "emissive"],
             ("shapes",): ["sphere", "quad", "mesh"],
             ("lights",): ["point", "spot", "quad", "directional", "environment"]}
    for (section,), names in types.items():
        objs = SCENE[section]
        keys = list(objs) if isinstance(objs, dict) else range(len(objs))
        for k in keys:
            for t in names:
                emit("scene", "%s.type = %s" % (spell((section, k)), t),
                     replace(SCENE, (section, k, "type"), lambda old, t=t: t))
    for i in range(len(SCENE["media"])):
        for t in ["constant", "height_exp", "linear", "noise", "blobs", "grid"]:
            emit("scene", "media[%d].density.type = %s" % (i, t),
                 replace(SCENE, ("media", i, "density", "type"), lambda old, t=t: t))

    # The job: its own fields, and one level into the inline scene.
    emit("job", "the inline job", JOB)
    emit("job", "the scene_path job", JOB_PATH)
    for name, base in [("inline", JOB), ("scene_path", JOB_PATH)]:
        for what, m in mutations(base, skip=lambda p: len(p) > 2 and p[0] == "scene"):
            emit("job", name + ": " + what, m)
    emit("job", "both scene and scene_path", dict(JOB, scene_path="balls_a.json"))
    emit("job", "no scene", {k: v for k, v in JOB.items() if k != "scene"})

    # The batch: its own structure; the jobs inside only at their top level.
    emit("batch", "the full batch", BATCH)
    emit("batch", "a job", JOB_PATH)
    emit("batch", "a generator with values", BATCH["jobs"][1])
    emit("batch", "a generator with ranges and a camera path", BATCH["jobs"][2])
    def inside_job(p):
        return (len(p) > 3 and p[0] == "jobs" and (p[2] == "base" or p[1] == 0)) or \
               (len(p) > 2 and p[0] == "jobs" and p[1] == 0)
    for what, m in mutations(BATCH, skip=inside_job):
        emit("batch", what, m)
    for what, m in mutations(BATCH["jobs"][2], skip=lambda p: len(p) > 1 and p[0] == "base"):
        emit("batch", "generator: " + what, m)


main()
