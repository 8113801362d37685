"""Equal-time error of Veach against Mitsuba 3 on the scenes of `assets/scenes/`.

For each scene: a converged reference, then each renderer for the same wall-clock seconds of
rendering, its relMSE against the reference (mean over pixels and channels of
(x - r)^2 / (r^2 + 0.01), Veach's `Image::relmse`) at log-spaced times, a table and an SVG
chart. Veach runs `veach converge` (pt, bpt and vpl, on the wavefront and the cpu execution
plans, with each sampler of `--samplers`); Mitsuba runs its path tracer (`path`, with each
sampler of `--mitsuba-samplers`) and light tracer (`ptracer`, with the first) on the LLVM
backend, in slices of samples until the budget is spent, after an untimed warm-up render
that compiles its kernels (Veach's converge also warms up untimed). A Mitsuba sampler other
than `independent` stratifies within one render call, so it renders in one call of as many
samples as the budget holds at its measured rate, and its error is scaled by its time over
the budget (an error falling as 1 / time).

The reference is Veach's: bpt (vcm on sds-caustic, where only merging samples the caustic
seen through the slab) on the cpu plan for `--reference-multiple` times the budget. Its own
noise adds to every error measured against it: about mean(var / (ref^2 + 0.01)), with var
the variance of each pixel's mean that Veach reports (`--aovs variance`), which is subtracted
from every relMSE ("net"; the raw figures are in report.json). For vcm that leaves its
bias in. Mitsuba
renders its own, with its path tracer for as long, and the table gives its relMSE against
Veach's: how well the two renderers agree on the scene (a floor under Mitsuba's errors where
the materials are approximate, see gltf_mitsuba.py; where Mitsuba's path tracer cannot sample
a scene's light, e.g. a caustic from a point light, its reference lacks it).

Run through benches/peers/run.sh, which installs Mitsuba into a virtual environment.
"""

import argparse
import csv
import json
import math
import os
import platform
import subprocess
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.abspath(os.path.join(HERE, "..", ".."))
sys.path.insert(0, HERE)

import gltf_mitsuba  # noqa: E402

# Every scene of assets/scenes/.
SCENES = sorted(
    os.path.splitext(f)[0] for f in os.listdir(os.path.join(ROOT, "assets", "scenes")) if f.endswith(".gltf")
)
REFERENCE_METHOD = {"sds-caustic": "vcm"}


def relmse(a, ref):
    a = a[..., :3].astype(np.float64)
    r = ref[..., :3].astype(np.float64)
    return float(np.mean((a - r) ** 2 / (r * r + 0.01)))


def read_exr(path):
    """The RGB image of an EXR, and its `variance` layer (Veach's AOV) or None."""
    import mitsuba as mi

    layers = dict(mi.Bitmap(path).split())
    rgb = lambda b: np.array(b.convert(mi.Bitmap.PixelFormat.RGB, mi.Struct.Type.Float32))
    return rgb(layers["<root>"]), (rgb(layers["variance"]) if "variance" in layers else None)


def cpu_name():
    """The CPU's model name with its family and model numbers (one name covers several
    generations: an "AMD EPYC" of family 25 model 1 is a Zen 3)."""
    fields = {}
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                key, _, value = line.partition(":")
                fields.setdefault(key.strip(), value.strip())
    except OSError:
        return platform.processor() or platform.machine()
    name = fields.get("model name", platform.machine())
    if "cpu family" in fields and "model" in fields:
        name += f" (family {fields['cpu family']} model {fields['model']})"
    return name


def veach(args, veach_bin):
    cmd = [veach_bin] + args
    r = subprocess.run(cmd, capture_output=True, text=True)
    if r.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed:\n{r.stderr}")
    return r


def mitsuba_run(scene_dict, seconds, reference, seed0, one_call=False):
    """Renders in slices of samples until `seconds` of rendering are spent; returns the
    (seconds, spp, relmse) points and the final image. With `one_call` (a stratified or
    low-discrepancy sampler, whose pattern is per render call: slices would each start it
    anew), the slices only time the sampler, and one render of as many samples as fit in
    `seconds` at that rate gives the one point."""
    import drjit as dr
    import mitsuba as mi

    scene = mi.load_dict(scene_dict)
    # Warm-up, untimed: compiles the kernels (Dr.Jit caches them).
    dr.eval(mi.render(scene, spp=1, seed=seed0 + 999_999))
    dr.sync_thread()
    t = time.perf_counter()
    one = np.array(mi.render(scene, spp=1, seed=seed0 + 999_998))
    dr.sync_thread()
    per_spp = max(time.perf_counter() - t, 1e-4)
    slice_spp = int(min(max(1, 0.2 / per_spp), 4096))
    # And at the slices' size, untimed, in case the sample count is part of a kernel.
    dr.eval(mi.render(scene, spp=slice_spp, seed=seed0 + 999_997))
    dr.sync_thread()
    total = np.zeros_like(one, dtype=np.float64)
    if one_call:
        t = time.perf_counter()
        dr.eval(mi.render(scene, spp=slice_spp, seed=seed0 + 999_996))
        dr.sync_thread()
        per_spp = (time.perf_counter() - t) / slice_spp
        spp = max(1, int(seconds / per_spp))
        if scene_dict["sensor"]["sampler"]["type"] == "ldsampler":
            # It renders a power of 4 (rounding up): the one nearest the budget.
            spp = 4 ** max(0, round(math.log(spp, 4)))
        t = time.perf_counter()
        img = np.array(mi.render(scene, spp=spp, seed=seed0)).astype(np.float64)
        dr.sync_thread()
        spent = time.perf_counter() - t
        points = [(spent, spp, relmse(img, reference))] if reference is not None else []
        return points, img
    spp, spent, points, next_measure, k = 0, 0.0, [], 0.0, 0
    while True:
        t = time.perf_counter()
        img = np.array(mi.render(scene, spp=slice_spp, seed=seed0 + k))
        dr.sync_thread()
        spent += time.perf_counter() - t
        total += img.astype(np.float64) * slice_spp
        spp += slice_spp
        k += 1
        done = spent >= seconds
        if (spent >= next_measure or done) and reference is not None:
            points.append((spent, spp, relmse(total / spp, reference)))
            next_measure = spent * 2 ** 0.25
        if done:
            return points, total / spp


def svg_chart(path, title, series):
    """A log-log chart of relMSE against seconds: series is [(label, [(s, relmse)])]."""
    w, h, ml, mr, mt, mb = 720, 440, 70, 190, 40, 50
    pts = [(s, e) for _, p in series for s, e in p if s > 0 and e > 0]
    if not pts:
        return
    x0, x1 = math.log10(min(p[0] for p in pts)), math.log10(max(p[0] for p in pts))
    y0, y1 = math.log10(min(p[1] for p in pts)), math.log10(max(p[1] for p in pts))
    x0, x1 = math.floor(x0), math.ceil(x1)
    y0, y1 = math.floor(y0), math.ceil(y1)
    sx = lambda v: ml + (math.log10(v) - x0) / max(x1 - x0, 1e-9) * (w - ml - mr)
    sy = lambda v: h - mb - (math.log10(v) - y0) / max(y1 - y0, 1e-9) * (h - mt - mb)
    colors = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f", "#17becf"]
    out = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" font-family="sans-serif" font-size="12">',
           f'<rect width="{w}" height="{h}" fill="white"/>',
           f'<text x="{ml}" y="22" font-size="14">{title}</text>']
    for d in range(x0, x1 + 1):
        x = sx(10 ** d)
        out.append(f'<line x1="{x:.1f}" y1="{mt}" x2="{x:.1f}" y2="{h - mb}" stroke="#ddd"/>')
        out.append(f'<text x="{x:.1f}" y="{h - mb + 16}" text-anchor="middle">{10 ** d:g} s</text>')
    for d in range(y0, y1 + 1):
        y = sy(10 ** d)
        out.append(f'<line x1="{ml}" y1="{y:.1f}" x2="{w - mr}" y2="{y:.1f}" stroke="#ddd"/>')
        out.append(f'<text x="{ml - 6}" y="{y + 4:.1f}" text-anchor="end">1e{d}</text>')
    out.append(f'<text x="{(ml + w - mr) / 2}" y="{h - 12}" text-anchor="middle">rendering time</text>')
    out.append(f'<text x="16" y="{(mt + h - mb) / 2}" transform="rotate(-90 16 {(mt + h - mb) / 2})" text-anchor="middle">relMSE</text>')
    for i, (label, p) in enumerate(series):
        c = colors[i % len(colors)]
        q = [(sx(s), sy(e)) for s, e in p if s > 0 and e > 0]
        if q:
            out.append(f'<polyline fill="none" stroke="{c}" stroke-width="2" points="{" ".join(f"{a:.1f},{b:.1f}" for a, b in q)}"/>')
        y = mt + 16 * i + 8
        out.append(f'<line x1="{w - mr + 10}" y1="{y}" x2="{w - mr + 30}" y2="{y}" stroke="{c}" stroke-width="2"/>')
        out.append(f'<text x="{w - mr + 36}" y="{y + 4}">{label}</text>')
    out.append("</svg>")
    with open(path, "w") as f:
        f.write("\n".join(out) + "\n")


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--budget", type=float, default=8.0, help="seconds of rendering per renderer")
    ap.add_argument("--reference-multiple", type=float, default=5.0)
    ap.add_argument("--size", type=int, default=128, help="image height (width from the camera's aspect ratio)")
    ap.add_argument("--max-depth", type=int, default=8)
    ap.add_argument("--scenes", default=",".join(SCENES))
    ap.add_argument("--plans", default="wavefront,cpu")
    ap.add_argument("--methods", default="pt,bpt,vpl")
    ap.add_argument("--samplers", default="sobol", help="Veach's samplers (veach converge --sampler)")
    ap.add_argument("--mitsuba-samplers", default="independent,ldsampler",
                    help="Mitsuba's samplers for its path tracer (its light tracer: the first)")
    ap.add_argument("--out", default=os.path.join(ROOT, "target", "peers"))
    ap.add_argument("--charts", default=None, help="also copy the SVG charts here")
    ap.add_argument("--veach", default=os.path.join(ROOT, "target", "release", "veach"))
    args = ap.parse_args()

    import mitsuba as mi

    mi.set_variant("llvm_ad_rgb")
    os.makedirs(args.out, exist_ok=True)
    report = {
        "cpu": cpu_name(),
        "cores": os.cpu_count(),
        "date": time.strftime("%Y-%m-%d"),
        "budget_s": args.budget,
        "max_depth": args.max_depth,
        "mitsuba": mi.__version__,
        "scenes": {},
    }
    for name in args.scenes.split(","):
        gltf = os.path.join(ROOT, "assets", "scenes", f"{name}.gltf")
        with open(gltf) as f:
            g = json.load(f)
        aspect = g["cameras"][0]["perspective"].get("aspectRatio", 1.0)
        height = args.size
        width = int(round(height * aspect))
        work = os.path.join(args.out, name)
        os.makedirs(work, exist_ok=True)
        common = ["--width", str(width), "--height", str(height), "--max-depth", str(args.max_depth)]
        ref_method = REFERENCE_METHOD.get(name, "bpt")
        ref_path = os.path.join(work, "reference.exr")
        ref_s = args.budget * args.reference_multiple
        print(f"{name}: reference, Veach {ref_method} for {ref_s:.0f} s", flush=True)
        veach(["render", gltf, "--method", ref_method, "--time", str(ref_s), "--plan", "cpu",
               "--seed", "1000", "--sampler", "independent", "--aovs", "variance", "-o", ref_path,
               "--quiet"] + common,
              args.veach)
        reference, variance = read_exr(ref_path)
        ref_err = float(np.mean(variance / (reference * reference + 0.01)))
        net = lambda e: e - ref_err
        rows, series = [], []
        for plan in args.plans.split(","):
            for sampler in args.samplers.split(","):
                out = os.path.join(work, f"veach-{plan}-{sampler}")
                print(f"{name}: Veach {args.methods} on the {plan} plan, {sampler}, {args.budget:.0f} s each",
                      flush=True)
                veach(["converge", gltf, "--reference", ref_path, "--methods", args.methods,
                       "--budget", str(args.budget), "--plan", plan, "--sampler", sampler, "--out", out,
                       "--reference-method", ref_method] + common, args.veach)
                points = {}
                with open(os.path.join(out, "convergence.csv")) as f:
                    for r in csv.DictReader(f):
                        points.setdefault(r["method"], []).append(
                            (float(r["seconds"]), int(r["spp"]), float(r["relmse"])))
                for method, p in points.items():
                    rows.append({"renderer": "Veach", "method": method, "plan": plan, "sampler": sampler,
                                 "raw": p[-1][2], "relmse": net(p[-1][2]), "spp": p[-1][1],
                                 "seconds": p[-1][0]})
                    series.append((f"Veach {method} ({plan}, {sampler})", [(s, net(e)) for s, _, e in p]))
        notes = []
        samplers = args.mitsuba_samplers.split(",")
        for integrator, sampler in [("path", s) for s in samplers] + [("ptracer", samplers[0])]:
            print(f"{name}: Mitsuba {integrator}, {sampler}, {args.budget:.0f} s", flush=True)
            d, notes = gltf_mitsuba.convert(gltf, os.path.join(work, "mitsuba"), width, height,
                                            args.max_depth, integrator, sampler=sampler)
            one_call = sampler != "independent"
            p, img = mitsuba_run(d, args.budget, reference, 1, one_call)
            mi.Bitmap(img.astype(np.float32)).write(os.path.join(work, f"mitsuba-{integrator}-{sampler}.exr"))
            # One call's time is the budget only to within the timing's spread: its error at
            # the budget, for an error that falls as 1/time.
            at_budget = p[-1][0] / args.budget if one_call else 1.0
            rows.append({"renderer": "Mitsuba", "method": integrator, "plan": "llvm", "sampler": sampler,
                         "raw": p[-1][2], "relmse": net(p[-1][2]) * at_budget, "spp": p[-1][1],
                         "seconds": p[-1][0]})
            series.append((f"Mitsuba {integrator} ({sampler})", [(s, net(e)) for s, _, e in p]))
        print(f"{name}: Mitsuba's reference, path for {ref_s:.0f} s", flush=True)
        d, _ = gltf_mitsuba.convert(gltf, os.path.join(work, "mitsuba"), width, height, args.max_depth, "path")
        _, mref = mitsuba_run(d, ref_s, None, 50_000)
        mi.Bitmap(mref.astype(np.float32)).write(os.path.join(work, "mitsuba-reference.exr"))
        agreement = net(relmse(mref, reference))
        best = max(min(r["relmse"] for r in rows), 1e-12)
        for r in rows:
            r["over_best"] = r["relmse"] / best
        report["scenes"][name] = {"width": width, "height": height, "reference": ref_method,
                                  "reference_relmse": ref_err,
                                  "mitsuba_reference_relmse": agreement, "notes": notes, "rows": rows}
        chart = os.path.join(work, f"{name}.svg")
        svg_chart(chart, f"{name}: relMSE against rendering time ({width}x{height}, max depth {args.max_depth})", series)
        if args.charts:
            os.makedirs(args.charts, exist_ok=True)
            with open(chart) as src, open(os.path.join(args.charts, f"peers-{name}.svg"), "w") as dst:
                dst.write(src.read())
        with open(os.path.join(args.out, "report.json"), "w") as f:
            json.dump(report, f, indent=1)
    lines = [f"Equal time, {args.budget:g} s of rendering each, max depth {args.max_depth}, "
             f"{report['cpu']} ({report['cores']} cores), {report['date']}, Mitsuba {report['mitsuba']} (llvm_ad_rgb).", ""]
    for name, s in report["scenes"].items():
        lines.append(f"**{name}** ({s['width']}x{s['height']}; reference Veach {s['reference']}, its own "
                     f"relMSE {s['reference_relmse']:.1e} subtracted; Mitsuba's reference against it: "
                     f"{s['mitsuba_reference_relmse']:.1e}"
                     + ("; " + "; ".join(s["notes"]) if s["notes"] else "") + ")")
        lines.append("")
        lines.append("| renderer | method | plan | sampler | relMSE (net) | × best | spp |")
        lines.append("| --- | --- | --- | --- | --- | --- | --- |")
        for r in sorted(s["rows"], key=lambda r: r["relmse"]):
            lines.append(f"| {r['renderer']} | {r['method']} | {r['plan']} | {r['sampler']} | {r['relmse']:.3g} "
                         f"| {r['over_best']:.2f} | {r['spp']} |")
        lines.append("")
    with open(os.path.join(args.out, "report.md"), "w") as f:
        f.write("\n".join(lines))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
