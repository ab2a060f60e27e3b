#!/usr/bin/python3
"""Figures 1-6 and Table I of Ludewig & Vandewalle (2012) from interlock run files, and the
vertical profile of the solid fraction (eta_profile.png) where the runs observed it.

    /usr/bin/python3 validation/figures.py RUN.h5 [RUN.h5 ...] --out DIR [--interlock BIN]

Any run file works (a tapping run of any size, a run in progress); figures that need what a run
lacks (several shapes, forces) are drawn with what there is.

Run files are grouped by (engine, sphericity); several seeds of one group are averaged (mean and
standard error). The eq. (4) fit is `interlock analyze --json` (the C++ Levenberg-Marquardt fit),
so the figures and the command line report the same numbers. Paper values are drawn as black
stars where the paper gives them (Table I: eta0, eta500, Z500, C500).
"""
import argparse
import collections
import json
import os
import subprocess

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from snapshot_contacts import child_contacts, children  # noqa: E402

import runfile  # noqa: E402
from runfile import BIN, ROOT, TABLE_I as PAPER, mean_se  # noqa: E402,F401  (re-exported for reproduction.py)


def load(path):
    run = runfile.open_run(path)
    run["analysis"] = runfile.analyze(path)
    run["forces"] = runfile.force_histograms(run)
    return run


def figure1(run, path):
    """Draw one grain, its neighbours and their contact points from the run's last snapshot."""
    from mpl_toolkits.mplot3d import Axes3D  # noqa: F401  (registers the 3d projection)
    snaps = run["file"]["snapshots"]
    snap = snaps[sorted(snaps)[-1]]
    x, r, g = children(snap)
    centres = snap["position"][:]
    # Contacts between children of different grains: overlapping spheres.
    contacts = collections.defaultdict(list)  # (i, j) -> contact points
    for a, b, point, _ in child_contacts(snap):
        contacts[(min(a, b), max(a, b))].append(point)
    per_grain = collections.Counter()
    for (i, j), pts in contacts.items():
        per_grain[i] += len(pts)
        per_grain[j] += len(pts)
    # Interior grains only (away from the wall and the free surface), most contacts first.
    rho = np.hypot(centres[:, 0], centres[:, 1])
    interior = [i for i in per_grain if rho[i] < 0.6 * rho.max() and centres[i, 2] < np.median(centres[:, 2])]
    if not interior:
        return
    centre = max(interior, key=lambda i: (per_grain[i], -i))
    neighbours = sorted({j for key in contacts for j in key if centre in key and j != centre})
    fig = plt.figure(figsize=(11, 5.5))
    ax = fig.add_subplot(121, projection="3d")
    u, v = np.mgrid[0:2 * np.pi:14j, 0:np.pi:8j]
    unit = np.array([np.cos(u) * np.sin(v), np.sin(u) * np.sin(v), np.cos(v)])
    shades = plt.cm.tab10(np.array([0, 1, 2, 4, 5, 6, 7, 8, 9, 0]) / 9.0)  # no red: red is the centre
    for k, grain in enumerate([centre] + neighbours):
        colour = (0.85, 0.2, 0.15, 0.9) if grain == centre else tuple(shades[k % 10][:3]) + (0.12,)
        for c in np.nonzero(g == grain)[0]:
            s = x[c][:, None, None] + r[c] * unit
            ax.plot_surface(*(s - centres[centre][:, None, None]) * 100, color=colour, linewidth=0, shade=True)
    multiple = 0
    for j in neighbours:
        pts = np.array(contacts[(min(centre, j), max(centre, j))]) - centres[centre]
        multiple += len(pts) > 1
        ax.scatter(*(pts.T * 100), color="k", edgecolor="w", s=70 if len(pts) > 1 else 30, marker="o",
                   depthshade=False, zorder=10)
    total = sum(len(contacts[(min(centre, j), max(centre, j))]) for j in neighbours)
    ax.set_box_aspect((1, 1, 1))
    for setter in (ax.set_xlabel, ax.set_ylabel, ax.set_zlabel):
        setter("cm")
    fig.suptitle(f"Fig. 1 (like): φ = {run['phi']}, {run['engine']}, grain {centre}: "
                 f"Z = {len(neighbours)} neighbours, C = {total} contacts (dots; large: a neighbour touched twice or more)",
                 fontsize=10)
    bars = fig.add_subplot(122)
    counts = [len(contacts[(min(centre, j), max(centre, j))]) for j in neighbours]
    bars.bar(range(len(neighbours)), counts, color=[shades[(k + 1) % 10] for k in range(len(neighbours))])
    bars.set_xticks(range(len(neighbours)), [str(j) for j in neighbours])
    bars.set_xlabel("neighbour grain")
    bars.set_ylabel("contacts with the red grain")
    bars.set_title(f"{multiple} of {len(neighbours)} neighbours touch it more than once", fontsize=9)
    fig.tight_layout(rect=(0, 0, 1, 0.95))
    fig.savefig(path, dpi=110)
    plt.close(fig)


def against_phi(ax, phis, groups, engine, values, **style):
    """Mean ± standard error over seeds of values(group) for each φ of one engine, as an errorbar
    plot (one seed: no bar). values returns None where a group lacks the observable."""
    xs, ys, es = [], [], []
    for phi in phis:
        group = groups.get((engine, phi))
        v = values(group) if group else None
        if v is None:
            continue
        m, e = mean_se(v)
        xs.append(phi), ys.append(m), es.append(e)
    if xs:
        ax.errorbar(xs, ys, yerr=np.nan_to_num(np.asarray(es, dtype=float)), **style)


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("runs", nargs="+")
    p.add_argument("--out", default=os.path.join(ROOT, "docs", "figures"))
    p.add_argument("--interlock", help="the interlock binary (default: $INTERLOCK, this checkout's build, the PATH)")
    args = p.parse_args()
    if args.interlock:
        global BIN
        BIN = args.interlock
    os.makedirs(args.out, exist_ok=True)
    runs = [load(r) for r in args.runs]
    groups = collections.defaultdict(list)
    for r in runs:
        groups[(r["engine"], r["phi"])].append(r)
    engines = sorted({e for e, _ in groups})
    phis = sorted({phi for _, phi in groups}, reverse=True)
    colors = dict(zip(phis, plt.cm.viridis(np.linspace(0, 0.85, max(len(phis), 1)))))
    styles = {"dem": "-", "bullet": "--"}

    def curve(group, name):
        length = min(len(r["taps"][name]) for r in group if name in r["taps"])
        stack = np.array([r["taps"][name][:length] for r in group])
        return np.arange(length), stack.mean(axis=0)

    # Fig. 2: compaction curves with the fit, and eta against phi.
    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4.2))
    for (engine, phi), group in sorted(groups.items()):
        if "eta" not in group[0]["taps"]:
            continue
        t, eta = curve(group, "eta")
        seeds = f" ({len(group)} seeds)" if len(group) > 1 else ""
        a.semilogx(t[1:], eta[1:], styles.get(engine, "-"), color=colors[phi], label=f"{engine}, φ = {phi}{seeds}")
        # Eq. (4) as fitted per seed, averaged over the seeds whose fit converged (as the curve is).
        fits = [r["analysis"] for r in group if r["analysis"]["fit_converged"]]
        if fits:
            tt = np.logspace(0, np.log10(max(t[-1], 2)), 100)
            law = [f["eta_infinity"] - (f["eta_infinity"] - f["eta0"]) / (1 + np.log(1 + tt / f["tau"])) for f in fits]
            a.semilogx(tt, np.mean(law, axis=0), ":", color=colors[phi], lw=1)
    a.set_xlabel("tap t")
    a.set_ylabel("η")
    a.set_title("Fig. 2 (left): compaction (mean over seeds), dotted: eq. (4) fits")
    a.legend(fontsize=7)
    for engine in engines:
        for key, marker, label in [("eta0", "o", "η0"), ("eta_last", "s", "η last"), ("eta_infinity", "^", "η∞ (fit)")]:
            against_phi(b, phis, groups, engine,
                        lambda g: [r["analysis"][key] if r["analysis"][key] is not None else np.nan for r in g],
                        marker=marker, linestyle=styles.get(engine, "-"), label=f"{engine}: {label}")
    b.plot(list(PAPER), [v["eta0"] for v in PAPER.values()], "k*", label="paper η0")
    b.plot(list(PAPER), [v["eta500"] for v in PAPER.values()], "kX", label="paper η500")
    b.set_xlabel("sphericity φ")
    b.set_ylabel("η")
    b.set_title("Fig. 2 (right)")
    b.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(os.path.join(args.out, "fig2_compaction.png"), dpi=110)

    # Fig. 3: Z(t), C(t).
    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4.2))
    for (engine, phi), group in sorted(groups.items()):
        for ax, name in [(a, "Z"), (b, "C")]:
            if name in group[0]["taps"]:
                t, v = curve(group, name)
                ax.semilogx(t[1:], v[1:], styles.get(engine, "-"), color=colors[phi], label=f"{engine}, φ = {phi}")
    a.set_ylabel("Z"), b.set_ylabel("C")
    for ax in (a, b):
        ax.set_xlabel("tap t")
    a.set_title("Fig. 3: neighbours Z")
    b.set_title("Fig. 3: contacts C")
    a.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(os.path.join(args.out, "fig3_coordination.png"), dpi=110)

    # Figs. 4, 5, 6 (bottom): Z, C and C/lambda after the fill and after the last tap, against phi;
    # mu_r (no value after the fill) as Table I gives it: the mean over the last 50 taps (all of a
    # shorter run's taps).
    def last50(values):
        return float(np.mean(values[max(1, len(values) - 50):]))

    fig, axes = plt.subplots(1, 3, figsize=(14, 4.2))
    shown = {"Z": "Z", "C": "C", "mu_r": "μr", "C_over_lambda": "C/λ"}
    for engine in engines:
        for index, marker in [(0, "o"), (-1, "s")]:
            label = "after the fill" if index == 0 else "last tap"
            for ax, name in [(axes[0], "Z"), (axes[0], "C"), (axes[1], "mu_r"), (axes[2], "C_over_lambda")]:
                if name == "mu_r" and index == 0:
                    continue
                value = (lambda r: last50(r["taps"][name])) if name == "mu_r" else (lambda r: r["taps"][name][index])
                tag = "mean of the last 50 taps" if name == "mu_r" else label
                against_phi(ax, phis, groups, engine,
                            lambda g: [value(r) for r in g] if name in g[0]["taps"] else None,
                            marker=marker, linestyle=styles.get(engine, "-"), label=f"{engine} {shown[name]}, {tag}")
    axes[0].plot(list(PAPER), [v["Z500"] for v in PAPER.values()], "k*", label="paper Z500")
    axes[0].plot(list(PAPER), [v["C500"] for v in PAPER.values()], "kX", label="paper C500")
    for ax, title in zip(axes, ["Fig. 4: Z and C", "Fig. 5: rotational mobility μr (rad)", "Fig. 6 (bottom): C/λ (mg)"]):
        ax.set_xlabel("sphericity φ")
        ax.set_title(title)
        ax.legend(fontsize=6)
    fig.tight_layout()
    fig.savefig(os.path.join(args.out, "fig4-6_against_phi.png"), dpi=110)

    # Fig. 6 (top): force PDFs after the fill.
    fig, ax = plt.subplots(figsize=(6, 4.2))
    for (engine, phi), group in sorted(groups.items()):
        r = group[0]
        if 0 in r["forces"]:
            edges, density = r["forces"][0]
            centres = 0.5 * (edges[1:] + edges[:-1])
            ax.semilogy(centres[density > 0], density[density > 0], styles.get(engine, "-"), color=colors[phi],
                        label=f"{engine}, φ = {phi}")
    ax.set_xlabel("normal force / mg")
    ax.set_ylabel("PDF")
    ax.set_title("Fig. 6 (top): contact-force PDF after the fill")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(os.path.join(args.out, "fig6_force_pdf.png"), dpi=110)

    # The solid fraction's vertical profile (the eta_profile observable: slices one D thick, floor
    # to surface) after the fill and after the last tap, for each group's first run that has it.
    profiled = [(key, group[0]) for key, group in sorted(groups.items())
                if "profiles" in group[0]["file"] and "eta_profile" in group[0]["file"]["profiles"]]
    if profiled:
        fig, ax = plt.subplots(figsize=(6, 4.2))
        for (engine, phi), r in profiled:
            rows = r["file"]["profiles"]["eta_profile"][:]
            for index, style in ((0, ":"), (len(rows) - 1, styles.get(engine, "-"))):
                row = rows[index][~np.isnan(rows[index])]  # the NaN padding beyond the surface
                if row.size:
                    ax.plot(row, np.arange(row.size) + 0.5, style, color=colors[phi],
                            label=f"{engine}, φ = {phi}, " + ("after the fill" if index == 0 else f"tap {index}"))
        ax.set_xlabel("solid fraction of the slice")
        ax.set_ylabel("height above the floor (D), slice centres")
        ax.set_title("Vertical profile of the solid fraction (eta_profile)")
        ax.legend(fontsize=7)
        fig.tight_layout()
        fig.savefig(os.path.join(args.out, "eta_profile.png"), dpi=110)

    # Fig. 1-like picture: the most interlocked shape's grain with the most contacts, its neighbours
    # and every contact point (a neighbour touched more than once is the interlocking).
    lowest = min(phis)
    candidates = [r for r in runs if r["phi"] == lowest and "snapshots" in r["file"]]
    if candidates:
        figure1(sorted(candidates, key=lambda r: (r["engine"] != "dem", r["path"]))[0],
                os.path.join(args.out, "fig1_interlocking.png"))

    # Table I.
    lines = ["| φ | Fmin | Fmax | engine | η0 | η last | Z last | C last | seeds | taps |", "| --- " * 10 + "|"]
    for phi in phis:
        shape = json.loads(subprocess.run([BIN, "shape", "--sphericity", str(phi), "--json"], check=True,
                                          capture_output=True, text=True).stdout)
        paper = PAPER.get(phi)
        if paper:
            lines.append(f"| {phi} | {paper['Fmin']} | {paper['Fmax']} | paper | {paper['eta0']} | {paper['eta500']} "
                         f"| {paper['Z500']} | {paper['C500']} | | 500 |")
        for engine in engines:
            group = groups.get((engine, phi))
            if not group:
                continue
            cells = []
            for name, index in [("eta", 0), ("eta", -1), ("Z", -1), ("C", -1)]:
                m, e = mean_se([r["taps"][name][index] for r in group if name in r["taps"]])
                cells.append(f"{m:.3f} ± {e:.3f}" if np.isfinite(e) else f"{m:.3f}")
            taps = len(group[0]["taps"]["time"]) - 1
            lines.append(f"| {phi} | {shape['feret_min']:.3f} | {shape['feret_max']:.3f} | {engine} | " +
                         " | ".join(cells) + f" | {len(group)} | {taps} |")
    open(os.path.join(args.out, "table1.md"), "w").write("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
