#!/usr/bin/python3
"""The relaxation study: tau and eta_inf - eta0 of eq. (4) against the rest criterion, 100 taps.

    /usr/bin/python3 validation/dynamics.py            # docs/dynamics.md and docs/dynamics/*.png
    /usr/bin/python3 validation/dynamics.py --runs     # the study's runs still to do, in order, one per line

Snakemake target `dynamics` (validation/Snakefile) runs what is missing, then this report. The
runs: data/scenes/paper.toml (1000 grains), the DEM on one thread, phi = 0.494 and 0.798, seeds 1
and 2 (the reproduction's placements), 100 taps, under three rest criteria (CRITERIA below); the
default criterion's runs are the reproduction's own (data/runs, their first 100 taps). Each run
is one compact file in data/dynamics/ (committed as it progresses, resumed from it). Whatever
the files hold is reported; a run not started yet is a row saying so.
"""
import argparse
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import runfile  # noqa: E402
from runfile import ROOT, mean_se  # noqa: E402

DATA = os.path.join(ROOT, "data", "dynamics")
DOC = os.path.join(ROOT, "docs", "dynamics.md")
FIGURES = os.path.join(ROOT, "docs", "dynamics")
SHAPES = ["0.494", "0.798"]
SEEDS = [1, 2]
TAPS = 100
FIT_LENGTHS = [10, 50, 100]
# The rest criteria ([relax]). strict: the sensitivity study's stricter level, under which the
# 10-tap tau came to the paper's 5 for both shapes but 5 and 8 of its 22 relaxations ended at the
# 2 s cap; its cap is raised to 10 s. middle: each threshold the geometric mean of the default's
# and the strict one's (the tail of a relaxation decays about exponentially, so a geometric step
# is about an equal step in time), the duration their mean; the same 10 s cap.
CRITERIA = {
    "default": dict(label="default: 0.01 m/s, 1e-8 J, 0.02 s (cap 2 s)", sets=[]),
    "middle": dict(label="middle: 0.0045 m/s, 3e-9 J, 0.035 s (cap 10 s)",
                   sets=["relax.max_speed=0.0045", "relax.kinetic_energy=3e-9", "relax.min_duration=0.035",
                         "relax.max_time=10"]),
    "strict": dict(label="strict: 0.002 m/s, 1e-9 J, 0.05 s (cap 10 s)",
                   sets=["relax.max_speed=0.002", "relax.kinetic_energy=1e-9", "relax.min_duration=0.05",
                         "relax.max_time=10"]),
}
# The order the runs are made in (issue: phi = 0.494 strict first, then 0.798 strict, then middle).
ORDER = [("strict", "0.494"), ("strict", "0.798"), ("middle", "0.494"), ("middle", "0.798")]


def path_of(criterion, phi, seed):
    if criterion == "default":
        return os.path.join(ROOT, "data", "runs", f"phi{phi}-dem-seed{seed}.h5")
    return os.path.join(DATA, f"phi{phi}-{criterion}-seed{seed}.h5")


def missing_runs():
    """(criterion, phi, seed) of every study run not complete yet, in the study's order."""
    out = []
    for criterion, phi in ORDER:
        for seed in SEEDS:
            path = path_of(criterion, phi, seed)
            if not os.path.exists(path) or not runfile.read_run(path)["complete"]:
                out.append((criterion, phi, seed))
    return out


def group(criterion, phi):
    """The runs of one criterion and shape that exist, each with its first TAPS taps."""
    runs = []
    for seed in SEEDS:
        path = path_of(criterion, phi, seed)
        if os.path.exists(path):
            r = runfile.read_run(path)
            r["path"] = path
            r["done"] = len(r["taps"]["eta"]) - 1
            runs.append(r)
    return runs


def cell(values, digits=2):
    values = [v for v in values if v is not None and np.isfinite(v)]
    if not values:
        return "–"
    m, se = mean_se(values)
    return f"{m:.{digits}f}" + (f" ± {se:.{digits}f}" if len(values) > 1 else "")


def summarise(criterion, phi):
    runs = group(criterion, phi)
    s = dict(runs=runs, seeds=len(runs), taps=min((r["done"] for r in runs), default=0))
    if not runs:
        return s
    last = min(s["taps"], TAPS)
    s["fixed"] = {}
    for t in FIT_LENGTHS:
        if t <= last:
            fits = [runfile.analyze(r["path"], up_to=t) for r in runs]
            s["fixed"][t] = ([f["tau"] if f.get("fit_converged") else None for f in fits],
                             [f["eta_infinity"] if f.get("fit_converged") else None for f in fits])
    mean_eta = np.mean([np.array(r["taps"]["eta"][:last + 1]) for r in runs], axis=0)
    s["free"] = {t: runfile.fit_eq4(mean_eta[:t + 1], free=True) for t in FIT_LENGTHS if t <= last}
    s["mean_eta"] = mean_eta
    at = [runfile.analyze(r["path"], up_to=last) for r in runs]
    s["gain"] = [a["eta_last"] - a["eta0"] for a in at]
    for key, name in (("Z", "Z"), ("C", "C"), ("mu_r", "mu_r")):
        s[key] = [a.get(name) for a in at]
    rest = [np.array(r["taps"]["relax_reached_rest"][1:last + 1]) for r in runs]
    s["capped"] = int(sum((x < 0.5).sum() for x in rest))
    s["relaxations"] = int(sum(len(x) for x in rest))
    steps = [np.diff(np.array(r["taps"]["steps"][:last + 1])) for r in runs]
    wall = [np.diff(np.array(r["taps"]["wall_seconds"][:last + 1])) for r in runs]
    relax = [np.array(r["taps"]["relax_time"][1:last + 1]) for r in runs]
    s["steps_per_tap"] = [x.mean() for x in steps if len(x)]
    s["wall_per_tap"] = [x.mean() for x in wall if len(x)]
    s["relax_per_tap"] = [x.mean() for x in relax if len(x)]
    s["last"] = last
    return s


def compare(a, b):
    """'x vs y (d combined s.e.)' of two lists of per-seed values."""
    va = [v for v in a if v is not None and np.isfinite(v)]
    vb = [v for v in b if v is not None and np.isfinite(v)]
    if len(va) < 2 or len(vb) < 2:
        return None
    (ma, sa), (mb, sb) = mean_se(va), mean_se(vb)
    combined = np.hypot(sa, sb)
    return ma, mb, (ma - mb) / combined if combined > 0 else np.inf


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--runs", action="store_true", help="print the runs still to do (criterion phi seed), in order")
    a = p.parse_args()
    if a.runs:
        for criterion, phi, seed in missing_runs():
            print(criterion, phi, seed, " ".join(CRITERIA[criterion]["sets"]))
        return
    summaries = {(c, phi): summarise(c, phi) for c in CRITERIA for phi in SHAPES}
    out = ["# Why our compaction is slower than the paper's: the rest criterion over 100 taps", "",
           "Generated by `validation/dynamics.py` (Snakemake target `dynamics`) from data/dynamics/ and, for the "
           "default criterion, the reproduction's runs (data/runs, their first 100 taps). data/scenes/paper.toml, "
           "1000 grains, the DEM, seeds 1 and 2 (the same fill placements under every criterion). Each criterion "
           "is `[relax]`: at rest when, for the duration, the kinetic energy per grain and the fastest point stay "
           "below the thresholds; the cap ends a relaxation that does not get there (counted below).", "",
           "| criterion | [relax] |", "| --- | --- |"]
    for c, spec in CRITERIA.items():
        out.append(f"| {c} | {spec['label']}; " + (", ".join(f"`{x}`" for x in spec["sets"]) or "paper.toml as shipped") + " |")
    out += ["", "The strict level is the sensitivity study's stricter one (docs/sensitivity.md), whose cap of 2 s "
            "stopped 5 and 8 of its 22 relaxations; here its cap is 10 s. The middle level takes each threshold "
            "at the geometric mean of the default's and the strict one's (a relaxation's tail decays about "
            "exponentially, so a geometric step is about an equal step in time) and the mean duration.", "",
            "## Eq. (4) fitted over taps 0–10, 0–50, 0–100", "",
            "τ (taps) and η∞ with η0 fixed at η(0) (`interlock analyze --up-to t`, mean ± s.e. over the seeds), "
            "and with η0 free (least squares on the seeds' mean curve).", "",
            "| criterion | φ | seeds | taps | " + " | ".join(f"τ 0–{t}" for t in FIT_LENGTHS) + " | " +
            " | ".join(f"η∞ 0–{t}" for t in FIT_LENGTHS) + " | " + " | ".join(f"τ free 0–{t}" for t in FIT_LENGTHS) + " |",
            "| --- " * (4 + 3 * len(FIT_LENGTHS)) + "|"]
    for (c, phi), s in summaries.items():
        if not s["seeds"]:
            out.append(f"| {c} | {phi} | 0 | not run |" + " |" * (3 * len(FIT_LENGTHS)))
            continue
        taus = [cell(s["fixed"][t][0], 1) if t in s["fixed"] else "" for t in FIT_LENGTHS]
        etas = [cell(s["fixed"][t][1], 3) if t in s["fixed"] else "" for t in FIT_LENGTHS]
        free = [(f"{s['free'][t][0]:.1f}" if s["free"].get(t) else "no fit") if t in s["free"] else "" for t in FIT_LENGTHS]
        out.append(f"| {c} | {phi} | {s['seeds']} | {s['taps']} | " + " | ".join(taus + etas + free) + " |")
    out += ["", "## At tap 100, and what each criterion costs", "",
            "η_t − η0, Z, C and μr at the last tap reported (100, or as far as the runs are), the relaxations that "
            "ended at the cap, and per tap: the simulated relaxation, the steps and the wall time (one thread).", "",
            "| criterion | φ | tap | η_t − η0 | Z | C | μr | at the cap | relaxation per tap (s) | steps per tap | wall per tap (s) |",
            "| --- " * 11 + "|"]
    for (c, phi), s in summaries.items():
        if not s["seeds"]:
            out.append(f"| {c} | {phi} | not run |" + " |" * 8)
            continue
        out.append(f"| {c} | {phi} | {s['last']} | {cell(s['gain'], 3)} | {cell(s['Z'])} | {cell(s['C'])} | "
                   f"{cell(s['mu_r'], 3)} | {s['capped']}/{s['relaxations']} | {cell(s['relax_per_tap'], 3)} | "
                   f"{cell(s['steps_per_tap'], 0)} | {cell(s['wall_per_tap'], 1)} |")
    out += ["", "## The answers, from the files", ""]
    for c in CRITERIA:
        a, b = summaries[(c, "0.494")], summaries[(c, "0.798")]
        if not a["seeds"] or not b["seeds"]:
            out.append(f"- **{c}**: not answered yet (runs missing for " +
                       " and ".join(phi for phi in SHAPES if not summaries[(c, phi)]["seeds"]) + ").")
            continue
        t = max(x for x in FIT_LENGTHS if x in a["fixed"] and x in b["fixed"]) if a["fixed"] and b["fixed"] else None
        tau = compare(a["fixed"][t][0], b["fixed"][t][0]) if t else None
        gain = compare(a["gain"], b["gain"])
        words = [f"**{c}**"]
        if tau:
            words.append(f"τ over 0–{t}: {tau[0]:.1f} (φ = 0.494) against {tau[1]:.1f} (φ = 0.798), "
                         f"{tau[2]:+.1f} combined s.e. ({'independent of φ within 2 s.e.' if abs(tau[2]) < 2 else 'not independent of φ'})")
        if gain:
            words.append(f"η_t − η0: {gain[0]:.3f} against {gain[1]:.3f}, {gain[2]:+.1f} combined s.e. "
                         f"({'independent of φ within 2 s.e.' if abs(gain[2]) < 2 else 'not independent of φ'})")
        out.append("- " + "; ".join(words) + ".")
    out += ["", "The paper: τ ≈ 5 ± 2 for every shape, and η∞ − η0 independent of φ (Fig. 2).", ""]
    if any(s["seeds"] for s in summaries.values()):
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        os.makedirs(FIGURES, exist_ok=True)
        fig, axes = plt.subplots(1, 2, figsize=(10, 4), sharey=False)
        for ax, phi in zip(axes, SHAPES):
            for c, style in zip(CRITERIA, ["-", "--", ":"]):
                s = summaries[(c, phi)]
                if s["seeds"]:
                    ax.semilogx(np.arange(1, len(s["mean_eta"]) + 1), s["mean_eta"], style, label=c)
            ax.set_title(f"φ = {phi}")
            ax.set_xlabel("1 + t (taps)")
            ax.set_ylabel("η (mean of the seeds)")
            ax.legend(fontsize=8)
        fig.tight_layout()
        fig.savefig(os.path.join(FIGURES, "compaction_by_criterion.png"), dpi=110)
        out += ["![Compaction curves under the three criteria](dynamics/compaction_by_criterion.png)", ""]
    open(DOC, "w").write("\n".join(out))
    sys.stderr.write(f"dynamics: {DOC}\n")


if __name__ == "__main__":
    main()
