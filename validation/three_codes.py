#!/usr/bin/env python3
"""Sections 4 and 5 of docs/validation.md: the two engines beside a third code, on the same scenes
from the same start. Section 4: DEM, Bullet and YADE with the law YADE can share (no tangential
force); section 5: DEM, Bullet and LAMMPS with the paper's law, eq. (3) included.

    /usr/bin/python3 validation/three_codes.py            # rewrite both sections in docs/validation.md
    /usr/bin/python3 validation/three_codes.py --self-test  # the judging on made-up summaries (a test)

It reads the committed run summaries in data/validation/three-codes and data/validation/lammps-codes
(written by the Snakemake targets three_codes and lammps_codes: `snakemake -s validation/Snakefile
--cores 2 three_codes`), so it takes seconds and never runs a simulation. validation/report.py
includes the same sections when it regenerates the whole page. The hand-written readings are
validation/three_codes_notes.md and validation/lammps_codes_notes.md.
"""
import glob
import json
import math
import os
import sys
import tomllib

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import runfile  # noqa: E402
from runfile import ROOT, SHAPES, mean_se  # noqa: E402

NAMES = {"dem": "DEM", "bullet": "Bullet", "yade": "YADE", "lammps": "LAMMPS"}


class Comparison:
    """The engines beside one third code: its summaries, its codes and the tables' three pairs."""

    def __init__(self, data, third, begin, end, notes):
        self.data = os.path.join(ROOT, "data", "validation", data)
        self.codes = ["dem", "bullet", third]
        self.pairs = [(third, "dem"), (third, "bullet"), ("dem", "bullet")]
        self.begin, self.end, self.notes = begin, end, os.path.join(ROOT, "validation", notes)
        self.initials = "/".join(NAMES[c][0] for c in self.codes)


YADE = Comparison("three-codes", "yade", "<!-- three codes: begin -->", "<!-- three codes: end -->",
                  "three_codes_notes.md")
LAMMPS = Comparison("lammps-codes", "lammps", "<!-- paper's law in three codes: begin -->",
                    "<!-- paper's law in three codes: end -->", "lammps_codes_notes.md")
THRESHOLD = 3.0  # combined standard errors, as interlock compare
SEEDS = [1, 2, 3]  # the comparison's seeds (THREE in validation/Snakefile); more go to the table by rest only


def load(cmp):
    runs = []
    for path in sorted(glob.glob(os.path.join(cmp.data, "*.json"))):
        r = json.load(open(path))
        r["kind"] = os.path.basename(path).split("-")[0]
        runs.append(r)
    return runs


def value(run, key, index):
    """One run's value of `key` at tap `index`, or its mean over the taps of a slice."""
    series = run["taps"].get(key)
    if series is None:
        return math.nan
    taken = [x for x in (series[index] if isinstance(index, slice) else [series[index]]) if x is not None]
    return sum(taken) / len(taken) if taken else math.nan


def stat(runs, key, index):
    return mean_se([value(r, key, index) for r in runs])


def cell(m, e, digits):
    if not math.isfinite(m):
        return "–"
    if not math.isfinite(e):
        return f"{m:.{digits}f}"
    # an error that rounds to zero at the table's digits is printed as a bound, not as 0
    err = f"{e:.{digits}f}" if e >= 0.5 * 10 ** -digits else f"< {10 ** -digits:.{digits}f}"
    return f"{m:.{digits}f} ± {err}"


def z(a, b):
    """|difference| in combined standard errors, and whether it is beyond the threshold."""
    (ma, ea), (mb, eb) = a, b
    if not (math.isfinite(ma) and math.isfinite(mb)):
        return "–", False
    if not (math.isfinite(ea) and math.isfinite(eb)):
        return "–", False  # a single seed has no standard error to judge by
    err = math.hypot(ea, eb)
    if err == 0.0:
        return ("0.0", False) if ma == mb else ("∞", True)
    v = abs(ma - mb) / err
    return f"{v:.1f}" + (" ⚠" if v > THRESHOLD else ""), v > THRESHOLD


def pooled(groups, a, b):
    """|mean_a - mean_b| in standard errors of the pile-to-pile scatter pooled over every code with
    two values or more (s_p^2 = sum (n-1) s^2 / sum (n-1)), and that sum's degrees of freedom.
    If the codes agree the scatter is the same physics in each (a random pile), and two or three
    seeds per code estimate it poorly: two that happen to agree give a standard error near zero."""
    vals = {c: [x for x in v if math.isfinite(x)] for c, v in groups.items()}
    ss = sum(sum((x - sum(v) / len(v)) ** 2 for x in v) for v in vals.values() if len(v) > 1)
    dof = sum(len(v) - 1 for v in vals.values() if len(v) > 1)
    na, nb = len(vals[a]), len(vals[b])
    if dof == 0 or ss == 0.0 or na == 0 or nb == 0:
        return math.nan, dof
    diff = abs(sum(vals[a]) / na - sum(vals[b]) / nb)
    return diff / (math.sqrt(ss / dof) * math.sqrt(1 / na + 1 / nb)), dof


def of_shape(runs, kind, phi):
    """The complete runs of one kind and shape, every code and seed."""
    return [r for r in runs if r["kind"] == kind and abs(r["phi"] - float(phi)) < 1e-6 and r["complete"]]


def table(cmp, runs, kind, shapes, columns, explain=True):
    """One row per shape, observable and rest state: mean ± s.e. over seeds per code, and the
    three pairwise |diff|/err."""
    lines = ["| φ | observable | " + " | ".join(NAMES[c] for c in cmp.codes) + " | "
             + " | ".join(f"{NAMES[a]}−{NAMES[b]}" for a, b in cmp.pairs) + f" | seeds ({cmp.initials}) |",
             "| --- " * 9 + "|"]
    beyond, judged, unjudged, repooled = [], 0, 0, []
    for phi in shapes:
        group = {c: [r for r in of_shape(runs, kind, phi) if r["code"] == c and r["seed"] in SEEDS] for c in cmp.codes}
        if not any(group.values()):
            lines.append(f"| {phi} | not run yet | | | | | | | 0/0/0 |")
            continue
        for key, index, label, digits in columns:
            values = {c: [value(r, key, index) for r in group[c]] for c in cmp.codes}
            s = {c: mean_se(values[c]) for c in cmp.codes}
            pairs = [z(s[a], s[b]) for a, b in cmp.pairs]
            for (text, bad), (a, b) in zip(pairs, cmp.pairs):
                who = f"{NAMES[a]}−{NAMES[b]}"
                if bad:
                    beyond.append(f"φ = {phi} {label} ({who})")
                    v, dof = pooled(values, a, b)
                    repooled.append(f"| {phi} | {label} | {who} | {text.split()[0]} | {v:.1f}"
                                    + (" ⚠" if v > THRESHOLD else "") + f" | {dof} |")
                judged += text != "–"
                unjudged += text == "–"
            lines.append(f"| {phi} | {label} | " + " | ".join(cell(*s[c], digits) for c in cmp.codes) + " | "
                         + " | ".join(p[0] for p in pairs) + " | " + "/".join(str(len(group[c])) for c in cmp.codes) + " |")
    if repooled:
        lines += ["", (f"The pairs beyond {THRESHOLD:g}, judged again with the pile-to-pile scatter pooled over "
                       "the three codes' seeds of that shape (the scatter is the same physics in every code if they "
                       "agree; two seeds that happen to agree give a standard error near zero). The verdict above "
                       "stays the comparison's; this says how much of it is the error estimate:") if explain else
                  f"The pairs beyond {THRESHOLD:g}, judged again with the scatter pooled over the codes, as for the fills:", "",
                  "| φ | observable | pair | combined s.e. | pooled s.e. | degrees of freedom |",
                  "| --- " * 6 + "|"] + repooled
    return lines, (beyond, judged, unjudged)


# A fill's two states at max_time: it met the rest criterion before it, or it was read then.
REST_STATES = [(True, "met the criterion"), (False, "read at max_time")]


def met_rest(run):
    return bool(run["taps"]["relax_reached_rest"][0])


def rest_split(cmp, runs):
    """The fills' C0 and Z0 grouped by whether the pile met the rest criterion before max_time,
    every code and seed pooled: how much of the seed spread is the moment the pile was read."""
    lines = [f"| φ | met the criterion: runs ({cmp.initials}) | Z0 | C0 | read at max_time: runs ({cmp.initials}) | Z0 | C0 |",
             "| --- " * 7 + "|"]
    for phi in SHAPES:
        g = of_shape(runs, "fill", phi)
        row = [f"{phi}"]
        for rested, _ in REST_STATES:
            h = [r for r in g if met_rest(r) == rested]
            row.append(f"{len(h)} (" + "/".join(str(sum(r['code'] == c for r in h)) for c in cmp.codes) + ")")
            row += [cell(*stat(h, "Z", 0), 2), cell(*stat(h, "C", 0), 2)] if h else ["–", "–"]
        lines.append("| " + " | ".join(row) + " |")
    return lines


def rest_by_code(cmp, runs):
    """The split of rest_split, each code apart: whether the codes agree once the piles are
    compared with piles in the same state."""
    lines = ["| φ | pile | " + " | ".join(f"{NAMES[c]} Z0" for c in cmp.codes) + " | "
             + " | ".join(f"{NAMES[c]} C0" for c in cmp.codes) + " |", "| --- " * (2 + 2 * len(cmp.codes)) + "|"]
    for phi in SHAPES:
        g = of_shape(runs, "fill", phi)
        for rested, label in REST_STATES:
            h = {c: [r for r in g if r["code"] == c and met_rest(r) == rested] for c in cmp.codes}
            row = [f"{phi}", label]
            for key in ["Z", "C"]:
                row += [cell(*stat(h[c], key, 0), 2) + f" ({len(h[c])})" if h[c] else "–" for c in cmp.codes]
            lines.append("| " + " | ".join(row) + " |")
    return lines


def cost(cmp, runs):
    lines = ["| kind | code | runs | steps per run | wall s per run | dt (s) |", "| --- | --- | --- | --- | --- | --- |"]
    for kind in ["fill", "taps", "spring", "tap100"]:
        for c in cmp.codes:
            g = [r for r in runs if r["kind"] == kind and r["code"] == c and r["complete"]]
            if g:
                steps = sum(r["taps"]["steps"][-1] for r in g) / len(g)
                wall = sum(r["taps"]["wall_seconds"][-1] for r in g) / len(g)
                dts = sorted({f"{r['dt']:.3g}" for r in g}, key=float)  # t_c/10 or t_c/20 of each shape
                lines.append(f"| {kind} | {NAMES[c]} | {len(g)} | {steps:,.0f} | {wall:,.0f} | {dts[0]}"
                             + (f" – {dts[-1]}" if len(dts) > 1 else "") + " |")
    return lines


def crossover():
    """The continued relaxation of piles called at rest by the default criterion
    (validation/rest_crossover.py), if its summaries are committed."""
    titles = {"fill-phi0.798-seed1.json": "Piles called at rest by the default criterion, continued by each engine",
              "fills-stricter-criterion.json": "Fills read at max_time or at rest under the stricter criterion, "
                                               "continued by each engine"}
    out = []
    for path in sorted(glob.glob(os.path.join(ROOT, "data", "validation", "rest-crossover", "*.json"))):
        d = json.load(open(path))
        out += [f"### {titles.get(os.path.basename(path), 'Piles continued by each engine')}", "",
                f"`validation/rest_crossover.py` ({os.path.relpath(path, ROOT)}): each pile's last rest state "
                f"restarted with zero velocities and relaxed in {d['segments']} segments of "
                f"{d['segment_time']:g} s (plus a vanishing tap), C and Z at the end of each; with "
                + ", ".join(f"`{x}`" for x in d["sets"]) + ".", "",
                "| pile (its code, s after release; at rest or read at max_time) | continued by "
                "| C: pile, then each segment | Z: pile, then each segment |",
                "| --- | --- | --- | --- |"]
        for r in d["rows"]:
            # Summaries written before pile_reached_rest was recorded hold piles called at rest.
            how = "at rest" if r.get("pile_reached_rest", True) else "max_time"
            out.append(f"| {r['pile']} ({NAMES[r['pile_engine']]}, {r['pile_relax_time']:.2f} s, {how}) | "
                       f"{NAMES[r['engine']]} | " + " → ".join(f"{c:.2f}" for c in r["C"]) + " | "
                       + " → ".join(f"{z:.2f}" for z in r["Z"]) + " |")
        out.append("")
    return out


def section():
    cmp = YADE
    runs = load(cmp)
    L = [cmp.begin, "## 4. A third code: YADE runs the same grains from the same start", "",
         "Generated by `validation/three_codes.py` from the run summaries in `data/validation/three-codes` "
         "(`snakemake -s validation/Snakefile --cores 2 three_codes` runs what is missing and rewrites this "
         "section). The two engines share the contact law, the fill placement, the protocol and the analysis, "
         "so their agreement tests only collision detection and integration; YADE 2023.02a (Debian `yade`) does "
         "its own detection, law evaluation and integration. `validation/peers/yade_run.py` takes from interlock "
         "only the constants (`interlock plan SCENE --json --placement`): the law's k_n, γ_n, k_t and μ, the step, "
         "the tap, the rest criterion, the grain's child spheres with the union's exact mass and inertia (set on "
         "each YADE clump, which would otherwise sum its overlapping spheres), and the fill's initial placement "
         "to 17 digits. YADE's Z and C are counted from its own interactions (real, with a positive penetration "
         "depth) and its normal forces are its own; interlock's definitions of η, η_bulk, μr and λ are applied "
         "to YADE's rest states by `interlock measure`.", "",
         "**What differs by construction.**", "",
         "- The law, in all three codes here: what YADE's ViscEl law can share with interlock's. It never pulls "
         "(F_n ≥ 0), so every code runs `contact.clamp_attractive = true`, not the paper's plain spring-dashpot "
         "sum of sections 2 and 3 (a head-on collision then rebounds at e ≈ 0.36 instead of 0.25: 0.3607 in "
         "interlock at t_c/200, 0.3616 in YADE). And with ks = 0 its viscous tangential force c_s v_t is not "
         "bounded by Coulomb (its bound acts only on the elastic part, which ks = 0 keeps at zero; measured: a "
         "sphere launched at 1 m/s along the floor rolls without slipping within 0.01 s, where a force bounded by "
         "μ F_n needs 0.073 s), so the paper's tangential law cannot be run in YADE: every code runs without a "
         "tangential force (`friction.tangential_damping = 0`). The comparison thus checks the grains, the "
         "placement, the normal law, detection, integration and the protocol, not friction. YADE combines two "
         "materials' constants in series (`Ip2_ViscElMat_ViscElMat_ViscElPhys`): the grains' material carries "
         "twice the pair values and the walls' is chosen so that a grain-wall contact gets interlock's wall law "
         "(γ_n of m_eff = m and the grains' k_n); the pair and wall kn and cn were read back from YADE's "
         "interactions and equal interlock's.",
         "- The cylinder: 128 facets whose faces touch the true radius (interlock's cylinder is exact); "
         "the floor is an exact plane in both. The facets' corners lie R (1/cos(π/128) − 1) = 15 µm outside the "
         "true radius: in YADE's φ = 0.494 seed-1 pile 129 child spheres reach beyond it by more than 1 µm (up "
         "to 14.5 µm, where the engines' own resting piles press into their wall by at most 0.2 µm). The "
         "polygon's area exceeds the circle's by (π/128)²/3 = 2e-4, so YADE's η of the same packing reads about "
         "1e-4 high (its pile spreads over the larger area and η takes the true one), far below the seeds' spread; but a YADE pile restarted in an engine's exact cylinder (the crossover "
         "tables) starts with those overlaps and is kicked by them in its first segment.",
         "- The integrator: YADE's leapfrog with an explicit normal dashpot, at dt = t_c/20: without a tangential "
         "force the explicit normal dashpots alone make a resting pile unstable at interlock's t_c/10 (the stored "
         "1000-grain φ = 0.798 pile linearised with k_t = 0: growth 1.51 per step, the network's fastest damping "
         "rate times dt 1.25; at t_c/20 1.0003, stable: `validation/step_stability.py "
         "data/packings/settled-phi0.798-n1000.h5 --n 10 20 --tangential-damping 0`); the engines run their "
         "implicit dashpots at t_c/10.",
         "- The neighbour search: YADE's InsertionSortCollider (sweep and prune over bounds enlarged by a Verlet "
         "distance; 0.1 times the smallest sphere radius from 2026-12-20, as interlock's skin, instead of YADE's "
         "0.5, which made YADE 1.7-1.8 times slower per step for the same dynamics to rounding: "
         "validation/peers/yade_run.py `--verlet-dist`; the φ = 0.798 seed 1 fill ran at 0.5).",
         "- The container's motion: YADE's HarmonicMotionEngine sets its velocity each step and integrates "
         "its position (z = A at T/4 to 2e-4 relative), and the script puts it back where it started after "
         "each tap; the engines place it exactly.",
         "- The rest criterion: stricter than the protocol's (the fastest point below 0.001 m/s for 0.05 s, "
         "instead of 0.01 m/s for 0.02 s), the same thresholds in the three codes, checked every 50 steps in "
         "YADE and every step in the engines. Why: a frictionless pile called at rest by the default criterion "
         "still closes contacts (the table below), so its C0 measured the moment each code called rest. A fill "
         "that does not meet it by max_time (2 s) is compared at that moment, the same in every code.",
         ""]
    L += crossover()
    fills, verdict_f = table(cmp, runs, "fill", SHAPES, [("eta", 0, "η0", 3), ("Z", 0, "Z0", 2), ("C", 0, "C0", 2)])
    L += ["### 500-grain fills (data/scenes/fill500.toml), mean ± s.e. over seeds; |diff|/err in combined s.e.", ""]
    L += fills + [""]
    L += ["The same fills by whether the pile met the rest criterion before max_time (2 s), every code and "
          "seed pooled (mean ± s.e. over runs), with the engines' seeds 4-6 at φ = 0.494 (`snakemake -s "
          "validation/Snakefile --cores 2 three_codes_rest`, added when the DEM's seeds 1-3 had 0 "
          "of 3 piles meeting the criterion there, Bullet's 2 of 2 and YADE's 1 of 1):", ""] + rest_split(cmp, runs) + [""]
    L += ["Each code apart (mean ± s.e. over its piles in that state, the number of piles in brackets):", ""]
    L += rest_by_code(cmp, runs) + [""]
    taps, verdict_t = table(cmp, runs, "taps", ["0.798", "0.494"],
                           [("eta", 0, "η0", 3), ("Z", 0, "Z0", 2), ("C", 0, "C0", 2),
                            ("eta", -1, "η10", 3), ("Z", -1, "Z10", 2), ("C", -1, "C10", 2),
                            # tap to tap Z moves by about 0.1 in every code: the mean of taps 6-10
                            # is a steadier measure of where each code's packing has gone
                            ("Z", slice(6, 11), "⟨Z⟩ taps 6–10", 2), ("C", slice(6, 11), "⟨C⟩ taps 6–10", 2),
                            # how long a pile takes to meet the rest criterion after a tap (max_time if never)
                            ("relax_time", slice(1, 11), "relaxation per tap (s)", 2)],
                           explain=False)
    L += ["### 200 grains in a 6 D cylinder, fill + 10 taps (data/scenes/paper.toml with fill.count = 200, "
          "container.radius = 0.03)", ""]
    L += taps + [""]
    springs, verdict_s = table(cmp, runs, "spring", ["0.798", "0.494"],
                              [("eta", 0, "η0", 3), ("Z", 0, "Z0", 2), ("C", 0, "C0", 2),
                               ("relax_time", 0, "fill's relaxation (s)", 2)], explain=False)
    L += ["### With friction: 500-grain fills with the tangential spring (`friction.model = \"spring\"`, k_s = 2/7 k_n, "
          "no tangential dashpot; YADE's ViscElMat ks > 0, cs = 0, the same spring with Coulomb slip)", ""]
    L += springs + [""]
    L += ["### Cost (wall time on a shared machine: indicative; the steps are exact)", ""] + cost(cmp, runs) + [""]
    # A pair of codes is judged only where both have two seeds or more (a standard error each).
    beyond = verdict_f[0] + verdict_t[0] + verdict_s[0]
    judged, unjudged = verdict_f[1] + verdict_t[1] + verdict_s[1], verdict_f[2] + verdict_t[2] + verdict_s[2]
    L.append(f"Pairwise comparisons judged (both codes with two seeds or more): {judged} of {judged + unjudged} "
             f"(fills {verdict_f[1]} of {verdict_f[1] + verdict_f[2]}). Beyond {THRESHOLD:g} combined standard errors: "
             + (", ".join(beyond) if beyond else "none") + ".")
    L.append("")
    L += reading(cmp) + [cmp.end]
    return L


def reading(cmp):
    if not os.path.exists(cmp.notes):
        return []
    return [f"**Reading** (hand-written; {os.path.relpath(cmp.notes, ROOT)}).", "", open(cmp.notes).read().strip(), ""]


# The 1000-grain run of the paper's protocol in LAMMPS (Snakemake lammps_codes: tap100-phi0.798-
# lammps-seed1) beside the DEM's run of the same placement, both over their first 100 taps.
TAP100_DEM = os.path.join(ROOT, "data", "runs", "phi0.798-dem-seed1.h5")


def tap100(runs):
    rows = [("DEM (data/runs/phi0.798-dem-seed1.h5, taps 0–100)", runfile.read_run(TAP100_DEM)["taps"])
            if os.path.exists(TAP100_DEM) else None]
    rows += [(f"LAMMPS (seed {r['seed']})", r["taps"]) for r in runs if r["kind"] == "tap100" and r["code"] == "lammps"]
    lines = ["| code | taps | τ, taps 0–100 (η0 fixed) | η∞ | η100 − η0 | Z100 | C100 | relaxation per tap (s) | at rest |",
             "| --- " * 9 + "|"]
    if len(rows) < 2:
        lines.append("| LAMMPS | not run yet | | | | | | | |")
    for label, t in filter(None, rows):
        n = min(len(t["eta"]) - 1, 100)
        fit = runfile.fit_eq4(t["eta"][:n + 1]) if n >= 10 else None
        relax = [x for x in t["relax_time"][1:n + 1] if x is not None]
        rest = [x for x in t["relax_reached_rest"][1:n + 1] if x is not None]
        lines.append(f"| {label} | {n} | " + (f"{fit[0]:.1f} | {fit[1]:.4f}" if fit else "– | –")
                     + f" | {t['eta'][n] - t['eta'][0]:+.4f} | {t['Z'][n]:.2f} | {t['C'][n]:.2f} | "
                     + cell(*mean_se(relax), 3) + f" | {int(sum(x > 0.5 for x in rest))}/{len(rest)} |")
    return lines


def lammps_step():
    """The step LAMMPS runs at (validation/lammps_step.py's verdict), as a sentence."""
    path = os.path.join(ROOT, "data", "lammps", "step.toml")
    if not os.path.exists(path):
        return ("LAMMPS's step is not yet chosen: validation/lammps_step.py's study (docs/lammps.md, \"The "
                "step\") has not concluded, and the target lammps_codes waits for it.")
    d = tomllib.load(open(path, "rb"))
    return (f"LAMMPS runs at dt = t_c/{d['fraction']}, the largest step at which its relaxation time per tap, Z "
            f"and C no longer change when the step is halved (validation/lammps_step.py, docs/lammps.md).")


def section_lammps():
    cmp = LAMMPS
    runs = load(cmp)
    L = [cmp.begin, "## 5. The paper's law in three codes: DEM, Bullet and LAMMPS", "",
         "Generated by `validation/three_codes.py` from the run summaries in `data/validation/lammps-codes` "
         "(`snakemake -s validation/Snakefile --cores 2 lammps_codes` runs what is missing and rewrites this "
         "section). Section 4's YADE cannot bound a viscous tangential force by Coulomb, so there every code runs "
         "without one; LAMMPS runs eq. (3) as the paper writes it: `pair_style gran/hooke` computes F_t = "
         "−m_eff γ_t v_t capped by μ|F_n|, with the engines' k_t per unit effective mass, and `fix wall/gran "
         "hooke` the same law on the floor and the cylinder. The deck is `interlock export lammps` of the same "
         "scene and seed (`validation/peers/lammps_run.py`): the fill's initial placement to 17 digits, each "
         "grain a `fix rigid/small` body with the union's exact mass, centre and inertia, the tap z = A sin ωt "
         "in the container's frame, the scene's own rest criterion evaluated in the deck (docs/lammps.md says "
         "what is the same and what is not, and how each part was tested). Z and C come from LAMMPS's own "
         "contact list; η, η_bulk and μr from `interlock measure` on its rest states. The engines run their "
         "shipped step t_c/10 with implicit dashpots; LAMMPS's dashpots are explicit. " + lammps_step(), ""]
    fill_cols = [("eta", 0, "η0", 3), ("Z", 0, "Z0", 2), ("C", 0, "C0", 2), ("relax_time", 0, "fill's relaxation (s)", 2)]
    fills, verdict_f = table(cmp, runs, "fill", SHAPES, fill_cols, explain=False)
    L += ["### 500-grain fills (data/scenes/fill500.toml, the paper's law), mean ± s.e. over seeds; |diff|/err in "
          "combined s.e.", ""] + fills + [""]
    L += ["The same fills by whether the pile met the rest criterion before max_time, every code and seed "
          "pooled:", ""] + rest_split(cmp, runs) + [""]
    taps, verdict_t = table(cmp, runs, "taps", ["0.798", "0.494"],
                            [("eta", 0, "η0", 3), ("Z", 0, "Z0", 2), ("C", 0, "C0", 2),
                             ("eta", -1, "η10", 3), ("Z", -1, "Z10", 2), ("C", -1, "C10", 2),
                             ("Z", slice(6, 11), "⟨Z⟩ taps 6–10", 2), ("C", slice(6, 11), "⟨C⟩ taps 6–10", 2),
                             ("relax_time", slice(1, 11), "relaxation per tap (s)", 2)], explain=False)
    L += ["### 200 grains in a 6 D cylinder, fill + 10 taps (data/scenes/paper.toml with fill.count = 200, "
          "container.radius = 0.03)", ""] + taps + [""]
    L += ["### The paper's protocol, 1000 grains, φ = 0.798 seed 1: LAMMPS's first 100 taps beside the DEM's", "",
          "The same placement (data/scenes/paper.toml, seed 1); one run each, so no standard errors: the "
          "relaxation per tap is the mean ± s.e. over the taps.", ""] + tap100(runs) + [""]
    L += ["### Cost (wall time on a shared machine: indicative; the steps are exact)", ""] + cost(cmp, runs) + [""]
    beyond = verdict_f[0] + verdict_t[0]
    judged, unjudged = verdict_f[1] + verdict_t[1], verdict_f[2] + verdict_t[2]
    L.append(f"Pairwise comparisons judged (both codes with two seeds or more): {judged} of {judged + unjudged}. "
             f"Beyond {THRESHOLD:g} combined standard errors: " + (", ".join(beyond) if beyond else "none") + ".")
    L += [""] + reading(cmp) + [cmp.end]
    return L


def main():
    page = os.path.join(ROOT, "docs", "validation.md")
    text = open(page).read()
    for cmp, lines in ((YADE, section()), (LAMMPS, section_lammps())):
        new = "\n".join(lines)
        if cmp.begin in text and cmp.end in text:
            text = text[:text.index(cmp.begin)] + new + text[text.index(cmp.end) + len(cmp.end):]
        else:  # a new section goes before the hand-written reading
            marker = "## Reading the results"
            at = text.index(marker) if marker in text else len(text)
            text = text[:at] + new + "\n\n" + text[at:]
    with open(page + ".tmp", "w") as fh:
        fh.write(text)
    os.replace(page + ".tmp", page)
    print("wrote sections 4 and 5 of", page)


def self_test():
    """The judging on made-up summaries whose answers are known by hand: a code with one seed is
    not judged, two seeds each give |diff| / hypot(se_a, se_b), a pair beyond 3 is flagged and
    judged again with the pooled scatter, the mean over taps 6-10 skips a missing value; the
    rest split per code puts each pile in its own code's row of its state."""
    def run(code, seed, C, Z=5.0, rest=1.0):
        return {"kind": "fill", "phi": 0.798, "code": code, "seed": seed, "complete": True,
                "taps": {"eta": [0.56], "Z": [Z], "C": [C], "relax_reached_rest": [rest]}}
    cols = [("C", 0, "C0", 2)]
    # DEM 10.0, 10.2 (mean 10.1, se 0.1); Bullet 10.4, 10.6 (10.5, 0.1): 0.4 / hypot(0.1, 0.1) = 2.83.
    runs = [run("dem", 1, 10.0), run("dem", 2, 10.2), run("bullet", 1, 10.4), run("bullet", 2, 10.6),
            run("yade", 1, 13.0)]
    lines, (beyond, judged, unjudged) = table(YADE, runs, "fill", ["0.798"], cols)
    row = lines[2].split(" | ")
    assert row[5:8] == ["–", "–", "2.8"], row  # YADE has one seed: its two pairs are not judged
    assert (beyond, judged, unjudged) == ([], 1, 2), (beyond, judged, unjudged)
    # Bullet 10.7, 10.9 (10.8, 0.1): 0.7 / 0.1414 = 4.95, beyond 3.
    runs[2:4] = [run("bullet", 1, 10.7), run("bullet", 2, 10.9)]
    lines, (beyond, judged, _) = table(YADE, runs, "fill", ["0.798"], cols)
    assert beyond == ["φ = 0.798 C0 (DEM−Bullet)"] and "4.9 ⚠" in lines[2], (beyond, lines[2])
    # Re-judged with the pooled scatter. DEM 10.0, 10.002 (se 0.001); Bullet 10.2, 10.4, 10.6
    # (10.4, se 0.1155): 0.399 / 0.1155 = 3.46, flagged. Pooled: s_p^2 = (2e-6 + 0.08) / 3,
    # s_p = 0.16330, times sqrt(1/2 + 1/3): 0.14907; 0.399 / 0.14907 = 2.68 on 3 degrees of freedom.
    runs = [run("dem", 1, 10.0), run("dem", 2, 10.002), run("bullet", 1, 10.2), run("bullet", 2, 10.4),
            run("bullet", 3, 10.6), run("yade", 1, 13.0)]
    lines, (beyond, _, _) = table(YADE, runs, "fill", ["0.798"], cols)
    assert beyond == ["φ = 0.798 C0 (DEM−Bullet)"] and "3.5 ⚠" in lines[2], (beyond, lines[2])
    assert lines[-1] == "| 0.798 | C0 | DEM−Bullet | 3.5 | 2.7 | 3 |", lines[-1]
    # The rest split per code: DEM seeds 1, 2 at rest (C 10.0, 10.2), seed 3 read at max_time
    # (9.0); YADE's one pile at max_time. An error below the table's digits prints as a bound.
    runs = [run("dem", 1, 10.0), run("dem", 2, 10.2), run("dem", 3, 9.0, rest=0.0),
            run("bullet", 1, 11.0), run("bullet", 2, 11.002), run("yade", 1, 8.5, rest=0.0)]
    rows = {tuple(x.split(" | ")[:2]): x.split(" | ") for x in rest_by_code(YADE, runs)[2:]}
    met, moving = rows[("| 0.798", "met the criterion")], rows[("| 0.798", "read at max_time")]
    assert met[5:8] == ["10.10 ± 0.10 (2)", "11.00 ± < 0.01 (2)", "– |"], met
    assert moving[5:8] == ["9.00 (1)", "–", "8.50 (1) |"], moving
    r = {"taps": {"Z": [5.0] * 6 + [5.2, None, 5.4, 5.6, 5.8]}}
    assert abs(value(r, "Z", slice(6, 11)) - 5.5) < 1e-12
    print("three_codes self-test: passed")


if __name__ == "__main__":
    if sys.argv[1:] == ["--self-test"]:
        self_test()
    else:
        main()
