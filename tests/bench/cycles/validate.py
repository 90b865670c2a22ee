#!/usr/bin/env python3
# validate.py: analytic checks of the Cycles converter and of xsworker. Each case is a small
# scene whose radiance over the central 8x8 pixels is known in closed form (integrated here
# over those pixels, 8x8 sub-samples each); it prints expected, Cycles and xsworker per channel.
#
#   tests/bench/cycles/validate.py BUILD_DIR [--spp N] [--keep DIR]
#
# Needs blender on PATH. The measured numbers are in README.md in this folder.
import argparse
import json
import math
import os
import subprocess
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
W = H = 48
FOV = 20.0
BOX = (20, 20, 28, 28)


def cam_rays(cam):
    """Unit directions through the BOX pixels' sub-samples, for a camera dict."""
    e, la, up = cam["eye"], cam["look_at"], cam["up"]
    f = norm([la[i] - e[i] for i in range(3)])
    r = norm(cross(f, up))
    u = cross(r, f)
    t = math.tan(math.radians(cam["fov_deg"]) / 2)
    for py in range(BOX[1], BOX[3]):
        for px in range(BOX[0], BOX[2]):
            for sy in range(8):
                for sx in range(8):
                    x = (2 * (px + (sx + 0.5) / 8) / W - 1) * t * W / H
                    y = (1 - 2 * (py + (sy + 0.5) / 8) / H) * t
                    yield norm([f[i] + x * r[i] + y * u[i] for i in range(3)])


def cross(a, b):
    return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]


def norm(a):
    n = math.sqrt(sum(x * x for x in a))
    return [x / n for x in a]


def plane_mean(cam, fn):
    """Mean of fn(hit point on y = 0) over the BOX rays."""
    s, n = 0.0, 0
    for d in cam_rays(cam):
        t = -cam["eye"][1] / d[1]
        s += fn([cam["eye"][i] + t * d[i] for i in range(3)])
        n += 1
    return s / n


def scene(cam, mats, shapes, lights, media=(), depth=1):
    return {"film": {"width": W, "height": H, "seed": 1}, "camera": cam, "materials": mats,
            "shapes": shapes, "lights": lights, "media": list(media),
            "integrator": {"max_depth": depth}}


def down_cam(x=0.0, z=0.0, h=1.0):
    return {"eye": [x, h, z], "look_at": [x, 0, z], "up": [0, 0, -1], "fov_deg": FOV}


FLOOR = {"type": "quad", "origin": [-20, 0, -20], "edge_u": [40, 0, 0], "edge_v": [0, 0, 40],
         "material": "w"}
ALB = 0.5
MATS = {"w": {"type": "diffuse", "albedo": [ALB] * 3}}


def rect_f(a, b, c):
    """Form factor from a point to a parallel a x b rectangle at height c above one corner."""
    if a == 0 or b == 0:
        return 0.0
    sa, sb = math.copysign(1, a), math.copysign(1, b)
    A, B = abs(a) / c, abs(b) / c
    f = (A / math.sqrt(1 + A * A) * math.atan(B / math.sqrt(1 + A * A)) +
         B / math.sqrt(1 + B * B) * math.atan(A / math.sqrt(1 + B * B))) / (2 * math.pi)
    return sa * sb * f


def smoothstep(x):
    x = min(1.0, max(0.0, x))
    return x * x * (3 - 2 * x)


def cases():
    I, h = 10.0, 2.0
    pt = [0, h, 0]

    def point_l(p, cosfac=lambda p: 1.0):
        d = [pt[i] - p[i] for i in range(3)]
        r = math.sqrt(sum(x * x for x in d))
        return ALB / math.pi * I * (d[1] / r) / (r * r) * cosfac(p)

    yield ("point I=10 at h=2 (0.5 white plane)", scene(down_cam(), MATS, [FLOOR],
           [{"type": "point", "position": pt, "intensity": [I, I / 2, I / 4]}]),
           [plane_mean(down_cam(), point_l) * k for k in (1, 0.5, 0.25)])

    def spot_f(cone, fall):
        def f(p):
            d = norm([p[i] - pt[i] for i in range(3)])
            c = -d[1]
            co, ci = math.cos(math.radians(cone)), math.cos(math.radians(cone - fall))
            return 1.0 if c >= ci else (0.0 if c <= co else smoothstep((c - co) / (ci - co)))
        return f

    for cone, fall, x in ((40, 0, 0.0), (40, 0, 1.0), (40, 20, 1.0)):
        c = down_cam(x=x)
        e = plane_mean(c, lambda p: point_l(p, spot_f(cone, fall)))
        yield ("spot cone %g falloff %g, at %.1f deg off axis" % (cone, fall,
               math.degrees(math.atan(x / h))),
               scene(c, MATS, [FLOOR], [{"type": "spot", "position": pt, "direction": [0, -1, 0],
                                        "intensity": [I] * 3, "cone_deg": cone,
                                        "falloff_deg": fall}]), [e] * 3)

    Lq = 5.0

    def quad_l(p):
        x0, x1, z0, z1 = -1 - p[0], 1 - p[0], -1 - p[2], 1 - p[2]
        F = rect_f(x1, z1, h) - rect_f(x0, z1, h) - rect_f(x1, z0, h) + rect_f(x0, z0, h)
        return ALB * Lq * F

    for x in (0.0, 1.5):
        c = down_cam(x=x)
        yield ("quad light 2x2 L=5 at h=2, seen at x=%.1f" % x,
               scene(c, MATS, [FLOOR], [{"type": "quad", "origin": [-1, h, -1],
                                         "edge_u": [2, 0, 0], "edge_v": [0, 0, 2],
                                         "radiance": [Lq] * 3}]),
               [plane_mean(c, quad_l)] * 3)

    d = [0.3, -1, 0.2]
    E = 3.0 / math.sqrt(sum(x * x for x in d))
    yield ("directional E=3, direction (0.3,-1,0.2)",
           scene(down_cam(2, 1), MATS, [FLOOR],
                 [{"type": "directional", "direction": d, "irradiance": [3, 3, 3]}]),
           [ALB / math.pi * E] * 3)
    yield ("environment L=0.7 over an open plane",
           scene(down_cam(), MATS, [FLOOR], [{"type": "environment", "radiance": [0.7] * 3}]),
           [ALB * 0.7] * 3)
    mats = dict(MATS, lamp={"type": "emissive", "radiance": [2.0, 1.0, 0.5]})
    for vname, v in (("front", [0, 0, 40]), ("back", [0, 0, -40])):
        o = [-20, 0, -20] if vname == "front" else [-20, 0, 20]
        yield ("emissive quad seen directly (%s side), radiance (2,1,0.5)" % vname,
               scene(down_cam(), mats, [{"type": "quad", "origin": o, "edge_u": [40, 0, 0],
                                         "edge_v": v, "material": "lamp"}], []), [2.0, 1.0, 0.5])
    Ls, rs, cs = 4.0, 0.5, [0, 2.0, 0]

    def sphere_l(p):
        dv = [cs[i] - p[i] for i in range(3)]
        d2 = sum(x * x for x in dv)
        return ALB * Ls * rs * rs / d2 * dv[1] / math.sqrt(d2)

    c = {"eye": [1.0, 1.0, 0], "look_at": [0, 0, 0], "up": [0, 1, 0], "fov_deg": FOV}
    yield ("emissive sphere r=0.5 L=4 at h=2 lighting the plane",
           scene(c, dict(MATS, lamp={"type": "emissive", "radiance": [Ls] * 3}),
                 [FLOOR, {"type": "sphere", "center": cs, "radius": rs, "material": "lamp"}], []),
           [plane_mean(c, sphere_l)] * 3)
    sa = [0.5, 0.25, 1.0]
    yield ("absorbing slab 1 unit thick, sigma_a (0.5,0.25,1) before emitter L=2",
           scene(down_cam(h=3), {"lamp": {"type": "emissive", "radiance": [2, 2, 2]}},
                 [dict(FLOOR, material="lamp")], [],
                 [{"bounds": {"min": [-20, 0.5, -20], "max": [20, 1.5, 20]}, "sigma_a": sa,
                   "sigma_s": [0, 0, 0], "g": 0, "density": {"type": "constant", "value": 1}}]),
           [2 * math.exp(-s) for s in sa])
    # Pure scatterer, g = 0, over a black floor, lit by a sun straight down, single
    # scattering only: L = E/(4 pi) * (1 - e^-(sigma_s * t / cos)) ... at normal view, depth t:
    ss, t = 0.4, 1.0
    yield ("scattering slab sigma_s 0.4, 1 thick, sun E=3 from above, 1 bounce, black floor",
           scene(down_cam(h=3), {"k": {"type": "diffuse", "albedo": [0, 0, 0]}},
                 [dict(FLOOR, material="k")],
                 [{"type": "directional", "direction": [0, -1, 0], "irradiance": [3, 3, 3]}],
                 [{"bounds": {"min": [-20, 0.5, -20], "max": [20, 1.5, 20]}, "sigma_a": [0] * 3,
                   "sigma_s": [ss] * 3, "g": 0, "density": {"type": "constant", "value": 1}}]),
           # light and view both travel along y: integrand E e^-ss(1.5-y) ss/(4pi) e^-ss(1.5-y)
           [3 * ss / (4 * math.pi) * (1 - math.exp(-2 * ss * t)) / (2 * ss)] * 3)


def run(cmd):
    r = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    if r.returncode:
        sys.exit("validate: %s failed:\n%s%s" % (cmd[0], r.stdout[-2000:], r.stderr[-2000:]))
    return r.stdout


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("build")
    ap.add_argument("--spp", type=int, default=256)
    ap.add_argument("--keep", default=None)
    a = ap.parse_args()
    tmp = a.keep or tempfile.mkdtemp(prefix="xs-validate.")
    os.makedirs(tmp, exist_ok=True)
    xsw = os.path.join(a.build, "worker", "xsworker")
    reg = os.path.join(a.build, "tests", "bench", "regions")
    box = "%d,%d,%d,%d" % BOX
    print("%-72s %-8s %9s %9s %9s %8s %8s" % ("case", "channel", "expected", "cycles",
                                             "xsworker", "cyc/exp", "xs/exp"))
    for i, (name, sc, exp) in enumerate(cases()):
        p = os.path.join(tmp, "case%02d.json" % i)
        with open(p, "w") as f:
            json.dump(sc, f)
        ce, xe = p[:-5] + "_cycles.exr", p[:-5] + "_xs.exr"
        run(["blender", "-b", "--factory-startup", "--python-exit-code", "1", "--python",
             os.path.join(HERE, "xs2blender.py"), "--", p, ce, "--spp", str(a.spp),
             "--threads", "2"])
        run([xsw, "render", p, "-o", xe, "--mode", "gold", "--max-spp", str(a.spp),
             "--threads", "2", "--quiet"])
        cv = [float(v) for v in run([reg, "--mean", box, ce]).split()]
        xv = [float(v) for v in run([reg, "--mean", box, xe]).split()]
        for c in range(3):
            print("%-72s %-8s %9.5f %9.5f %9.5f %8.4f %8.4f" % (
                name if c == 0 else "", "RGB"[c], exp[c], cv[c], xv[c],
                cv[c] / exp[c] if exp[c] else float("nan"),
                xv[c] / exp[c] if exp[c] else float("nan")))
        sys.stdout.flush()


main()
