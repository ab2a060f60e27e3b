#!/usr/bin/python3
"""What friction costs: the tangential spring beside the paper's viscous law at N = 1000.

    /usr/bin/python3 validation/friction_cost.py [--jobs J] [--report-only]

data/scenes/paper.toml (1000 grains), the DEM on one thread (integration.threads = 1), a fill and 10 taps, phi = 0.798 and
0.494, seeds 1 and 2, under `[friction] model = "viscous"` (the paper's eq. 3, k_t = 20 N s/m) and
`model = "spring"` (Cundall-Strack with Coulomb slip, k_s = 2/7 k_n, no dashpot: docs/physics.md,
"Contact models by name"). Each run is one file in data/friction/ (committed; a finished one is
not run again; a stopped one resumes from its file, with this checkout's build: each file records
the build that started it and every build that resumed it, and a run resumed by a build with
other arithmetic goes on correctly but is not the uninterrupted run's bits, docs/output.md). Reported into
docs/physics.md between the markers this script owns: the steps per relaxation, eta, Z and C
after the fill and after the last tap, per law and shape.
"""
import argparse
import concurrent.futures
import os
import subprocess
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import runfile  # noqa: E402
from runfile import BIN, ROOT, mean_se  # noqa: E402

SCENE = os.path.join(ROOT, "data", "scenes", "paper.toml")
DATA = os.path.join(ROOT, "data", "friction")
DOC = os.path.join(ROOT, "docs", "physics.md")
BEGIN, END = "<!-- friction_cost.py: begin -->", "<!-- friction_cost.py: end -->"
# paper.toml gives the viscous law's k_t, so the spring replaces the whole section.
LAWS = {"viscous": [], "spring": ['friction={model = "spring", coefficient = 0.4, damping = 0.0}']}
SHAPES = ["0.798", "0.494"]
SEEDS = [1, 2]
TAPS = 10


def path_of(law, phi, seed):
    return os.path.join(DATA, f"phi{phi}-{law}-seed{seed}.h5")


def run_one(law, phi, seed):
    out = path_of(law, phi, seed)
    if os.path.exists(out) and runfile.read_run(out)["complete"]:
        return out
    if os.path.exists(out):
        cmd = ["nice", BIN, "run", "--resume", "-o", out, "--no-progress"]
    else:
        sets = [f"grain.sphericity={phi}", "output.child_spheres=false", "integration.threads=1"] + LAWS[law]
        cmd = ["nice", BIN, "run", SCENE, "--engine", "dem", "--seed", str(seed), "--taps", str(TAPS), "--no-progress",
               "-o", out] + sum((["--set", s] for s in sets), [])
    with open(out + ".log", "a") as log:
        done = subprocess.run(cmd, stdout=log, stderr=subprocess.STDOUT)
    if done.returncode != 0:
        sys.stderr.write(f"friction_cost: {law} phi = {phi} seed {seed} failed (exit {done.returncode}): {out}.log\n")
    return out


def cell(values, digits):
    values = [v for v in values if np.isfinite(v)]
    if not values:
        return "–"
    m, se = mean_se(values)
    return f"{m:.{digits}f}" + (f" ± {se:.{digits}f}" if len(values) > 1 else "")


def report():
    lines = [BEGIN, "", "### What friction costs (validation/friction_cost.py)", "",
             "data/scenes/paper.toml, 1000 grains, the DEM, a fill and 10 taps, seeds 1 and 2 (mean ± s.e.): the "
             "paper's viscous law (k_t = 20 N s/m) beside the spring (k_s = 2/7 k_n, no dashpot). Steps per "
             "relaxation: the fill's, and the mean over the taps' (each tap's steps less the tap's own).", "",
             "| law | φ | seeds | η0 | Z0 | C0 | η10 | Z10 | C10 | fill's steps | steps per relaxation | at rest |",
             "| --- " * 12 + "|"]
    have = 0
    for phi in SHAPES:
        for law in LAWS:
            runs = [runfile.read_run(path_of(law, phi, s)) for s in SEEDS if os.path.exists(path_of(law, phi, s))]
            runs = [r for r in runs if r["complete"]]
            if not runs:
                lines.append(f"| {law} | {phi} | 0 | not run | | | | | | | | |")
                continue
            have += len(runs)
            t = [r["taps"] for r in runs]
            tap_steps = [np.mean(np.diff(x["steps"]) - round(0.04 / r["dt"])) for x, r in zip(t, runs)]
            rest = sum(int(np.sum(np.array(x["relax_reached_rest"]) > 0.5)) for x in t)
            total = sum(len(x["relax_reached_rest"]) for x in t)
            lines.append(f"| {law} | {phi} | {len(runs)} | " + " | ".join([
                cell([x["eta"][0] for x in t], 3), cell([x["Z"][0] for x in t], 2), cell([x["C"][0] for x in t], 2),
                cell([x["eta"][-1] for x in t], 3), cell([x["Z"][-1] for x in t], 2), cell([x["C"][-1] for x in t], 2),
                cell([x["steps"][0] for x in t], 0), cell(tap_steps, 0)]) + f" | {rest}/{total} |")
    lines += ["", f"{have} of {len(LAWS) * len(SHAPES) * len(SEEDS)} runs done.", "", END]
    runfile.write_block(DOC, BEGIN, END, "\n".join(lines))
    sys.stderr.write(f"friction_cost: {DOC}: {have} runs\n")


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--jobs", type=int, default=1)
    p.add_argument("--report-only", action="store_true")
    a = p.parse_args()
    os.makedirs(DATA, exist_ok=True)
    if not a.report_only:
        jobs = [(law, phi, seed) for phi in SHAPES for seed in SEEDS for law in LAWS]
        with concurrent.futures.ThreadPoolExecutor(a.jobs) as pool:
            list(pool.map(lambda j: run_one(*j), jobs))
    report()


if __name__ == "__main__":
    main()
