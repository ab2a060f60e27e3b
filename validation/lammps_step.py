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
LAMMPS run resumes from its last tap, lammps_run.py --chunk 1; an interrupted DEM run is run again
from the packing). LAMMPS's step is the largest at which halving it, and going to the finest step,
move the relaxation time per tap, Z and C (each averaged over the taps) by at most 2 combined
standard errors of those averages; it is written to data/lammps/step.toml, which the comparison's LAMMPS runs read
(validation/Snakefile, lammps_codes). The report, with the step chosen and its evidence, goes to
docs/lammps.md between the markers it owns.
"""
import argparse
import concurrent.futures
import json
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
               out, "--from", PACKING, "--taps", str(taps), "--chunk", "1", "--interlock", BIN] + sum((["--set", s] for s in sets), [])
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
    return dict(code=code, n=n, dt=r["dt"], taps=len(relax), at_rest=int(np.sum(np.array(t["relax_reached_rest"][1:]) > 0.5)),
                steps=steps.mean() if len(steps) else np.nan, **per_tap(code, n))


STEP = os.path.join(DATA, "step.toml")
QUANTITIES = (("relax_time", "relaxation per tap"), ("Z", "Z"), ("C", "C"))


def per_tap(code, n):
    """Mean ± standard error over the taps (rest states 1..T) of each quantity, or None."""
    path = path_of(code, n)
    if not os.path.exists(path):
        return None
    t = runfile.read_run(path)["taps"]
    return {key: runfile.mean_se(list(t[key][1:])) for key, _ in QUANTITIES}


def compare(n, m):
    """LAMMPS at t_c/n against t_c/m: each quantity's move, in combined standard errors."""
    a, b = per_tap("lammps", n), per_tap("lammps", m)
    if a is None or b is None:
        return None, f"LAMMPS t_c/{n} against t_c/{m}: not both run."
    moves = []
    for key, label in QUANTITIES:
        (ma, ea), (mb, eb) = a[key], b[key]
        err = float(np.hypot(ea, eb))
        moves.append((label, mb - ma, (abs(mb - ma) / err) if err > 0 else float("inf")))
    ok = all(z <= 2.0 for _, _, z in moves)
    return ok, (f"LAMMPS t_c/{n} against t_c/{m}: " + ", ".join(f"{label} {d:+.3f} ({z:.1f} s.e.)" for label, d, z in moves)
                + (": within 2 s.e." if ok else ": moved"))


def verdict(fractions):
    """LAMMPS's step: the largest (the smallest n) at which halving it, and going to the finest
    step of the study, move the relaxation per tap, Z and C, each averaged over the taps, by at
    most 2 combined standard errors of those averages (their tap-to-tap scatter): the halving alone
    would pass a slow drift over the whole range. Written to data/lammps/step.toml (`interlock
    export lammps --step-study` takes its step and prints its evidence in the deck; the
    comparison's runs use it, validation/Snakefile lammps_codes); a Markdown paragraph for the
    report, with the smallest difference the taps can resolve."""
    lines, chosen, evidence = [], None, []
    finest = fractions[-1]
    for n, m in zip(fractions, fractions[1:]):
        ok, text = compare(n, m)
        checks = [(ok, text)] + ([compare(n, finest)] if m != finest else [])
        for ok_, text_ in checks:
            lines.append("- " + text_)
            if ok_ is not None:
                evidence.append(text_)
        if chosen is None and all(ok_ for ok_, _ in checks):
            chosen = n
    runs = [per_tap("lammps", n) for n in fractions]
    if all(r is not None for r in runs):
        se = max(r["relax_time"][1] for r in runs)
        mean = float(np.mean([r["relax_time"][0] for r in runs]))
        lines.append(f"\nResolution: the relaxation per tap's standard error over the taps is up to {se:.3f} s, so a "
                     f"difference between two steps below about {2 * np.sqrt(2) * se:.3f} s ({2 * np.sqrt(2) * se / mean:.0%} "
                     "of the relaxation) passes as within 2 s.e.; a trend smaller than that over the range is not "
                     "excluded. The settling restart test (validation/settling.py, below) restarts one "
                     "post-tap state at each step, without the pile-to-pile scatter, and its control measures "
                     "the scatter that remains: that of one relaxation under a change of the step by a few parts in 10^5.")
    if chosen is not None:
        with open(STEP, "w") as f:
            f.write(f"# LAMMPS's step for data/scenes/paper.toml (validation/lammps_step.py, from "
                    f"{os.path.relpath(PACKING, ROOT)}): the largest at which halving it, and the finest step,\n"
                    f"# move the relaxation per tap, Z and C by at most 2 combined standard errors. `interlock export "
                    f"lammps --step-study` reads it.\nfraction = {chosen}\nevidence = [\n"
                    + "".join(f"  {json.dumps(e)},\n" for e in evidence) + "]\n")
        lines.append(f"\n**LAMMPS's step: dt = t_c/{chosen}** (data/lammps/step.toml; `interlock export lammps "
                     "--step-study` prints this evidence in the deck, and the comparison of docs/validation.md, "
                     "section 5, runs at it).")
    else:
        if os.path.exists(STEP):
            os.remove(STEP)
        lines.append("\nNo step chosen yet: no step left the three quantities within 2 standard errors of its half "
                     "and of the finest.")
    return ["A step is converged where halving it, and going to the finest step, move the relaxation per tap, "
            "Z and C (each averaged over the taps) by at most 2 combined standard errors:", ""] + lines


def report(fractions):
    lines = [BEGIN, "", "## The step (validation/lammps_step.py)", "",
             "From data/packings/settled-phi0.494-n1000.h5, the same taps with each code at dt = t_c/n "
             "(t_c of the smallest effective mass): the mean relaxation per tap (± its standard error over the "
             "taps), the relaxations that reached rest, Z and C (mean ± standard error over the taps), steps per tap.", "",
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
            lines.append(f"| {code} | {n} | {r['dt'] * 1e6:.3f} | {r['taps']} | {r['relax_time'][0]:.3f} ± {r['relax_time'][1]:.3f} | "
                         f"{r['at_rest']}/{r['taps']} | {r['Z'][0]:.3f} ± {r['Z'][1]:.3f} | {r['C'][0]:.3f} ± {r['C'][1]:.3f} | "
                         f"{r['steps']:.0f} |")
    lines += ["", f"{have} of {len(CODES) * len(fractions)} runs done.", ""]
    lines += verdict(fractions) + ["", END]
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
