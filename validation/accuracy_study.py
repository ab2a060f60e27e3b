#!/usr/bin/python3
"""What accuracy costs in time: sweep dt = t_c/n and k_n for both engines.

    /usr/bin/python3 validation/accuracy_study.py [--jobs 2] [--interlock BIN]

Measures, for each engine, n in {5, 10, 20, 50, 100, 200} and k_n in {1e4, 1e5, 1e6} N/m:
  (a) the restitution error of a central binary collision (data/scenes/collision-head-on.toml);
  (b) the relative kinetic-energy error over a collision with epsilon = 1;
  (d) wall time per simulated second: `interlock bench` ms/step on a stored 1000-grain packing,
      divided by dt(n, k_n) (the cost per step barely depends on n and k_n; the step count does).
and, on a smaller grid (PACKING_GRID below; each run is a fill and 20 taps of 300 grains):
  (c) eta, Z and C after the fill and after 20 taps, mean and standard error over 3 seeds,
      against the finest setting (k_n = 1e6 N/m, the paper's, at the largest n of the grid), for
      the DEM at n in {5, 10, 20, 40} and k_n in {1e4, 1e5, 1e6}, with a looser relaxation
      criterion at the default, and for Bullet at the default.
The packing runs (c) and the rest scan (e) are kept in data/accuracy/ (committed, compact) and reused, so an
interrupted study resumes on any machine.
and (e) whether a pile at rest is a stable state of the step (validation/step_stability.py on the
reference runs, and short runs at n between 10 and 20 that test what it predicts).
Writes docs/accuracy.md, docs/accuracy.png and docs/accuracy_packing.png.
"""
import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
import numpy as np

import runfile
from runfile import BIN, ROOT  # noqa: E402
FRACTIONS = [5, 10, 20, 50, 100, 200]
PHASES = 8  # onset phases within a step per n (a): worst and mean
STIFFNESSES = [1e4, 1e5, 1e6]
ENGINES = ["dem", "bullet"]
# (c): (engine, k_n, n, extra --set overrides, label). The DEM over the whole grid; Bullet, which
# costs several times the DEM per step, at the shipped default (k_n = 1e6, n = 10) and at its own
# finest setting. Each engine is compared with its own finest setting (k_n = 1e6, the paper's,
# n = 40), and the two finest settings with each other. A looser relaxation criterion
# (LOOSE_RELAX) at the default k_n and n is the other lever on the cost of a tap.
LOOSE_RELAX = ("relax.max_speed=0.05", "relax.min_duration=0.01")
PACKING_GRID = ([("dem", k, n, (), "") for k in STIFFNESSES for n in [5, 10, 20, 40] if n < 40 or k >= 1e5]
                + [("dem", 1e6, 10, LOOSE_RELAX, "loose relax"), ("bullet", 1e6, 10, (), ""), ("bullet", 1e6, 40, (), "")])
FINEST = ("dem", 1e6, 40, (), "")


def reference(setting):
    """The finest setting of the setting's engine."""
    return (setting[0],) + FINEST[1:]
DEFAULT = ("dem", 1e6, 10, (), "")  # the shipped defaults (src/scene/scene.hpp): the paper's k_n, dt = t_c/10
PACKING_SEEDS = [1, 2, 3]
# The two finest settings carry the comparison of the engines (and every Δ): two more seeds each.
EXTRA_SEEDS = {FINEST: [4, 5], ("bullet",) + FINEST[1:]: [4, 5]}


def seeds_of(setting):
    return PACKING_SEEDS + EXTRA_SEEDS.get(setting, [])
PACKING_SETS = ["fill.count=300", "container.radius=0.03"]  # 6 D cylinder: a pile about 10 D high
PACKING_TAPS = 20


def run(scene, engine, out, sets):
    cmd = [BIN, "run", scene, "--engine", engine, "-o", out, "--no-progress", "--force"]
    for s in sets:
        cmd += ["--set", s]
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
    return runfile.open_run(out)


def collision(engine, n, k, restitution, tmp):
    scene = os.path.join(ROOT, "data/scenes/collision-head-on.toml")
    # Softer contacts last longer: run for 12 contact times of the softest case.
    duration = 12 * 8.8e-5 * math.sqrt(1e6 / k)
    r = run(scene, engine, os.path.join(tmp, "c.h5"), [f"integration.dt_fraction={n}", f"contact.normal_stiffness={k}",
                                                       f"contact.restitution={restitution}", f"run.duration={duration}",
                                                       "output.trajectory_every=1000000"])
    with r["file"] as f:
        v = f["snapshots"]["00000"]["velocity"][:]
    ratio = -v[0, 0] / 1.0
    dt = r["dt"]
    return ratio, dt


def packing_path(setting, seed):
    engine, k, n, extra, _ = setting
    tag = "-loose" if extra else ""
    # Committed (compact: two snapshots, no child spheres), so that the study resumes on any machine.
    return os.path.join(ROOT, "data", "accuracy", f"pack-{engine}-k{k:.0e}-n{n}{tag}-seed{seed}.h5")


def packing_run(job):
    """One fill + 20 taps of 300 grains (skipped when its complete file exists)."""
    setting, seed = job
    engine, k, n, extra, _ = setting
    out = packing_path(setting, seed)
    if os.path.exists(out) or os.path.exists(out + ".guard"):
        return out
    scene = os.path.join(ROOT, "data/scenes/paper.toml")
    cmd = ["nice", BIN, "run", scene, "--engine", engine, "--seed", str(seed), "--taps", str(PACKING_TAPS), "-o",
           out + ".part", "--no-progress", "--set", "output.child_spheres=false"]
    for s in PACKING_SETS + [f"contact.normal_stiffness={k}", f"integration.dt_fraction={n}"] + list(extra):
        cmd += ["--set", s]
    done = None
    if os.path.exists(out + ".part"):
        done = subprocess.run(cmd + ["--resume"], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        if done.returncode == 4:  # interrupted before its first rest state: nothing to resume
            os.remove(out + ".part")
            done = None
    if done is None:
        done = subprocess.run(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    if done.returncode == 2 and "viscous tangential law" in done.stderr:
        # Refused up front: dt is beyond the tangential law's limit m_min/k_t (docs/physics.md).
        open(out + ".guard", "w").write(done.stderr)
        return out + ".guard"
    if done.returncode == 3:
        # The overlap guard stopped the run: a result of the study (this setting cannot do it).
        open(out + ".guard", "w").write(done.stderr)
        return out + ".guard"
    if done.returncode != 0:
        raise RuntimeError(" ".join(cmd) + "\n" + done.stderr)
    os.replace(out + ".part", out)
    return out


def packing_study(jobs, run=True):
    """(c): run the grid (in parallel, `jobs` runs at a time; with run=False only what is already
    in data/accuracy/ is used), return one row per setting."""
    from concurrent.futures import ThreadPoolExecutor
    os.makedirs(os.path.join(ROOT, "data", "accuracy"), exist_ok=True)
    todo = [(setting, seed) for setting in PACKING_GRID for seed in seeds_of(setting)] if run else []
    # The reference and the default first (every comparison needs the one, the docs the other),
    # then Bullet (its runs are the longest), then the cheapest: a run costs ~ n sqrt(k_n) steps.
    todo.sort(key=lambda j: (j[0] != FINEST, j[0] != DEFAULT, j[0][0] != "bullet", j[0][2] * math.sqrt(j[0][1])))
    with ThreadPoolExecutor(max_workers=jobs) as pool:
        for out in pool.map(packing_run, todo):
            print("  (c)", os.path.relpath(out, ROOT), flush=True)
    values, stopped = {}, {}
    for setting in PACKING_GRID:
        per_seed = []
        guards = [packing_path(setting, seed) + ".guard" for seed in seeds_of(setting)]
        if any(os.path.exists(g) for g in guards):
            stopped[setting] = [next((line for line in open(g).read().splitlines()
                                      if "instability" in line or "tangential law" in line),
                                     open(g).read().strip()[:200]) for g in guards if os.path.exists(g)]
            continue
        for seed in seeds_of(setting):
            if not os.path.exists(packing_path(setting, seed)):
                continue
            r = runfile.read_run(packing_path(setting, seed))
            t = r["taps"]
            recorded = r["scene"]  # the scene as run, overrides applied
            # data/scenes/paper.toml sets both keys, so the recorded scene has them.
            per_seed.append({"restitution": recorded["contact"]["restitution"],
                             "tangential_damping": recorded["friction"]["tangential_damping"],
                             "eta0": t["eta"][0], "Z0": t["Z"][0], "C0": t["C"][0], "eta": t["eta"][-1],
                             "Z": t["Z"][-1], "C": t["C"][-1], "mu_r": float(np.nanmean(t["mu_r"][1:])),
                             "wall": t["wall_seconds"][-1],
                             "dt": r["dt"], "steps": t["steps"][-1],
                             # what a tap costs: its relaxation (simulated s) and its steps, tap and relaxation
                             "relax_per_tap": float(np.mean(t["relax_time"][1:])),
                             "steps_per_tap": float((t["steps"][-1] - t["steps"][0]) / (len(t["steps"]) - 1)),
                             "m_min": runfile.plan_of_run(packing_path(setting, seed))["smallest_effective_mass"],
                             "rest": float(np.mean(t["relax_reached_rest"][:]))})
        if len(per_seed) >= 2:
            values[setting] = per_seed
    rows = []
    for setting in PACKING_GRID:
        if setting not in stopped and (setting not in values or reference(setting) not in values):
            # Unfinished: what the partial files (completed rest states) already show.
            partial = []
            for seed in seeds_of(setting):
                for path in (packing_path(setting, seed), packing_path(setting, seed) + ".part"):
                    if os.path.exists(path):
                        t = runfile.read_run(path)["taps"]
                        partial.append((len(t["eta"]) - 1, t["relax_reached_rest"]))
                        break
            rows.append({"engine": setting[0], "k_n": setting[1], "n": setting[2], "label": setting[4],
                         "missing": True, "partial": partial})
            continue
        if setting in stopped:
            rows.append({"engine": setting[0], "k_n": setting[1], "n": setting[2], "label": setting[4],
                         "stopped": stopped[setting]})
            continue
        row = {"engine": setting[0], "k_n": setting[1], "n": setting[2], "label": setting[4],
               "seeds": len(values[setting]), "dt": values[setting][0]["dt"],
               "restitution": values[setting][0]["restitution"], "m_min": values[setting][0]["m_min"],
               "tangential_damping": values[setting][0]["tangential_damping"], "wall": float(np.mean([v["wall"] for v in values[setting]])),
               "steps": float(np.mean([v["steps"] for v in values[setting]])),
               "rest": float(np.mean([v["rest"] for v in values[setting]]))}
        for key in ["eta0", "Z0", "C0", "eta", "Z", "C", "mu_r", "relax_per_tap", "steps_per_tap"]:
            x = np.array([v[key] for v in values[setting]])
            ref = np.array([v[key] for v in values[reference(setting)]])
            row[key] = float(x.mean())
            row[key + "_se"] = float(x.std(ddof=1) / math.sqrt(len(x)))
            row["d" + key] = float(x.mean() - ref.mean())
            row["d" + key + "_se"] = float(math.sqrt(x.var(ddof=1) / len(x) + ref.var(ddof=1) / len(ref)))
        rows.append(row)
    return rows


def tangential_number(r):
    """k_t dt / m_min of a row: the explicit viscous tangential law was unstable at 1 or more
    (docs/physics.md); m_min as `interlock plan` gives it for the run's recorded scene."""
    return r["tangential_damping"] * r["dt"] / r["m_min"]


def guard_summary(message):
    """'... at step N (t = T s): the contact ... overlaps by X m, beyond ...' -> 't = T s, overlap X m'."""
    import re
    if "tangential law" in message:
        return "refused: dt beyond the tangential law's limit m_min/k_t"
    t = re.search(r"t = ([\d.e+-]+) s", message)
    x = re.search(r"overlaps by ([\d.e+-]+) m", message)
    return f"t = {t.group(1)} s, overlap {float(x.group(1)) * 1e3:.2f} mm" if t and x else message[:80]


def packing_section(rows, ms_per_step):
    """(c) as Markdown, and its error-against-cost plot docs/accuracy_packing.png."""
    f = FINEST
    out = ["## (c) Packing observables against the finest setting", "",
           f"Each setting: `interlock run data/scenes/paper.toml --taps {PACKING_TAPS} --seed s` with "
           + " ".join(f"`--set {x}`" for x in PACKING_SETS) +
           f" and the setting's `contact.normal_stiffness`, `integration.dt_fraction`; seeds {PACKING_SEEDS} "
           f"(the finest settings also {EXTRA_SEEDS[FINEST]}). "
           f"Reference: the finest setting of the same engine, k_n = {f[1]:.0e} N/m, n = {f[2]} (both engines "
           "integrate the same model; the last line compares their finest settings). Δ = mean(setting) − "
           "mean(reference) over the seeds, ± the combined standard error. Cost: (ms/step of the 1000-grain bench) / dt, as in (d), and "
           "the cost of the protocol, its steps × that ms/step (what the plot shows: it counts the relaxations, "
           "which a coarse step or a loose rest criterion lengthen or shorten); the measured wall time per run is from a machine running other jobs at the same time and only indicative.",
           "", "k_t dt/m_min ≥ 1 (marked ⚠) means the viscous tangential law was integrated beyond its stability "
           "limit (docs/physics.md): those runs were made before `interlock run` refused such a dt, and are kept "
           "because they show what the instability does to a packing.", "",
           "Δμr: the rotational mobility (eq. 6), mean over the taps. Per tap: the relaxation's simulated "
           "duration (its Δ against the reference in brackets) and the steps of a tap and its relaxation: what "
           "the step and k_n cost in the relaxation, not only in the packing.", "",
           "| engine | k_n | n | dt (s) | k_t dt/m_min | η0 | Δη0 | ΔZ0 | ΔC0 | η (20 taps) | Δη | ΔZ | ΔC | Δμr (rad) | "
           "relaxation per tap (s) | steps per tap | "
           "wall s per sim s | steps (fill + 20 taps) | cost: steps × ms/step (s) | relaxations at rest | wall s per run |", "| --- " * 21 + "|"]
    for r in rows:
        name = f"{r['n']}" + (f" ({r['label']})" if r["label"] else "") + (
            f" ({r['seeds']} seeds)" if r.get("seeds", len(PACKING_SEEDS)) != len(PACKING_SEEDS) else "")
        if "stopped" in r:
            out.append(f"| {r['engine']} | {r['k_n']:.0e} | {name} | | stopped by the guard "
                       f"({len(r['stopped'])} of {len(PACKING_SEEDS)} seeds): {guard_summary(r['stopped'][0])} "
                       "| | | | | | | | | | | | | | | | |")
            continue
        if "missing" in r:
            text = "not run yet (`validation/accuracy_study.py`: its (c) runs go to data/accuracy/)"
            if r["partial"]:
                rests = np.concatenate([p[1] for p in r["partial"]])
                text += (f": {len(r['partial'])} seeds reached taps {', '.join(str(p[0]) for p in r['partial'])}; "
                         f"{int(rests.sum())} of {len(rests)} relaxations met the rest criterion before max_time")
            out.append(f"| {r['engine']} | {r['k_n']:.0e} | {name} | | {text} | | | | | | | | | | | | | | | | |")
            continue
        cost = ms_per_step[r["engine"]] * 1e-3 / r["dt"]

        def d(key):
            return f"{r['d' + key]:+.3f} ± {r['d' + key + '_se']:.3f}"
        gamma = tangential_number(r)
        flag = f"{gamma:.2f}" + (" ⚠" if gamma >= 1 else "")
        out.append(f"| {r['engine']} | {r['k_n']:.0e} | {name} | {r['dt']:.2e} | {flag} | {r['eta0']:.3f} | {d('eta0')} | "
                   f"{d('Z0')} | {d('C0')} | {r['eta']:.3f} | {d('eta')} | {d('Z')} | {d('C')} | {d('mu_r')} | "
                   f"{r['relax_per_tap']:.3f} ({r['drelax_per_tap']:+.3f}) | {r['steps_per_tap']:.0f} | {cost:.0f} | "
                   f"{r['steps']:.3g} | {ms_per_step[r['engine']] * 1e-3 * r['steps']:.0f} | {r['rest']:.0%} | {r['wall']:.0f} |")
    finest = {r["engine"]: r for r in rows if "eta" in r and (r["engine"],) + FINEST[1:] == (r["engine"], r["k_n"], r["n"], (), r["label"])}
    if len(finest) == 2:
        b, d = finest["bullet"], finest["dem"]

        def engines(key):
            return f"{b[key] - d[key]:+.3f} ± {math.hypot(b[key + '_se'], d[key + '_se']):.3f}"
        out += ["", f"Bullet − DEM at the finest setting (k_n = {FINEST[1]:.0e} N/m, n = {FINEST[2]}, {b['seeds']} and "
                f"{d['seeds']} seeds): after the fill Δη0 {engines('eta0')}, ΔZ0 {engines('Z0')}, ΔC0 {engines('C0')}; "
                f"after {PACKING_TAPS} taps Δη {engines('eta')}, ΔZ {engines('Z')}, ΔC {engines('C')}."]
    out += ["", "![packing observables against cost](accuracy_packing.png)", ""]

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, 4, figsize=(18, 4.2))
    colors = {1e4: "tab:blue", 1e5: "tab:orange", 1e6: "tab:green"}
    for ax, key, title in zip(axes, ["eta", "Z", "C", "mu_r"], ["η", "Z", "C", "μr (mean over the taps)"]):
        for r in rows:
            if "stopped" in r or "missing" in r:
                continue
            cost = ms_per_step[r["engine"]] * 1e-3 * r["steps"]
            marker = "x" if tangential_number(r) >= 1 else ("s" if r["label"] else ("D" if r["engine"] == "bullet" else "o"))
            ax.errorbar(cost, r["d" + key], yerr=r["d" + key + "_se"], marker=marker, color=colors[r["k_n"]],
                        capsize=2, linestyle="none")
            ax.annotate(str(r["n"]), (cost, r["d" + key]), fontsize=7, xytext=(3, 3), textcoords="offset points")
        ax.axhline(0, color="k", lw=0.5)
        ax.set_xscale("log")
        ax.set_xlabel("cost of the protocol: its steps × bench ms/step (s)")
        ax.set_title(f"(c) Δ{title}" + ("" if key == "mu_r" else f" after {PACKING_TAPS} taps") + " vs the finest", fontsize=9)
    legend = axes[3]  # the emptiest panel
    for k, c in colors.items():
        legend.plot([], [], "o", color=c, label=f"DEM, k_n = {k:.0e} N/m (label: n)")
    legend.plot([], [], "x", color="k", label="k_t dt/m_min ≥ 1 (now refused)")
    if any(r["engine"] == "bullet" and "eta" in r for r in rows):
        legend.plot([], [], "D", color="tab:green", label="Bullet, k_n = 1e+06 N/m (vs its own finest)")
    if any(r.get("label") for r in rows):
        legend.plot([], [], "s", color="tab:green", label="DEM, loose relaxation")
    legend.legend(fontsize=7, loc="center left")
    fig.tight_layout()
    fig.savefig(os.path.join(ROOT, "docs/accuracy_packing.png"), dpi=110)
    return out


# (e) Is a pile at rest a stable state of the step? The linearised step (validation/step_stability.py)
# about the reference runs' rested piles, and, as the nonlinear test of what it predicts, short
# runs (fill + SCAN_TAPS taps, seed 1) at n between the grid's 10 and 20: do they come to rest?
STABILITY_N = [10, 12, 14, 16, 20, 30, 40]
STABILITY_EXTRA = ("data/packings/settled-phi0.494-n1000.h5", [10, 20, 40])  # the most interlocked shape
SCAN_N = [12, 14, 16]
SCAN_TAPS = 2


def scan_path(n):
    return os.path.join(ROOT, "data", "accuracy", f"scan-dem-k1e+06-n{n}-seed1.h5")


def scan_run(n):
    """Fill + SCAN_TAPS taps at dt = t_c/n (skipped when the file exists; a partial file from an
    interrupted run counts for the rest states it holds)."""
    out = scan_path(n)
    if os.path.exists(out):
        return out
    os.makedirs(os.path.dirname(out), exist_ok=True)
    cmd = ["nice", BIN, "run", os.path.join(ROOT, "data/scenes/paper.toml"), "--engine", "dem", "--seed", "1", "--taps",
           str(SCAN_TAPS), "-o", out, "--no-progress", "--force", "--set", "output.child_spheres=false"]
    for x in PACKING_SETS + [f"integration.dt_fraction={n}"]:
        cmd += ["--set", x]
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
    return out


def rest_summary(path):
    """Rest states, mean |F_n|/mg and the median angular speed after the fill of one run file."""
    run = runfile.open_run(path)
    with run["file"] as f:
        t = run["taps"]
        w = np.linalg.norm(f["snapshots"]["00000"]["angular_velocity"][:], axis=1)
        return {"rest": t["relax_reached_rest"][:].astype(int).tolist(), "force0": float(t["mean_force_over_mg"][0]),
                "omega0": float(np.median(w))}


def stability_section(run=True):
    """(e) as Markdown. The linear analyses are cached in out/accuracy/stability-*.json."""
    sys.path.insert(0, os.path.join(ROOT, "validation"))
    import step_stability

    def cached(path, ns):
        cache = os.path.join(ROOT, "out", "accuracy", "stability-" + os.path.basename(path) + ".json")
        if os.path.exists(cache):
            result = json.load(open(cache))
            if [r["n"] for r in result["steps"]] == ns:
                return result
        result = step_stability.analyse(path, ns=ns)
        os.makedirs(os.path.dirname(cache), exist_ok=True)
        json.dump(result, open(cache, "w"))
        return result
    if run:
        for n in SCAN_N:
            scan_run(n)
    refs = [packing_path(FINEST, seed) for seed in PACKING_SEEDS if os.path.exists(packing_path(FINEST, seed))]
    out = ["## (e) Is a pile at rest a stable state of the time step?", "",
           "dt = t_c/n is chosen from one contact. In a pile the dashpots of all of a grain's contacts act on "
           "the same rotation, so the fastest damping rate of the contact network is several times the single "
           "contact's. `/usr/bin/python3 validation/step_stability.py RUN.h5` linearises the DEM's step about a "
           "stored snapshot (every overlapping child pair and wall contact: spring k_n and dashpot γ_n along n, "
           "viscous k_t in the tangent plane, acting at the contact point) and iterates it from a random "
           "disturbance. Growth per step > 1: the pile at rest is not a fixed point of the step; a disturbance "
           "grows until the Coulomb bound (tangential) or the opening of contacts (normal) stops it. "
           "c_max dt: the network's fastest damping rate times dt (one degree of freedom: stable iff < 1); "
           "ω_max dt: its fastest undamped frequency times dt (stable iff < 2); k_t dt/m_min: the "
           "single-contact number `interlock run` checks.", "",
           f"Rested piles of the reference runs (k_n = 1e6 N/m, n = {FINEST[2]}, 300 grains, φ = 0.798, after "
           f"{PACKING_TAPS} taps), seeds {PACKING_SEEDS[:len(refs)]}: mean (min–max over the seeds).", "",
           "| n | ω_max dt | c_max dt, normal dashpots | c_max dt, tangential dashpots | k_t dt/m_min | growth per step, explicit dashpots | growth per step, implicit (shipped) |",
           "| --- | --- | --- | --- | --- | --- | --- |"]
    results = [cached(p, STABILITY_N) for p in refs]
    if results:
        for i, n in enumerate(STABILITY_N):
            def cell(key, digits=2):
                x = [r["steps"][i][key] for r in results]
                return f"{np.mean(x):.{digits}f} ({min(x):.{digits}f}–{max(x):.{digits}f})"
            out.append(f"| {n} | {cell('omega_max_dt')} | {cell('normal_damping_dt')} | {cell('tangential_damping_dt')} | "
                       f"{cell('single_contact_tangential_dt')} | {cell('growth_per_step', 3)} | "
                       f"{cell('growth_per_step_implicit', 4)} |")
    extra, ns = STABILITY_EXTRA
    if os.path.exists(os.path.join(ROOT, extra)):
        r = cached(os.path.join(ROOT, extra), ns)
        out += ["", f"The most interlocked shape, `{extra}` ({r['grains']} grains at rest, φ = 0.494): "
                + "; ".join(f"n = {x['n']}: c_max dt normal {x['normal_damping_dt']:.2f}, tangential "
                            f"{x['tangential_damping_dt']:.2f}, growth per step with explicit dashpots "
                            f"{x['growth_per_step']:.3f}, with the shipped implicit ones "
                            f"{x.get('growth_per_step_implicit', float('nan')):.4f}" for x in r["steps"])
                + " (a growth of 1 + 2 ln 2 / 4000 = 1.0003 is that of a freely drifting mode, a rattler's: "
                "validation/step_stability.py)."]
    out += ["", f"Does a pile come to rest? Seed 1, 300 grains, k_n = 1e6 N/m, the fill and the first taps "
            f"(n = {', '.join(map(str, SCAN_N))}: `interlock run data/scenes/paper.toml --taps {SCAN_TAPS}` with the (c) "
            "overrides; n = 10, 20, 40: the (c) runs). Rest: the relaxations that met the rest criterion before "
            "max_time. The mean normal force and the median angular speed after the fill show the jitter.", "",
            "| n | relaxations at rest (fill, taps) | mean F_n/mg after the fill | median angular speed after the fill (rad/s) |",
            "| --- | --- | --- | --- |"]
    paths = {n: scan_path(n) for n in SCAN_N}
    paths.update({n: packing_path(("dem", 1e6, n, (), ""), 1) for n in [10, 20, 40]})
    for n in sorted(paths):
        if not os.path.exists(paths[n]):
            out.append(f"| {n} | not run | | |")
            continue
        r = rest_summary(paths[n])
        first = "".join("y" if x else "n" for x in r["rest"][:SCAN_TAPS + 1])
        more = f" (all {len(r['rest'])}: {sum(r['rest'])} at rest)" if len(r["rest"]) > SCAN_TAPS + 1 else ""
        out.append(f"| {n} | {first}{more} | {r['force0']:.2f} | {r['omega0']:.3f} |")
    return out + [""]


# (d') The DEM's Verlet skin: a cost knob only (the test VerletSkin.ChangesTheCostNotTheTrajectory/dem
# shows the same bits for skins of 1e-6, 0.05 and 2), timed on the fill and one tap of the (c) scene.
SKINS = [0.1, 0.25, 0.5, 1.0, 2.0]


def skin_section(run=True):
    rows = []
    for skin in SKINS:
        out = os.path.join(ROOT, "out", "accuracy", f"skin-{skin:g}.h5")
        if run and not os.path.exists(out):
            cmd = [BIN, "run", os.path.join(ROOT, "data/scenes/paper.toml"), "--engine", "dem", "--seed", "1", "--taps", "1",
                   "-o", out + ".part", "--no-progress", "--force"]
            for x in PACKING_SETS + [f"integration.verlet_skin={skin}"]:
                cmd += ["--set", x]
            subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
            os.replace(out + ".part", out)
        if os.path.exists(out):
            t = runfile.read_run(out)["taps"]
            rows.append((skin, float(t["wall_seconds"][-1]), int(t["steps"][-1]), float(t["eta"][-1]), float(t["Z"][-1])))
    if not rows:
        return []
    out = ["## (d') The DEM's Verlet skin", "",
           "The skin (`[integration] verlet_skin`, in smallest child radii) trades list size against rebuilds; it does "
           "not change the result: the neighbour list holds every pair within 2 r + skin and is rebuilt before any "
           "pair can close the gap, and forces are summed in a fixed order, so the trajectory is the same to the bit "
           "(test `VerletSkin.ChangesTheCostNotTheTrajectory/dem`, and η, Z below). Timed on the fill and one tap of the "
           "(c) scene (300 grains, seed 1, k_n = 1e6 N/m, the shipped n = 10, 1 thread); wall times from a machine that may be "
           "running other jobs.", "",
           "| skin | wall s (fill + 1 tap) | steps | η | Z |", "| --- | --- | --- | --- | --- |"]
    out += [f"| {skin:g} | {wall:.0f} | {steps} | {eta:.4f} | {z:.3f} |" for skin, wall, steps, eta, z in rows]
    return out + [""]


def main():
    global BIN
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--packing", default=os.path.join(ROOT, "data/packings/settled-phi0.798-n1000.h5"))
    p.add_argument("--jobs", type=int, default=2, help="packing runs at a time (c)")
    p.add_argument("--interlock", default=BIN, help="the interlock binary")
    p.add_argument("--no-packing-runs", action="store_true",
                   help="(c) from the runs already in data/accuracy/ only; settings without them are listed as not run")
    args = p.parse_args()
    BIN = args.interlock
    packing_rows = packing_study(args.jobs, run=not args.no_packing_runs)

    bench = subprocess.run([BIN, "bench", args.packing, "--threads", "1", "--steps", "300", "--json"], check=True,
                           capture_output=True, text=True).stdout
    ms_per_step = {r["engine"]: r["ms_per_step"] for r in map(json.loads, bench.splitlines()) if "engine" in r}
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for engine in ENGINES:
            for k in STIFFNESSES:
                for n in FRACTIONS:
                    # The phase of the onset within a step: the spheres meet after gap / (2 v dt)
                    # steps; stretching n by j / (8 S), S that many steps, moves the onset by
                    # about j/8 of a step while changing dt by less than 1/(8 S) (0.6% at n = 20).
                    t_c = 8.78e-5 * math.sqrt(1e6 / k)
                    steps_to_contact = 2e-4 / (2.0 * 1.0 * t_c / n)
                    errors, energies, dt = [], [], None
                    for j in range(PHASES):
                        nj = n * (1.0 + j / (PHASES * steps_to_contact))
                        e_ratio, dt_j = collision(engine, nj, k, 0.25, tmp)
                        elastic, _ = collision(engine, nj, k, 1.0, tmp)
                        errors.append(abs(e_ratio / 0.25 - 1.0))
                        energies.append(abs(elastic ** 2 - 1.0))
                        dt = dt if dt is not None else dt_j
                    row = {"engine": engine, "k_n": k, "n": n, "dt": dt,
                           "restitution_error": max(errors), "restitution_error_mean": float(np.mean(errors)),
                           "energy_error": max(energies), "energy_error_mean": float(np.mean(energies)),
                           "wall_per_sim_second": ms_per_step[engine] * 1e-3 / dt}
                    rows.append(row)
                    print(json.dumps(row), flush=True)

    # Table and plot.
    os.makedirs(os.path.join(ROOT, "docs"), exist_ok=True)
    lines = ["# What accuracy costs in time", "",
             "Generated by `/usr/bin/python3 validation/accuracy_study.py` (do not edit by hand).", "",
             f"Cost per step: `interlock bench` on `{os.path.relpath(args.packing, ROOT)}` (1000 grains, 1 thread): " +
             ", ".join(f"{e} {ms:.3f} ms/step" for e, ms in ms_per_step.items()) +
             ". Wall time per simulated second = (ms/step) / dt.", "",
             f"(a) and (b) over {PHASES} phases of the contact's onset within a step (n stretched by j/(8 S), S the "
             "steps before the spheres meet: the onset moves by j/8 of a step, dt by less than 0.6%): the worst and "
             "the mean. The law is the shipped one (impulse-window onset and end, γ_n for the step, implicit "
             "dashpots; docs/physics.md).", "",
             "| engine | k_n (N/m) | n = t_c/dt | dt (s) | restitution error (a), worst / mean | energy error, ε = 1 (b), worst / mean | wall s per simulated s (d) |",
             "| --- | --- | --- | --- | --- | --- | --- |"]
    for r in rows:
        lines.append(f"| {r['engine']} | {r['k_n']:.0e} | {r['n']} | {r['dt']:.3e} | {r['restitution_error']:.2e} / "
                     f"{r['restitution_error_mean']:.2e} | {r['energy_error']:.2e} / {r['energy_error_mean']:.2e} | "
                     f"{r['wall_per_sim_second']:.0f} |")
    lines += ["", "![error against cost](accuracy.png)", "",
              "**Reading the restitution curves.** The curves show the worst over the onset phases. A dashpot "
              "force that jumps to γ_n v_n at the step where a contact begins has a first-order error whose size "
              "depends on the phase (measured with that law, commit 1fcc276: 5.5% at n = 25.5 down to 0.68% at "
              "200.5); the impulse window (docs/physics.md) averages the force over the part of the step in "
              "contact, so the worst phase converges at second order, and γ_n for the step removes the scheme's "
              "bias at each n. Both engines show the same numbers, because both evaluate the same law at the "
              "same positions and extrapolated velocities.", "",
              ]
    lines += skin_section(run=not args.no_packing_runs)
    lines += packing_section(packing_rows, ms_per_step)
    lines += stability_section(run=not args.no_packing_runs)
    notes = os.path.join(ROOT, "validation", "accuracy_notes.md")
    if os.path.exists(notes):  # the hand-written reading and the recommendation
        lines += [open(notes).read().strip(), ""]
    open(os.path.join(ROOT, "docs/accuracy.md"), "w").write("\n".join(lines) + "\n")

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    for ax, key, title in [(axes[0], "restitution_error", "(a) restitution error, ε = 0.25"),
                           (axes[1], "energy_error", "(b) kinetic energy error, ε = 1")]:
        for engine, marker in [("dem", "o"), ("bullet", "x")]:
            for k, color in zip(STIFFNESSES, ["tab:blue", "tab:orange", "tab:green"]):
                sel = [r for r in rows if r["engine"] == engine and r["k_n"] == k]
                ax.loglog([r["wall_per_sim_second"] for r in sel], [max(r[key], 1e-17) for r in sel], marker=marker,
                          color=color, linestyle="-" if engine == "dem" else "--",
                          label=f"{engine}, k_n = {k:.0e} N/m")
        ax.set_xlabel("wall seconds per simulated second (1000 grains, 1 thread)")
        ax.set_ylabel("relative error")
        ax.set_title(title)
        ax.grid(True, which="both", alpha=0.3)
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(os.path.join(ROOT, "docs/accuracy.png"), dpi=110)
    return 0


if __name__ == "__main__":
    sys.exit(main())
