#!/usr/bin/env python3
"""Mutation testing of the WGSL: applies each mutation of scripts/mutants.txt to the working
tree in turn, runs the fast statistical suites against it, restores the file, and reports
which tests killed it (or that it survived). Run from a clean checkout:

    python3 scripts/mutants.py [--only ID,ID] [--report scripts/mutants-report.md]

Each mutation costs a rebuild of the library and the test binaries and a run of the suites
below until the first failure (about 1-2 minutes on 2 cores with lavapipe)."""
import argparse, os, re, subprocess, sys, time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SHADERS = os.path.join(ROOT, "crates", "veach", "shaders")
# The suites, fastest first; a run stops at the first that fails.
SUITES = [
    ["--test", "lights", "--test", "render", "--test", "closed_form", "--test", "bsdf",
     "--test", "reference"],
    ["--test", "vpl", "smooth_plastic"],
    ["--test", "bidirectional", "mis_weights"],
    ["--test", "bidirectional", "textured_materials"],
]

def load():
    out = []
    for line in open(os.path.join(ROOT, "scripts", "mutants.txt"), encoding="utf-8"):
        if not line.strip() or line.startswith("#"):
            continue
        ident, path, text, repl, what = [f.strip() for f in line.split(" | ")]
        out.append((ident, path, text, repl, what))
    return out

def run_suites():
    killed = []
    for args in SUITES:
        cmd = ["cargo", "test", "--locked", "-p", "veach-tests"] + args
        p = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
        log = p.stdout + p.stderr
        if "error[" in log or "error: could not compile" in log:
            return ["(does not compile)"]
        killed += re.findall(r"^test (\S+) \.\.\. FAILED", log, re.M)
        if p.returncode != 0:
            if not killed:
                killed = ["(failed: " + " ".join(args) + ")"]
            return killed
    return killed

def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--only", default="")
    ap.add_argument("--report", default=os.path.join(ROOT, "scripts", "mutants-report.md"))
    a = ap.parse_args()
    only = set(filter(None, a.only.split(",")))
    rows = []
    for ident, path, text, repl, what in load():
        if only and ident not in only:
            continue
        full = os.path.join(SHADERS, path)
        src = open(full, encoding="utf-8").read()
        if src.count(text) != 1:
            print(f"{ident}: the text occurs {src.count(text)} times in {path}", file=sys.stderr)
            rows.append((ident, what, "(mutation does not apply)"))
            continue
        t = time.time()
        open(full, "w", encoding="utf-8").write(src.replace(text, repl))
        try:
            killed = run_suites()
        finally:
            open(full, "w", encoding="utf-8").write(src)
        verdict = ", ".join(killed) if killed else "SURVIVED"
        print(f"{ident}: {verdict} ({time.time() - t:.0f} s)", flush=True)
        rows.append((ident, what, verdict))
    with open(a.report, "w", encoding="utf-8") as f:
        f.write("# Mutation report\n\nWritten by `python3 scripts/mutants.py` (the mutations are "
                "in `scripts/mutants.txt`).\n\n| mutation | the bug | killed by |\n| --- | --- | --- |\n")
        for ident, what, verdict in rows:
            f.write(f"| `{ident}` | {what} | {verdict} |\n")
        survived = sum(1 for r in rows if r[2] == "SURVIVED")
        f.write(f"\n{len(rows) - survived} of {len(rows)} killed.\n")
    print(f"report: {a.report}")

if __name__ == "__main__":
    main()
