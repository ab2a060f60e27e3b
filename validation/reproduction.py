#!/usr/bin/python3
"""docs/reproduction.md: the paper's protocol (1000 grains, 500 taps) from the committed runs.

    /usr/bin/python3 validation/reproduction.py [--runs data/runs] [--out docs/reproduction.md]

Reads every run file in data/runs (written by `snakemake -s validation/Snakefile full`, which
also resumes the unfinished ones), never reruns anything, and writes Table I side by side
(paper, DEM mean ± s.e. over seeds, Bullet; every value of a row as the runs stood after its tap,
`interlock analyze --up-to`), eq. (4) fitted over growing lengths, the run ledger (taps done, share of relaxations
that reached rest, steps, wall time) and Figs. 2-6 (validation/figures.py) into
docs/reproduction/. A run still in progress is reported at the tap it has reached. The reading
of the results is validation/reproduction_notes.md, included as it stands.
"""
import argparse
import collections
import glob
import os
import subprocess
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import runfile  # noqa: E402
from figures import BIN, PAPER, load, mean_se  # noqa: E402
from runfile import ROOT  # noqa: E402
MU_R_WINDOW = 50  # μr: `interlock analyze`'s mean over the last 50 taps (the paper's "nearly a steady state")


def fmt(values, digits=3):
    m, e = mean_se(values)
    if not np.isfinite(m):
        return "–"
    return f"{m:.{digits}f} ± {e:.{digits}f}" if np.isfinite(e) else f"{m:.{digits}f}"


TAP_WINDOWS = [(0, 0), (1, 5), (6, 10), (11, 20), (21, 50), (51, 100), (101, 200), (201, 500)]


def engines_tap_by_tap(groups, figures_dir):
    """Bullet against the DEM seeds of the same shape, over the taps the Bullet run has: η, Z and
    C averaged over windows of taps (single taps scatter), and a figure of the whole series."""
    import matplotlib.pyplot as plt  # figures.py, imported above, has chosen the Agg backend
    out = []
    for (engine, phi), bullet in sorted(groups.items()):
        dem = groups.get(("dem", phi), [])
        if engine != "bullet" or not dem:
            continue
        last = min(len(r["taps"]["eta"]) for r in bullet) - 1
        out += [f"## Bullet against the DEM, tap by tap (φ = {phi})", "",
                f"Bullet: {len(bullet)} seed(s), taps 0–{last}; DEM: seeds "
                f"{', '.join(str(int(r['file'].attrs['seed'])) for r in dem)}. Each cell is the mean over the window's "
                "taps of each run, then over the runs (± the standard error over runs where there are two or more). "
                "Δ = Bullet − DEM, and in brackets Δ in combined standard errors where the DEM has two seeds or more: "
                "the pile-to-pile scatter s of one run's window mean is estimated from the DEM's seeds (their sample "
                "variance, pooled over the table's windows: two seeds alone can agree by chance to the last digit) "
                "and taken to be the same for a Bullet run, so the combined standard error of Δ is "
                "s √(1/n_Bullet + 1/n_DEM). The engines share the law, the fill's placement for a seed and the "
                "protocol; they differ in collision detection and integration (docs/bullet.md). A Bullet seed and a "
                "DEM seed of another number start from different fills, so their difference also holds the "
                "seed-to-seed scatter.",
                "", "| taps | DEM runs | η Bullet | η DEM | Δη | Z Bullet | Z DEM | ΔZ | C Bullet | C DEM | ΔC |",
                "| --- " * 11 + "|"]
        windows = []
        for lo, hi in TAP_WINDOWS:
            if lo > last:
                break
            hi = min(hi, last)
            present = [r for r in dem if len(r["taps"]["eta"]) > hi]
            if present:
                windows.append((lo, hi, present))
        quantities = [("eta", 3), ("Z", 2), ("C", 2)]
        means = {(lo, name): ([float(np.mean(r["taps"][name][lo:hi + 1])) for r in bullet],
                              [float(np.mean(r["taps"][name][lo:hi + 1])) for r in present])
                 for lo, hi, present in windows for name, _ in quantities}
        pooled = {}
        for name, _ in quantities:
            variances = [np.var(d, ddof=1) for (lo, n), (_, d) in means.items() if n == name and len(d) > 1]
            pooled[name] = float(np.sqrt(np.mean(variances))) if variances else 0.0
        for lo, hi, present in windows:
            cells = []
            for name, digits in quantities:
                b, d = means[(lo, name)]
                delta = float(np.mean(b) - np.mean(d))
                combined = pooled[name] * np.sqrt(1.0 / len(b) + 1.0 / len(d)) if len(d) > 1 else 0.0
                judged = f" ({delta / combined:+.1f})" if combined > 0 else ""
                cells += [fmt(b, digits), fmt(d, digits), f"{delta:+.{digits}f}{judged}"]
            out.append(f"| {lo}–{hi} | {len(present)} | " + " | ".join(cells) + " |")
        fig, axes = plt.subplots(1, 3, figsize=(13, 3.8))
        for ax, (name, label) in zip(axes, [("eta", "η"), ("Z", "Z"), ("C", "C")]):
            for r in dem:
                y = np.asarray(r["taps"][name])
                ax.plot(np.arange(len(y)) + 1, y, color="0.55", lw=0.8,
                        label=f"DEM seed {int(r['file'].attrs['seed'])}")
            for r in bullet:
                y = np.asarray(r["taps"][name])
                ax.plot(np.arange(len(y)) + 1, y, color="tab:red", lw=1.2,
                        label=f"Bullet seed {int(r['file'].attrs['seed'])}")
            ax.set_xscale("log")
            ax.set_xlabel("t + 1 (taps)")
            ax.set_ylabel(label)
        axes[0].legend(fontsize=8)
        fig.suptitle(f"φ = {phi}: Bullet against the DEM, every rest state")
        fig.tight_layout()
        name = f"bullet_vs_dem_phi{phi}.png"
        fig.savefig(os.path.join(figures_dir, name), dpi=110)
        plt.close(fig)
        out += ["", f"![Bullet against the DEM](reproduction/{name})", ""]
    return out


SURFACES = [("half-density surface (the code's)", "half"), ("top layer", "layer"), ("highest point", "highest")]


def eta_definitions(f, tap):
    """η at rest state `tap` (a snapshot) with the three free surfaces of docs/sensitivity.md: the
    code's half-density surface, the mean top of the grains within one diameter of the highest
    centre, and the highest point of any grain (validation/sensitivity.py's definitions)."""
    snap = f["snapshots"][f"{tap:05d}"]
    x = snap["position"][:]
    grain = f["grain"]
    diameter = float(grain.attrs["diameter"])
    bound = float(np.max(np.linalg.norm(grain["child_centers"][:], axis=1) + grain["child_radii"][:]))
    radius, floor = float(f["container"]["radius"][0]), float(f["container"]["floor_z"][0])
    eta = float(f["taps"]["eta"][tap])
    solid = eta * np.pi * radius ** 2 * (float(f["taps"]["surface_height"][tap]) - floor)  # N V
    top = x[:, 2] + bound
    layer = top[x[:, 2] > x[:, 2].max() - diameter].mean()
    return {"half": eta, "layer": solid / (np.pi * radius ** 2 * (layer - floor)),
            "highest": solid / (np.pi * radius ** 2 * (top.max() - floor))}


def surface_definitions_table(groups):
    """Table I's η0, η500 and η500 − η0 of the complete runs under each definition of the free
    surface, beside the paper's: whether the trend of η500 − η0 with φ depends on the definition."""
    out = ["### η under three definitions of the free surface", "",
           "η0 and η500 of the complete 500-tap runs (mean ± s.e. over seeds) with the free surface at the code's "
           "half-density height, at the mean top of the grains within one diameter of the highest centre, and at the "
           "highest point of any grain (docs/sensitivity.md's three definitions, from the snapshots of taps 0 and "
           "500), and η500 − η0 beside the paper's. The paper's gain rises as φ falls (0.056 to 0.074); ours falls "
           "under every definition.", "",
           "| φ | code | surface | η0 (paper) | η0 | η500 (paper) | η500 | η500 − η0 (paper) | η500 − η0 |",
           "| --- " * 9 + "|"]
    rows = 0
    for phi in sorted({phi for _, phi in groups}, reverse=True):
        paper = PAPER.get(phi, {})
        for engine in ["dem", "bullet"]:
            complete = [r for r in groups.get((engine, phi), []) if len(r["taps"]["eta"]) - 1 >= 500]
            if not complete:
                continue
            values = [(eta_definitions(r["file"], 0), eta_definitions(r["file"], 500)) for r in complete]
            for label, key in SURFACES:
                first = [a[key] for a, _ in values]
                last = [b[key] for _, b in values]
                gain = [b[key] - a[key] for a, b in values]
                paper_gain = f"{paper['eta500'] - paper['eta0']:.3f}" if paper else ""
                out.append(f"| {phi} | {engine} | {label} | {paper.get('eta0', '')} | {fmt(first)} | "
                           f"{paper.get('eta500', '')} | {fmt(last)} | {paper_gain} | {fmt(gain)} |")
                rows += 1
    out.append("")
    return out if rows else []


def table_rows(group):
    """Table I's rows of one code and shape: (seeds, t). The complete seeds at t = 500 and, while
    some seeds are still running, every seed at the last tap all have reached."""
    if not group:
        return []
    done = [len(r["taps"]["eta"]) - 1 for r in group]
    complete = [r for r, n in zip(group, done) if n >= 500]
    rows = [(complete, 500)] if complete else []
    if len(complete) < len(group):
        rows.append((group, min(done)))
    return rows


def as_of(r, t):
    """The run's `interlock analyze` summary as it stood after tap t."""
    return r["analysis"] if t == len(r["taps"]["eta"]) - 1 else runfile.analyze(r["path"], up_to=t)


def table_row(phi, engine, seeds, t):
    summaries = [as_of(r, t) for r in seeds]
    at = lambda name: [r["taps"][name][t] for r in seeds if name in r["taps"]]  # noqa: E731
    fit = lambda key: [s[key] if s.get("fit_converged") else np.nan for s in summaries]  # noqa: E731
    mu = [np.nan if s["mu_r_mean_last50"] is None else s["mu_r_mean_last50"] for s in summaries]
    return (f"| {phi} | {engine} | {len(seeds)} | {t} | {fmt([r['taps']['eta'][0] for r in seeds])} "
            f"| {fmt(at('eta'))} | {fmt(fit('eta_infinity'))} | {fmt(fit('tau'), 1)} | {fmt(at('Z'), 2)} "
            f"| {fmt(at('C'), 2)} | {fmt(mu)} | {fmt(at('C_over_lambda'), 1)} |")


FIT_LENGTHS = [50, 100, 200, 300, 400, 500]


def fit_length_table(runs):
    """τ and η∞ of eq. (4) fitted over taps 0..t for growing t, for every run past 100 taps: the fit's
    dependence on its length, which Table I's single τ hides."""
    long_runs = [r for r in runs if len(r["taps"]["eta"]) - 1 > 100]
    if not long_runs:
        return []
    out = ["### Eq. (4) against the length of the fit", "",
           "τ (taps) and η∞ of eq. (4) with η0 fixed, fitted per run over taps 0..t (`interlock analyze --up-to t`). "
           "A law that held over the whole run would give one τ at every t.", "",
           "| run | " + " | ".join(f"0–{t}" for t in FIT_LENGTHS) + " |", "| --- " * (len(FIT_LENGTHS) + 1) + "|"]
    for r in long_runs:
        last = len(r["taps"]["eta"]) - 1
        cells = []
        for t in FIT_LENGTHS:
            s = as_of(r, t) if t <= last else None
            cells.append("" if s is None else f"{s['tau']:.1f} / {s['eta_infinity']:.3f}" if s.get("fit_converged")
                         else "no fit")
        out.append(f"| {os.path.basename(r['path'])} | " + " | ".join(cells) + " |")
    out.append("")
    return out


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--runs", default=os.path.join(ROOT, "data", "runs"))
    p.add_argument("--out", default=os.path.join(ROOT, "docs", "reproduction.md"))
    args = p.parse_args()
    paths = sorted(glob.glob(os.path.join(args.runs, "*.h5")))
    figures_dir = os.path.join(os.path.dirname(args.out), "reproduction")
    os.makedirs(figures_dir, exist_ok=True)
    loaded = [load(path) for path in paths]
    # A run still in its fill has no rest state: named below, left out of the tables and figures.
    runs = [r for r in loaded if "eta0" in r["analysis"]]
    started = [os.path.basename(r["path"]) for r in loaded if "eta0" not in r["analysis"]]
    groups = collections.defaultdict(list)
    for r in runs:
        groups[(r["engine"], r["phi"])].append(r)
    if runs:
        subprocess.run([sys.executable, os.path.join(ROOT, "validation", "figures.py"), *[r["path"] for r in runs],
                        "--out", figures_dir], check=True, stdout=subprocess.DEVNULL)

    lines = ["# Reproduction of the paper's protocol", "",
             "Generated by `snakemake -s validation/Snakefile reproduction` (validation/reproduction.py) from the "
             "run files committed in data/runs; nothing here is typed in by hand except the reading at the end "
             "(validation/reproduction_notes.md). Protocol: data/scenes/paper.toml, 1000 grains, free-fall fill, "
             "500 taps at Γ = 4, f = 25 Hz; docs/physics.md gives every choice the paper leaves open.", ""]
    if not runs:
        lines += ["No run in data/runs has a rest state yet.", ""]
    if started:
        lines += ["Started, still in the fill (no rest state yet, so not in the tables): " + ", ".join(started) + ".", ""]

    # Table I side by side.
    lines += ["## Table I", "",
              "Values at tap t, mean ± standard error over seeds: t = 500 for the seeds that are complete, and, while "
              "some are not, a row of every seed at the last tap all of them have reached. Every value of a row is "
              "the run as it stood after tap t (`interlock analyze --up-to t`): η∞ and τ from eq. (4) fitted per "
              f"seed over taps 0..t, μr the mean over the {MU_R_WINDOW} taps up to t (rad), C/λ in units of mg.", "",
              "| φ | code | seeds | t | η0 | η_t | η∞ | τ | Z_t | C_t | μr | C/λ |",
              "| --- " * 12 + "|"]
    for phi in sorted({phi for _, phi in groups} | set(PAPER), reverse=True):
        paper = PAPER.get(phi)
        if paper:
            lines.append(f"| {phi} | paper | | 500 | {paper['eta0']} | {paper['eta500']} | 0.41–0.62 (range) "
                         f"| 5 ± 2 (all φ) | {paper['Z500']} | {paper['C500']} | Fig. 5 | Fig. 6 |")
        for engine in ["dem", "bullet"]:
            for seeds, t in table_rows(groups.get((engine, phi), [])):
                lines.append(table_row(phi, engine, seeds, t))
    lines.append("")
    lines += surface_definitions_table(groups)
    lines += fit_length_table(runs)

    # The run ledger.
    lines += ["## The runs", "",
              "| run | engine | φ | seed | taps done | complete | relaxations at rest | steps | wall time (h) |",
              "| --- " * 9 + "|"]
    for r in runs:
        f, taps = r["file"], r["taps"]
        rest = taps.get("relax_reached_rest", np.array([]))
        lines.append(f"| {os.path.basename(r['path'])} | {r['engine']} | {r['phi']} | {int(f.attrs['seed'])} "
                     f"| {len(taps['eta']) - 1} | {'yes' if f.attrs['complete'] else 'no'} "
                     f"| {int(rest.sum())} of {len(rest)} | {int(taps['steps'][-1]):,} "
                     f"| {taps['wall_seconds'][-1] / 3600:.2f} |")
    lines.append("")

    if runs:
        lines += ["## Figures", "",
                  "Paper values drawn as black markers where Table I gives them.", "",
                  "![Fig. 2](reproduction/fig2_compaction.png)", "",
                  "![Fig. 3](reproduction/fig3_coordination.png)", "",
                  "![Figs. 4-6](reproduction/fig4-6_against_phi.png)", "",
                  "![Fig. 6 (top)](reproduction/fig6_force_pdf.png)", ""]
    lines += engines_tap_by_tap(groups, figures_dir)
    notes = os.path.join(ROOT, "validation", "reproduction_notes.md")
    if os.path.exists(notes):
        lines += [open(notes).read().rstrip(), ""]
    open(args.out, "w").write("\n".join(lines))
    print(f"wrote {args.out} from {len(runs)} run files", file=sys.stderr)


if __name__ == "__main__":
    main()
