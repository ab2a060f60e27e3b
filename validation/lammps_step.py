#!/usr/bin/python3
"""The time step at which LAMMPS's relaxation converges, beside the DEM with LAMMPS's dashpots.

    /usr/bin/python3 validation/lammps_step.py [--taps T] [--fractions 20 40 80] [--jobs J] [--report-only]

From one stored packing (data/packings/settled-phi0.494-n1000.h5, data/scenes/paper.toml at
phi = 0.494), T taps (default 3) at dt = t_c/n for each n, with
- `lammps`: the exported deck (docs/lammps.md; validation/peers/lammps_run.py);
- `dem-explicit`: the DEM with what LAMMPS does to the dashpots: explicit
  (contact.implicit_dashpots = false) and the continuum gamma_n (contact.damping_for_step =
  false); where the two agree, what differs from interlock's own step is the dashpots, not the code;
- `dem`: the DEM as shipped (implicit dashpots), the reference it is compared with.
Each run is one file in data/lammps/ (committed; a finished one is not run again; an interrupted
one is run again from the packing). The step is converged for a code where halving it moves the
mean relaxation time per tap, Z and C by less than the tap-to-tap scatter. The report, with the
step chosen and its evidence, goes to docs/lammps.md between the markers it owns.
"""
import argparse
import concurrent.futures
import os
import subprocess
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import runfile  # noqa: E402
from runfile import BIN, ROOT  # noqa: E402

SCENE = os.path.join(ROOT, "data", "scenes", "paper.toml")
PACKING = os.path.join(ROOT, "data", "packings", "settled-phi0.494-n1000.h5")
DATA = os.path.join(ROOT, "data", "lammps")
DOC = os.path.join(ROOT, "docs", "lammps.md")
BEGIN, END = "<!-- lammps_step.py: begin -->", "<!-- lammps_step.py: end -->"
CODES = {"lammps": [], "dem-explicit": ["contact.implicit_dashpots=false", "contact.damping_for_step=false"], "dem": []}


def path_of(code, n):
    return os.path.join(DATA, f"step-phi0.494-{code}-n{n}.h5")


def run_one(code, n, taps):
    out = path_of(code, n)
    if os.path.exists(out):
        return out
    sets = ["grain.sphericity=0.494", f"integration.dt_fraction={n}", "output.child_spheres=false"] + CODES[code]
    log = open(out + ".log", "w")
    if code == "lammps":
        cmd = ["nice", "/usr/bin/python3", os.path.join(ROOT, "validation", "peers", "lammps_run.py"), SCENE, "-o",
               out, "--from", PACKING, "--taps", str(taps), "--interlock", BIN] + sum((["--set", s] for s in sets), [])
    else:
        cmd = ["nice", BIN, "run", SCENE, "--engine", "dem", "--from", PACKING, "--taps", str(taps), "--force",
               "--no-progress", "-o", out + ".part"] + sum((["--set", s] for s in sets), [])
    done = subprocess.run(cmd, stdout=log, stderr=subprocess.STDOUT)
    if done.returncode != 0:
        sys.stderr.write(f"lammps_step: {code} n = {n} failed (exit {done.returncode}): {out}.log\n")
        return None
    if code != "lammps":
        os.replace(out + ".part", out)
    return out


def row(code, n):
    path = path_of(code, n)
    if not os.path.exists(path):
        return None
    r = runfile.read_run(path)
    t = r["taps"]
    relax = np.array(t["relax_time"][1:])
    steps = np.diff(np.array(t["steps"]))
    return dict(code=code, n=n, dt=r["dt"], taps=len(relax), relax=relax.mean(),
                relax_se=relax.std(ddof=1) / np.sqrt(len(relax)) if len(relax) > 1 else np.nan,
                at_rest=int(np.sum(np.array(t["relax_reached_rest"][1:]) > 0.5)), Z=t["Z"][-1], C=t["C"][-1],
                steps=steps.mean() if len(steps) else np.nan)


def report(fractions):
    lines = [BEGIN, "", "## The step (validation/lammps_step.py)", "",
             "From data/packings/settled-phi0.494-n1000.h5, the same taps with each code at dt = t_c/n "
             "(t_c of the smallest effective mass): the mean relaxation per tap (± its standard error over the "
             "taps), the relaxations that reached rest, Z and C after the last tap, steps per tap.", "",
             "| code | n | dt (µs) | taps | relaxation per tap (s) | at rest | Z | C | steps per tap |",
             "| --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    have = 0
    for code in CODES:
        for n in fractions:
            r = row(code, n)
            if r is None:
                lines.append(f"| {code} | {n} | – | not run | | | | | |")
                continue
            have += 1
            lines.append(f"| {code} | {n} | {r['dt'] * 1e6:.3f} | {r['taps']} | {r['relax']:.3f} ± {r['relax_se']:.3f} | "
                         f"{r['at_rest']}/{r['taps']} | {r['Z']:.3f} | {r['C']:.3f} | {r['steps']:.0f} |")
    lines += ["", f"{have} of {len(CODES) * len(fractions)} runs done.", "", END]
    runfile.write_block(DOC, BEGIN, END, "\n".join(lines))
    sys.stderr.write(f"lammps_step: {DOC}: {have} runs\n")


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--taps", type=int, default=3)
    p.add_argument("--fractions", type=int, nargs="+", default=[20, 40, 80])
    p.add_argument("--jobs", type=int, default=1)
    p.add_argument("--report-only", action="store_true")
    a = p.parse_args()
    os.makedirs(DATA, exist_ok=True)
    if not a.report_only:
        jobs = [(code, n) for n in a.fractions for code in CODES]
        with concurrent.futures.ThreadPoolExecutor(a.jobs) as pool:
            list(pool.map(lambda job: run_one(job[0], job[1], a.taps), jobs))
    report(a.fractions)


if __name__ == "__main__":
    main()
