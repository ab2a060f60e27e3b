#!/usr/bin/python3
"""Studies of one factor at a time, each run summarised in a committed JSON file.

    /usr/bin/python3 validation/sensitivity.py [--study sensitivity|dashpots] [--jobs 2]
                                               [--only FACTOR ...] [--report-only]

sensitivity (docs/sensitivity.md): the paper's numbers against the choices it leaves open, at
  N = 1000. One factor at a time against the baseline (data/scenes/paper.toml as shipped): a
  fill and 10 taps, φ = 0.798 and 0.494, seeds 1 and 2.
dashpots (docs/dashpots.md): the implicit dashpots against the explicit ones, and the step,
  on the accuracy study's packing runs (300 grains in a 6 D cylinder, φ = 0.798, a fill and 20
  taps), against the reference t_c/40 with implicit dashpots; 3 seeds.

Each finished run leaves a compact summary in data/<study>/<name>.json (per rest state η, Z, C;
the analysis; the cost), which is committed; the run file itself stays in out/<study>/ (an
interrupted run resumes from it; `--park` copies unfinished ones into data/<study>/unfinished/ to
be committed, and a new machine resumes them from there). The report is built from the
summaries alone: a new machine with only the repository rebuilds it, and runs only what is missing.
"""
import argparse
import concurrent.futures
import json
import os
import shutil
import subprocess
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from snapshot_contacts import child_contacts, children  # noqa: E402

import runfile  # noqa: E402
from runfile import BIN, ROOT, mean_se  # noqa: E402
SCENE = os.path.join(ROOT, "data", "scenes", "paper.toml")
SHAPES = ["0.798", "0.494"]
# (factor, level label, --set overrides, shapes). The baseline is the shipped scene.
SENSITIVITY = [
    ("baseline", "paper.toml", [], SHAPES),
    # The same random column, poured in 3 cm slabs each relaxed before the next: a grain falls about
    # a slab height, landing at <= ~0.8 m/s instead of the column's 2-2.6 m/s.
    ("fill", "poured in 3 cm slabs", ["fill.batch_height=0.03"], SHAPES),
    ("container diameter", "8 D", ["container.radius=0.04"], SHAPES),
    ("container diameter", "12 D", ["container.radius=0.06"], SHAPES),
    ("k_t", "× 0.25 (5 N s/m)", ["friction.tangential_damping=5"], SHAPES),
    ("k_t", "× 4 (80 N s/m)", ["friction.tangential_damping=80"], SHAPES),
    ("wall friction", "frictionless walls", ["friction.walls=false"], SHAPES),
    ("rest criterion", "looser (0.05 m/s, 0.01 s)", ["relax.max_speed=0.05", "relax.min_duration=0.01"], SHAPES),
    ("rest criterion", "stricter (0.002 m/s, 1e-9 J, 0.05 s)",
     ["relax.max_speed=0.002", "relax.kinetic_energy=1e-9", "relax.min_duration=0.05"], SHAPES),
    ("dt", "t_c/20", ["integration.dt_fraction=20"], ["0.494"]),
    ("dt", "t_c/40", ["integration.dt_fraction=40"], ["0.494"]),
    ("N", "200 grains (6 D cylinder)", ["fill.count=200", "container.radius=0.03"], SHAPES),
    ("N", "500 grains (8 D cylinder)", ["fill.count=500", "container.radius=0.04"], SHAPES),
]
DASHPOTS = [
    ("reference", "implicit, t_c/40", ["integration.dt_fraction=40"], ["0.798"]),
    ("implicit dashpots", "t_c/10", ["integration.dt_fraction=10"], ["0.798"]),
    ("implicit dashpots", "t_c/20", ["integration.dt_fraction=20"], ["0.798"]),
    ("explicit dashpots", "t_c/20", ["integration.dt_fraction=20", "contact.implicit_dashpots=false"], ["0.798"]),
    ("explicit dashpots", "t_c/10", ["integration.dt_fraction=10", "contact.implicit_dashpots=false"], ["0.798"]),
    ("explicit dashpots", "t_c/40", ["integration.dt_fraction=40", "contact.implicit_dashpots=false"], ["0.798"]),
    # Bullet, the same law through its own collision detection and integration (against the DEM's
    # reference; the engines should agree within the seeds' scatter).
    ("Bullet, implicit dashpots", "t_c/10", ["integration.dt_fraction=10", 'run.engine="bullet"'], ["0.798"]),
    ("Bullet, implicit dashpots", "t_c/20", ["integration.dt_fraction=20", 'run.engine="bullet"'], ["0.798"]),
    ("Bullet, implicit dashpots", "t_c/40", ["integration.dt_fraction=40", 'run.engine="bullet"'], ["0.798"]),
    ("Bullet, explicit dashpots", "t_c/10",
     ["integration.dt_fraction=10", "contact.implicit_dashpots=false", 'run.engine="bullet"'], ["0.798"]),
    ("Bullet, explicit dashpots", "t_c/20",
     ["integration.dt_fraction=20", "contact.implicit_dashpots=false", 'run.engine="bullet"'], ["0.798"]),
    ("Bullet, explicit dashpots", "t_c/40",
     ["integration.dt_fraction=40", "contact.implicit_dashpots=false", 'run.engine="bullet"'], ["0.798"]),
]
STUDIES = {
    "sensitivity": dict(grid=SENSITIVITY, seeds=[1, 2], taps=10, common=[], reference=("baseline", "paper.toml"),
                        title="Sensitivity of the unstated choices (N = 1000)",
                        setup="one factor at a time against the baseline (data/scenes/paper.toml as shipped); a fill "
                              "and 10 taps"),
    "dashpots": dict(grid=DASHPOTS, seeds=[1, 2, 3], taps=20, common=["fill.count=300", "container.radius=0.03"],
                     reference=("reference", "implicit, t_c/40"),
                     title="Implicit against explicit dashpots, and the step",
                     setup="300 grains in a 6 D cylinder (the accuracy study's packing runs), φ = 0.798, a fill and 20 "
                           "taps; each setting against the reference (implicit dashpots at t_c/40)"),
}
STUDY = STUDIES["sensitivity"]
GRID, SEEDS, TAPS = STUDY["grid"], STUDY["seeds"], STUDY["taps"]
SUMMARIES = os.path.join(ROOT, "data", "sensitivity")
RUNS = os.path.join(ROOT, "out", "sensitivity")


def select(study):
    global STUDY, GRID, SEEDS, TAPS, SUMMARIES, RUNS
    STUDY = STUDIES[study]
    GRID, SEEDS, TAPS = STUDY["grid"], STUDY["seeds"], STUDY["taps"]
    SUMMARIES = os.path.join(ROOT, "data", study)
    RUNS = os.path.join(ROOT, "out", study)


def slug(text):
    return "".join(c if c.isalnum() else "-" for c in text).strip("-").lower()


def name_of(factor, level, phi, seed):
    return f"{slug(factor)}--{slug(level)}--phi{phi}-seed{seed}"


def definitions(f, index):
    """The observables under other definitions, from the snapshot of rest state `index` (0 or the
    last): η with three free-surface heights, and Z, C over the whole pile, over the core and with
    the walls counted as neighbours. The whole-pile Z and C recomputed here from the geometry
    must equal the run's own (a check of the recount)."""
    snaps = f["snapshots"]
    key = sorted(snaps)[index]
    snap = snaps[key]
    tap = int(key)
    x = snap["position"][:]
    n = len(x)
    grain = f["grain"]
    diameter = float(grain.attrs["diameter"])
    p, r, g = children(snap)
    bound = float(np.max(np.linalg.norm(grain["child_centers"][:], axis=1) + grain["child_radii"][:]))
    radius, floor = float(f["container"]["radius"][0]), float(f["container"]["floor_z"][0])
    surface = float(f["taps"]["surface_height"][tap])
    eta = float(f["taps"]["eta"][tap])
    solid = eta * np.pi * radius ** 2 * (surface - floor)  # N V, from the run's own η
    top = x[:, 2] + bound
    highest = top.max()
    layer = top[x[:, 2] > x[:, 2].max() - diameter].mean()
    pairs = child_contacts(snap)
    per_grain_c = np.zeros(n)
    neighbours = [set() for _ in range(n)]
    for a, b, _, _ in pairs:
        per_grain_c[a] += 1
        per_grain_c[b] += 1
        neighbours[a].add(b)
        neighbours[b].add(a)
    per_grain_z = np.array([len(s) for s in neighbours], dtype=float)
    rho = np.hypot(p[:, 0], p[:, 1])
    wall_c = np.zeros(n)
    walls = [set() for _ in range(n)]
    for child in np.nonzero(rho + r > radius)[0]:
        wall_c[g[child]] += 1
        walls[g[child]].add("cylinder")
    for child in np.nonzero(p[:, 2] - r < floor)[0]:
        wall_c[g[child]] += 1
        walls[g[child]].add("floor")
    wall_z = np.array([len(s) for s in walls], dtype=float)
    core = (np.hypot(x[:, 0], x[:, 1]) < radius - diameter) & (x[:, 2] > floor + diameter) & (x[:, 2] < surface - diameter)
    return {"tap": tap,
            "eta_half_density_surface": eta,
            "eta_top_layer_surface": solid / (np.pi * radius ** 2 * (layer - floor)),
            "eta_highest_point": solid / (np.pi * radius ** 2 * (highest - floor)),
            "Z_pile": per_grain_z.mean(), "C_pile": per_grain_c.mean(),
            "Z_core": per_grain_z[core].mean() if core.any() else float("nan"),
            "C_core": per_grain_c[core].mean() if core.any() else float("nan"),
            "core_grains": int(core.sum()),
            "Z_with_walls": (per_grain_z + wall_z).mean(), "C_with_walls": (per_grain_c + wall_c).mean()}


def summarise(path, factor, level, sets, phi, seed):
    analysis = json.loads(subprocess.run([BIN, "analyze", path, "--json"], check=True, capture_output=True,
                                         text=True).stdout)
    f = runfile.open_run(path)["file"]
    taps = {k: [float(x) for x in f["taps"][k][:]] for k in
            ["eta", "eta_bulk", "Z", "C", "steps", "wall_seconds", "relax_reached_rest", "wall_contacts"]
            if k in f["taps"]}
    return dict(factor=factor, level=level, overrides=sets, phi=float(phi), seed=seed, taps=taps, analysis=analysis,
                dt=float(f.attrs["dt"]), version=str(f.attrs["version"]),
                definitions=[definitions(f, 0), definitions(f, -1)])


def run_one(job):
    factor, level, sets, phi, seed = job
    name = name_of(factor, level, phi, seed)
    summary = os.path.join(SUMMARIES, name + ".json")
    if os.path.exists(summary):
        return name, "present"
    os.makedirs(RUNS, exist_ok=True)
    out = os.path.join(RUNS, name + ".h5")
    parked = os.path.join(SUMMARIES, "unfinished", name + ".h5")
    if not os.path.exists(out) and os.path.exists(parked):
        shutil.copyfile(parked, out)  # a run another machine left unfinished: resume it
    cmd = ["nice", BIN, "run", SCENE, "--seed", str(seed), "--taps", str(TAPS), "-o", out,
           "--set", f"grain.sphericity={phi}", "--set", "output.child_spheres=false"]
    for s in STUDY["common"] + sets:
        cmd += ["--set", s]
    if os.path.exists(out):  # resume with the scene and overrides the run records
        cmd = ["nice", BIN, "run", "--resume", "-o", out]
    with open(os.path.join(RUNS, name + ".log"), "a") as log:
        subprocess.run(cmd, check=True, stdout=log, stderr=log)
    os.makedirs(SUMMARIES, exist_ok=True)
    data = summarise(out, factor, level, sets, phi, seed)
    with open(summary + ".tmp", "w") as fh:
        json.dump(data, fh, indent=1)
    os.replace(summary + ".tmp", summary)
    if os.path.exists(parked):
        os.remove(parked)
    return name, "done"


def park():
    """Copy the unfinished runs' files (each a complete set of rest states with its checkpoint)
    into data/<study>/unfinished/, to be committed, so that a new machine resumes them."""
    target = os.path.join(SUMMARIES, "unfinished")
    for fn in sorted(os.listdir(RUNS)) if os.path.isdir(RUNS) else []:
        name = fn[:-3]
        if fn.endswith(".h5") and not os.path.exists(os.path.join(SUMMARIES, name + ".json")):
            os.makedirs(target, exist_ok=True)
            shutil.copyfile(os.path.join(RUNS, fn), os.path.join(target, fn))
            print(f"parked {fn}", file=sys.stderr)


def print_status(seeds):
    """The grid's runs for these seeds: how many are summarised, and each one that is not, with
    its state (running, stopped in out/<study>/ with its last completed tap, parked, or not begun)."""
    names = [name_of(f, l, phi, seed) for seed in seeds for f, l, _s, shapes in GRID for phi in shapes]
    left = [n for n in names if not os.path.exists(os.path.join(SUMMARIES, n + ".json"))]
    print(f"{os.path.basename(SUMMARIES)}: {len(names) - len(left)} of {len(names)} runs summarised (seeds "
          f"{', '.join(map(str, seeds))})")
    for name in left:
        out = os.path.join(RUNS, name + ".h5")
        parked = os.path.join(SUMMARIES, "unfinished", name + ".h5")
        if os.path.exists(out):
            try:
                done = len(runfile.read_run(out)["taps"].get("eta", [])) - 1
                where = "the fill" if done < 0 else f"tap {done} of {TAPS}"
            except (OSError, KeyError):
                where = "unreadable now"
            writer = runfile.holder(out)
            state = f"running (pid {writer})" if writer else "stopped"
            print(f"  {name}: {state}, at {where}")
        else:
            print(f"  {name}: {'parked (resumes from data/)' if os.path.exists(parked) else 'not begun'}")


def cell(values, digits):
    m, e = mean_se(values)
    if not np.isfinite(m):
        return "–"
    return f"{m:.{digits}f} ± {e:.{digits}f}" if np.isfinite(e) else f"{m:.{digits}f}"


def delta(group, reference, name, index):
    """Δ of one column: the difference to the reference run of the same seed (the same fill
    placement), averaged over the seeds both rows have, with the standard error of those
    differences. Pairing by seed keeps a row of one seed from being compared with a reference
    averaged over more, and takes the seeds' common scatter out of the difference."""
    base = {g["seed"]: g["taps"][name][index] for g in reference}
    differences = [g["taps"][name][index] - base[g["seed"]] for g in group if g["seed"] in base]
    if not differences:
        return "–"
    d, e = mean_se(differences)
    return f"{d:+.3f} ({abs(d) / e:.1f})" if np.isfinite(e) and e > 0 else f"{d:+.3f}"


def report(out_path):
    rows = {}
    for fn in sorted(os.listdir(SUMMARIES)) if os.path.isdir(SUMMARIES) else []:
        if fn.endswith(".json"):
            d = json.load(open(os.path.join(SUMMARIES, fn)))
            rows.setdefault((d["factor"], d["level"], d["phi"]), []).append(d)
    t = TAPS
    lines = [f"# {STUDY['title']}", "",
             f"Generated by `validation/sensitivity.py --study {os.path.basename(SUMMARIES)}` from "
             f"data/{os.path.basename(SUMMARIES)}/*.json (one per run): {STUDY['setup']}. Mean ± standard error over "
             f"the seeds present (one seed: no error). Index 0 is after the fill, {t} after the last tap. Δ is the "
             f"difference to the reference row ({STUDY['reference'][0]}: {STUDY['reference'][1]}) of the same φ after "
             f"the last tap, seed by seed (the same fill placement), averaged over the seeds both rows have, with |Δ| "
             f"in standard errors of those differences in brackets (two seeds or more). Cost: wall time of one run on one thread "
             f"(other jobs sharing the machine) and its steps.", "",
             f"| factor | level | φ | seeds | η0 | Z0 | C0 | C0/Z0 | η{t} | Z{t} | C{t} | C{t}/Z{t} | Δη{t} | ΔZ{t} | ΔC{t} "
             "| at rest | wall (min) | steps (M) |",
             "| --- " * 18 + "|"]
    order = {f: i for i, (f, *_rest) in enumerate(GRID)}
    for (factor, level, phi), group in sorted(rows.items(), key=lambda kv: (order.get(kv[0][0], 99), kv[0][1], -kv[0][2])):
        reference = rows.get(STUDY["reference"] + (phi,), [])
        def col(name, index):
            return [g["taps"][name][index] for g in group]
        ratio0 = [g["taps"]["C"][0] / g["taps"]["Z"][0] for g in group]
        ratio = [g["taps"]["C"][-1] / g["taps"]["Z"][-1] for g in group]
        rest = sum(int(sum(g["taps"]["relax_reached_rest"])) for g in group)
        total = sum(len(g["taps"]["relax_reached_rest"]) for g in group)
        lines.append(f"| {factor} | {level} | {phi} | {len(group)} | {cell(col('eta', 0), 3)} | {cell(col('Z', 0), 2)} "
                     f"| {cell(col('C', 0), 2)} | {cell(ratio0, 2)} | {cell(col('eta', -1), 3)} | {cell(col('Z', -1), 2)} "
                     f"| {cell(col('C', -1), 2)} | {cell(ratio, 2)} | {delta(group, reference, 'eta', -1)} "
                     f"| {delta(group, reference, 'Z', -1)} | {delta(group, reference, 'C', -1)} | {rest}/{total} "
                     f"| {cell([g['taps']['wall_seconds'][-1] / 60 for g in group], 1)} "
                     f"| {cell([g['taps']['steps'][-1] / 1e6 for g in group], 2)} |")
    names = ["eta_half_density_surface", "eta_top_layer_surface", "eta_highest_point", "Z_pile", "Z_core",
             "Z_with_walls", "C_pile", "C_core", "C_with_walls"]
    lines += ["", "### Definitions side by side (the same runs)", "",
              "η over three free surfaces: where the horizontally averaged solid fraction falls to half its bulk "
              "value (the code's, docs/physics.md), the mean top of the grains within one diameter of the highest "
              "centre, and the highest point of any grain. Z and C over the whole pile (the code's; recounted here "
              "from the snapshot's geometry, equal to the run's), over the core (centres more than 1 D from the "
              "cylinder, the floor and the surface) and with the walls (cylinder, floor) counted as neighbours and "
              "their child contacts as contacts. Mean over the seeds; after the fill / after the last tap.", "",
              "| factor | level | φ | " + " | ".join(names) + " |", "| --- " * (3 + len(names)) + "|"]
    for (factor, level, phi), group in sorted(rows.items(), key=lambda kv: (order.get(kv[0][0], 99), kv[0][1], -kv[0][2])):
        with_defs = [g for g in group if "definitions" in g]
        if not with_defs:
            continue
        cells = []
        for name in names:
            first = np.mean([g["definitions"][0][name] for g in with_defs])
            last = np.mean([g["definitions"][-1][name] for g in with_defs])
            digits = 3 if name.startswith("eta") else 2
            cells.append(f"{first:.{digits}f} / {last:.{digits}f}")
        lines.append(f"| {factor} | {level} | {phi} | " + " | ".join(cells) + " |")
    missing = [name_of(f, l, phi, seed) for f, l, _, shapes in GRID for phi in shapes for seed in SEEDS
               if not os.path.exists(os.path.join(SUMMARIES, name_of(f, l, phi, seed) + ".json"))]
    lines += ["", f"Runs of the grid still missing: {len(missing)} of "
              f"{sum(len(shapes) * len(SEEDS) for *_x, shapes in GRID)}.", ""]
    notes = os.path.join(ROOT, "validation", os.path.basename(SUMMARIES) + "_notes.md")
    if os.path.exists(notes):
        lines += [open(notes).read().rstrip(), ""]
    open(out_path, "w").write("\n".join(lines))
    print(f"wrote {out_path}", file=sys.stderr)


def main():
    global BIN
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--study", choices=sorted(STUDIES), default="sensitivity")
    p.add_argument("--jobs", type=int, default=2)
    p.add_argument("--only", nargs="*", help='settings to run, each a factor ("k_t") or a factor and its level '
                   '("explicit dashpots:t_c/40"), in the order given (default: the whole grid)')
    p.add_argument("--seeds", type=int, nargs="*", help="seeds to run (default: the study's)")
    p.add_argument("--report-only", action="store_true")
    p.add_argument("--status", action="store_true",
                   help="each run of the grid not yet summarised: running, stopped (resumable here) or parked")
    p.add_argument("--park", action="store_true",
                   help="copy the unfinished runs into data/<study>/unfinished/ (to commit before a machine stops)")
    p.add_argument("--interlock", help="the binary (default: the campaign's engine, data/runs/ENGINE, so that a "
                   "run resumed after later commits keeps its bits)")
    p.add_argument("--out", help="the report (default docs/<study>.md)")
    args = p.parse_args()
    select(args.study)
    BIN = args.interlock or (BIN if args.report_only or args.park else runfile.campaign_binary())
    args.out = args.out or os.path.join(ROOT, "docs", args.study + ".md")
    if args.park:
        park()
        return
    if args.status:
        print_status(args.seeds or SEEDS)
        return
    if not args.report_only:
        # Seed 1 of every setting first, then seed 2: a stopped session leaves a whole grid of one seed.
        # With --only, the settings in the order named, each seed-major as well.
        wanted = args.only or [None]
        unknown = [w for w in args.only or [] if not any(w in (f, f"{f}:{l}") for f, l, *_x in GRID)]
        if unknown:
            p.error(f"not a factor or factor:level of the {args.study} grid: {', '.join(unknown)}")
        jobs = [(f, l, s, phi, seed) for seed in (args.seeds or SEEDS) for w in wanted
                for f, l, s, shapes in GRID for phi in shapes if w is None or w in (f, f"{f}:{l}")]
        with concurrent.futures.ThreadPoolExecutor(args.jobs) as pool:
            for name, status in pool.map(run_one, jobs):
                print(f"{name}: {status}", file=sys.stderr, flush=True)
                report(args.out)
    report(args.out)


if __name__ == "__main__":
    main()
