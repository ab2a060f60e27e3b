#!/usr/bin/python3
"""YADE's facet wall: whether the polygon that stands for the cylinder keeps a frictionless pile from rest.

    /usr/bin/python3 validation/facets.py [--jobs 1] [--only PATTERN ...] [--report-only | --park]

docs/validation.md section 4: YADE's 200-grain piles take longer to settle after each tap than
the engines' (1.25-1.40 s against 0.79-0.91 s per tap, without a tangential force), and
validation/settling.py finds no difference in a single relaxation from a common post-tap state,
nor in the state YADE's tap leaves. YADE's cylinder is a polygon of facets (yade_run.py
--segments, 128 in section 4) whose faces touch the true radius, so its corners lie
R (1/cos(pi/n) - 1) outside it: 9 um at R = 0.03 m, where a resting grain presses into the
engines' exact cylinder by a fraction of a micrometre. Without a tangential force a wall grain
pressed outward slides along its facet towards the nearest corner, whatever holds it.

Three tests on section 4's scene and law (200 grains, 6 D cylinder, no tangential force, F_n >= 0),
all from the DEM's settled packing of seed 1 (data/settling/settled-phi0.798-n200-frictionless.h5,
validation/settling.py makes it), under the scene's default rest criterion and under section 4's
own (0.001 m/s for 0.05 s):
- `rest`: the packing at rest, its velocities kept, relaxed again to rest: YADE with 128, 256,
  512, 1024 and 2048 facets (at t_c/20, section 4's step), the DEM at t_c/10 and t_c/20. A pile
  the DEM holds at rest is at rest again after the criterion's duration in a code whose wall is
  the same; the time beyond it is what the wall's difference sets moving.
- `cycles`: 10 taps and relaxations from that packing (at rest, velocities zero, as section 4's
  taps start from a fill), YADE (128 facets under the default criterion, 1024 under section 4's,
  whose own runs are the 128-facet cycles), the DEM at t_c/10 and t_c/20: the relaxation time per
  tap, section 4's measure;
- `tap`: one tap from that packing, stopped half a step into its relaxation: the pile's rotation
  about the axis it leaves (settling.axial_spin), YADE with 128 to 4096 facets, the DEM at t_c/10
  and t_c/20. Without a tangential force the exact cylinder exerts no torque about the axis; a
  polygon's faces, off their mid-lines, do.
Every summary holds the pile's rotation at the wall at each rest state (`wall_spin`).
`--only` runs just the runs whose names match the glob patterns, in the patterns' order (names as
the summaries': TEST-CRITERION-CODE-nN[-fFACETS], e.g. `--only 'cycles-section4-yade-*' 'rest-section4-*'`).
Each run leaves a summary in data/settling/facets/ (committed; the run files stay in
out/settling/facets/, YADE's resume from their checkpoints when the command is given again; `--park`,
which `scripts/runs.sh stop` calls, copies a stopped YADE run's checkpoint to data/settling/facets/unfinished/,
from which a new machine resumes it);
the report goes to docs/lammps.md between its markers, the figure to docs/facets.png.
"""
import argparse
import concurrent.futures
import fnmatch
import json
import math
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import runfile  # noqa: E402
import settling  # noqa: E402
from runfile import BIN, ROOT  # noqa: E402

STATE = "phi0.798-n200-frictionless"  # settling.py's state whose packing (its DEM fill) both tests start from
PACKING = os.path.join(settling.DATA, f"settled-{STATE}.h5")
DATA = os.path.join(settling.DATA, "facets")
RUNS = os.path.join(settling.RUNS, "facets")
PARKED = os.path.join(DATA, "unfinished")
CRITERIA = {"default": [], "section4": settling.SECTION4_REST}
SEGMENTS = [128, 256, 512, 1024, 2048]
# YADE's cycles: under the default criterion at section 4's 128 facets (they agree with the DEM's
# there); under section 4's at 1024 (section 4's own runs are its 128-facet cycles, 3 seeds x 10 taps).
CYCLE_FACETS = {"default": [128], "section4": [1024]}
TAPS = 10
DOC = settling.DOC
BEGIN, END = "<!-- facets.py: begin -->", "<!-- facets.py: end -->"


def runs():
    """Every run, (test, criterion, code, n, facets): facets None for the DEM."""
    out = [("tap", "default", "yade", 20, s) for s in SEGMENTS + [4096]] + [("tap", "default", "dem", n, None) for n in (10, 20)]
    for crit in CRITERIA:
        out += [("rest", crit, "yade", 20, s) for s in SEGMENTS] + [("rest", crit, "dem", n, None) for n in (10, 20)]
        out += [("cycles", crit, "yade", 20, s) for s in CYCLE_FACETS[crit]] + [("cycles", crit, "dem", n, None) for n in (10, 20)]
    return out


def name(test, crit, code, n, facets):
    return f"{test}-{crit}-{code}-n{n}" + (f"-f{facets}" if facets else "")


def summary_path(*run):
    return os.path.join(DATA, name(*run) + ".json")


def corner(radius, facets):
    """How far a polygon of `facets` faces touching a circle of `radius` reaches beyond it at its corners (m)."""
    return radius * (1.0 / math.cos(math.pi / facets) - 1.0)


def run_one(run):
    test, crit, code, n, facets = run
    out = summary_path(*run)
    if os.path.exists(out):
        return out
    os.makedirs(RUNS, exist_ok=True)
    h5 = os.path.join(RUNS, name(*run) + ".h5")
    sets = settling.scene_sets(STATE) + ["output.child_spheres=false", "integration.threads=1"] + CRITERIA[crit]
    start = ["--from", PACKING, "--taps", {"rest": "0", "tap": "1", "cycles": str(TAPS)}[test]]
    start += ["--keep-velocities"] if test == "rest" else []
    if test == "tap":  # the state right after the tap: its relaxation cut after half a step
        plan = runfile.plan(settling.SCENE, sets=sets + [f"integration.dt_fraction={n}"])
        sets.append(f"relax.max_time={0.5 * plan['dt']!r}")
    if code == "yade":  # its own checkpoints: given again, it resumes
        cmd = ["nice", "yade", "-n", "-j", "1", "-x", os.path.join(ROOT, "validation", "peers", "yade_run.py"),
               settling.SCENE, h5, "--dt-fraction", str(n), "--segments", str(facets), "--interlock", BIN] + start
        cmd += ["--check-every", "1"] if test == "tap" else []
    else:
        sets.append(f"integration.dt_fraction={n}")
        cmd = ["nice", BIN, "run", settling.SCENE, "--engine", code, "--force", "--no-progress", "-o", h5] + start
    cmd += sum((["--set", s] for s in sets), [])
    if code == "yade":
        settling.unpark(h5, PARKED)
    if not settling.run_logged(cmd, h5, f"facets: {name(*run)}"):
        return None
    r = runfile.read_run(h5)
    taps = r["taps"]
    keys = ("relax_time", "relax_reached_rest", "steps", "wall_seconds", "Z", "C", "eta")
    result = dict(test=test, criterion=crit, code=code, n=n, facets=facets, dt=r["dt"],
                  **{k: [float(x) for x in taps[k]] for k in keys}, wall_spin=wall_spin(h5))
    os.makedirs(DATA, exist_ok=True)
    json.dump(result, open(out, "w"))
    for f in settling.checkpoint_files(PARKED, os.path.basename(h5)):  # summarised: its parked checkpoint is done with
        os.remove(f)
    return out


def wall_spin(h5):
    """At each rest state of a run file, the speed at the wall of the pile's rigid rotation about
    the axis (m/s, settling.axial_spin): never damped by the engines' exact cylinder, without a
    tangential force, and what a polygon of facets can both give and take away."""
    import h5py
    with h5py.File(h5, "r") as f:
        keys = sorted(f["snapshots"])
    return [settling.axial_spin(h5, k)[2] for k in keys]


def load(run):
    p = summary_path(*run)
    return json.load(open(p)) if os.path.exists(p) else None


def spin_text(d, taps=slice(None)):
    """The pile's rotation at the wall at the rest states `taps` (mm/s): one figure, or the largest
    in size; "–" for the summaries made before they held it, whose run files are gone."""
    if "wall_spin" not in d:
        return "–"
    spin = np.array(d["wall_spin"][taps]) * 1e3
    return f"{spin[0]:+.3f}" if len(spin) == 1 else f"{np.abs(spin).max():.3f} (largest of {len(spin)})"


def label(code, n, facets):
    return f"YADE, {facets} facets, t_c/{n}" if code == "yade" else f"DEM (exact cylinder), t_c/{n}"


def report():
    radius = runfile.plan(settling.SCENE, sets=settling.scene_sets(STATE), placement=True)["container"]["radius"]
    lines = [BEGIN, "", "### YADE's facet wall (validation/facets.py)", "",
             "Section 4's scene and law (200 grains in a 6 D cylinder, no tangential force, F_n ≥ 0), from the DEM's "
             f"settled packing of seed 1 (data/settling/settled-{STATE}.h5), under the scene's default rest criterion "
             "and section 4's own (0.001 m/s for 0.05 s). YADE's cylinder is a polygon whose faces touch the true radius; "
             f"its corners lie R (1/cos(π/n) − 1) beyond it (R = {radius * 1e3:g} mm).", "",
             "**At rest, relaxed again**: the packing the DEM called at rest, velocities kept, relaxed to rest once more. "
             "The criterion's own duration is the least it can take. The rotation at the wall: the pile's angular "
             "momentum about the axis at the rest state, as the speed at the container's radius of the rigid rotation "
             "that carries it (settling.axial_spin); without a tangential force the exact cylinder exerts no torque "
             "about the axis, a polygon does.", "",
             "| criterion | code | corner beyond the radius (µm) | time to rest (s) | at rest | steps | Z | C | rotation at the wall (mm/s) |",
             "| --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for crit in CRITERIA:
        for run in [r for r in runs() if r[0] == "rest" and r[1] == crit]:
            d = load(run)
            depth = f"{corner(radius, run[4]) * 1e6:.2f}" if run[4] else "0 (exact)"
            if d is None:
                lines.append(f"| {crit} | {label(*run[2:])} | {depth} | not run | | | | | |")
                continue
            lines.append(f"| {crit} | {label(*run[2:])} | {depth} | {d['relax_time'][0]:.3f} | "
                         f"{'yes' if d['relax_reached_rest'][0] > 0.5 else 'no'} | {int(d['steps'][0]):,} | "
                         f"{d['Z'][0]:.2f} | {d['C'][0]:.2f} | {spin_text(d)} |")
    lines += ["", "**The tap's rotation**: one tap from the packing, the state half a step after it: the pile's angular "
              "momentum about the axis as the speed at the wall of the rigid rotation that carries it (settling.axial_spin; "
              "section 4's criterion stops at 1 mm/s, the default at 10 mm/s).", "",
              "| code | corner beyond the radius (µm) | rotation at the wall after the tap (mm/s) |", "| --- | --- | --- |"]
    for run in [r for r in runs() if r[0] == "tap"]:
        d = load(run)
        depth = f"{corner(radius, run[4]) * 1e6:.3f}" if run[4] else "0 (exact)"
        lines.append(f"| {label(*run[2:])} | {depth} | " + (f"{d['wall_spin'][-1] * 1e3:+.3g}" if d else "not run") + " |")
    lines += ["", f"**Cycles**: {TAPS} taps and relaxations from the packing at rest (velocities zero), each code its "
              "own; the relaxation time per tap over taps 1–10 (mean ± s.e. over the taps; the difference to the DEM "
              "at t_c/20 in combined s.e.), the relaxations that reached rest, η, Z, C at the last tap, and the largest "
              "rotation at the wall over the rest states of taps 1–10.", "",
              "| criterion | code | taps | relaxation per tap (s) | vs DEM t_c/20 | at rest | η | Z | C | rotation at the wall at rest (mm/s) | wall per tap (s) |",
              "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for crit in CRITERIA:
        cyc = [(run, load(run)) for run in runs() if run[0] == "cycles" and run[1] == crit]
        ref = next((d for run, d in cyc if run[2] == "dem" and run[3] == 20), None)

        def stats(d):
            t = np.array(d["relax_time"][1:])
            return t.mean(), t.std(ddof=1) / math.sqrt(len(t)) if len(t) > 1 else float("nan")
        for run, d in cyc:
            if d is None:
                lines.append(f"| {crit} | {label(*run[2:])} | not run | | | | | | | | |")
                continue
            m, e = stats(d)
            vs = ""
            if ref is not None and d is not ref and len(d["relax_time"]) > 2:
                mr, er = stats(ref)
                vs = f"{m - mr:+.3f} s ({(m - mr) / math.hypot(e, er):+.1f})"
            k = len(d["relax_time"]) - 1
            lines.append(f"| {crit} | {label(*run[2:])} | {k} | {m:.3f} ± {e:.3f} | {vs} | "
                         f"{int(sum(x > 0.5 for x in d['relax_reached_rest'][1:]))} of {k} | {d['eta'][-1]:.4f} | "
                         f"{d['Z'][-1]:.2f} | {d['C'][-1]:.2f} | {spin_text(d, slice(1, None))} | "
                         f"{np.diff(d['wall_seconds']).mean():.0f} |")
    have = [(run, d) for run in runs() if (d := load(run)) is not None]
    lines += ["", f"{len(have)} of {len(runs())} runs done." + (" ![YADE's facet wall](facets.png)" if have else ""), "", END]
    runfile.write_block(DOC, BEGIN, END, "\n".join(lines))
    if have:
        figure(radius, have)
    sys.stderr.write(f"facets: {DOC}: {len(have)} of {len(runs())} runs\n")


def figure(radius, have):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(10, 4))
    colours = {"default": "C0", "section4": "C1"}
    for crit in CRITERIA:
        pts = sorted((corner(radius, run[4]) * 1e6, d["relax_time"][0]) for run, d in have
                     if run[:3] == ("rest", crit, "yade"))
        if pts:
            ax.plot(*zip(*pts), "o-", color=colours[crit], label=f"YADE, {crit} criterion")
        for run, d in have:
            if run[:3] == ("rest", crit, "dem"):
                ax.axhline(d["relax_time"][0], color=colours[crit], lw=0.8, ls="--" if run[3] == 10 else ":",
                           label=f"DEM t_c/{run[3]}, {crit}")
    ax.set_xscale("log")
    ax.set_xlabel("facet corners beyond the true radius (µm)")
    ax.set_ylabel("time to rest again (s)")
    ax.set_title("The DEM's rest state relaxed again")
    ax.legend(fontsize=7)
    for i, (run, d) in enumerate([x for x in have if x[0][0] == "cycles"]):
        t = np.array(d["relax_time"][1:])
        if len(t):
            bx.errorbar(i, t.mean(), yerr=t.std(ddof=1) / math.sqrt(len(t)) if len(t) > 1 else 0, fmt="o",
                        color=colours[run[1]])
            bx.plot(np.full(len(t), i + 0.2), t, ".", color=colours[run[1]], alpha=0.4)
    ticks = [x for x in have if x[0][0] == "cycles"]
    bx.set_xticks(range(len(ticks)))
    bx.set_xticklabels([("YADE " + str(r[4]) + " f." if r[2] == "yade" else f"DEM n{r[3]}") + f"\n{r[1]}"
                        for r, _ in ticks], fontsize=7)
    bx.set_ylabel("relaxation per tap (s)")
    bx.set_title(f"Cycles of {TAPS} taps from the same packing")
    fig.tight_layout()
    fig.savefig(os.path.join(ROOT, "docs", "facets.png"), dpi=110)


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--jobs", type=int, default=1)
    p.add_argument("--only", nargs="+", metavar="PATTERN", help="only the runs whose names match, in this order")
    p.add_argument("--report-only", action="store_true")
    p.add_argument("--park", action="store_true", help="copy stopped YADE runs' checkpoints to " + PARKED)
    a = p.parse_args()
    if a.park:
        return settling.park(RUNS, PARKED, {name(*r) + ".h5" for r in runs()})
    todo = runs()
    if a.only:
        todo = [r for pat in a.only for r in runs() if fnmatch.fnmatchcase(name(*r), pat)]
        todo = list(dict.fromkeys(todo))
        if not todo:
            p.error(f"--only {' '.join(a.only)}: no run matches (names such as {name(*runs()[0])})")
    if not a.report_only:
        if not os.path.exists(PACKING):
            settling.make_state(STATE)  # makes the packing on the way
        with concurrent.futures.ThreadPoolExecutor(a.jobs) as pool:
            list(pool.map(run_one, todo))
    report()


if __name__ == "__main__":
    main()
