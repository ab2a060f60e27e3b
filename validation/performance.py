#!/usr/bin/env python3
"""The benchmark's figures from the JSON lines of scripts/bench.sh, measured in one run: ms per
step of the DEM, Bullet, YADE and LAMMPS per packing and thread count (LAMMPS's threads are MPI
ranks), their ratios against the performance targets, where each engine's step goes, the DEM under
load, LAMMPS's damping check and the peak memory.

    performance.py RESULTS.jsonl [--load UNDER_LOAD.jsonl] [--markdown docs/performance.md
              --notes validation/performance_notes.md]

It always prints the ratio table; with --markdown it also writes docs/performance.md: the
figures as tables, then the hand-written measurements behind the code (--notes)."""
import argparse
import json
import os
import statistics
import time

# The performance targets, as ratios of ms per step at equal threads, and the thread count a
# target is judged at (None: every count): Bullet/DEM <= 1.5 and Bullet/LAMMPS <= 0.6 on two
# threads against two MPI ranks (issue 37); DEM/LAMMPS <= 0.25 (issue 16). And Bullet's second
# thread: its one-thread time over its two-thread time at least 1.4.
TARGETS = {"bullet/dem": (1.5, None), "bullet/lammps": (0.6, 2), "dem/lammps": (0.25, None)}
LABELS = {"bullet/dem": "Bullet/DEM", "bullet/lammps": "Bullet/LAMMPS", "dem/lammps": "DEM/LAMMPS"}
SPEEDUP = 1.4


def read(path):
    return [json.loads(line) for line in open(path) if line.startswith("{")] if path else []


def fmt(v, digits=3):
    return f"{v:.{digits}f}" if v is not None else "–"


def ratio(a, b):
    return a / b if a is not None and b is not None else None


def short(packing):
    return os.path.basename(packing).removesuffix(".h5")


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("results")
    p.add_argument("--load", help="JSON lines of the DEM timed with a competing process on the cores")
    p.add_argument("--markdown", help="write this Markdown file (docs/performance.md)")
    p.add_argument("--notes", help="hand-written Markdown appended after the figures")
    a = p.parse_args()
    if a.markdown and not a.notes:
        p.error("--markdown needs --notes (the hand-written measurements it appends)")

    rows = read(a.results)
    header = next((r["bench"] for r in rows if "bench" in r), None)
    if header is None:  # results written before scripts/bench.sh recorded its run: the file's date
        header = {"date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime(os.path.getmtime(a.results)))}
    peak = [r["peak_rss_mb"] for r in rows if "peak_rss_mb" in r]
    check = next((r for r in rows if r.get("check")), None)
    # Several rounds of the same configuration (scripts/bench.sh times the engines three times,
    # alternated, so that the machine's drift shows as spread, not as a ratio): the median round.
    rounds = {}
    for r in rows:
        if "ms_per_step" in r:
            rounds.setdefault((r["packing"], r.get("engine", r.get("peer")), r["threads"], bool(r.get("adaptive"))), []).append(r)
    timed = [sorted(rs, key=lambda r: r["ms_per_step"])[(len(rs) - 1) // 2] for rs in rounds.values()]
    ms = {(r["packing"], r.get("engine", r.get("peer")), r["threads"]): r for r in timed if not r.get("adaptive")}
    packings = sorted({r["packing"] for r in timed})

    def step(packing, code, threads):
        r = ms.get((packing, code, threads))
        return r["ms_per_step"] if r else None

    table = []
    for packing in packings:
        for threads in (1, 2):
            dem, bullet = step(packing, "dem", threads), step(packing, "bullet", threads)
            yade, lammps = step(packing, "yade", threads), step(packing, "lammps", threads)
            table.append(dict(packing=packing, threads=threads, dem=dem, bullet=bullet, yade=yade, lammps=lammps,
                              **{"bullet/dem": ratio(bullet, dem), "bullet/lammps": ratio(bullet, lammps),
                                 "dem/lammps": ratio(dem, lammps), "dem/yade": ratio(dem, yade)}))

    print(f"{'packing':34} {'thr':>3} {'dem ms':>9} {'bullet ms':>9} {'yade ms':>9} {'lammps ms':>9} {'dem/yade':>9}"
          f" {'dem/lammps':>10} {'bullet/lammps':>13} {'bullet/dem':>10}")
    for t in table:
        print(f"{t['packing']:34} {t['threads']:3d} {fmt(t['dem']):>9} {fmt(t['bullet']):>9} {fmt(t['yade']):>9}"
              f" {fmt(t['lammps']):>9} {fmt(t['dem/yade']):>9} {fmt(t['dem/lammps']):>10}"
              f" {fmt(t['bullet/lammps']):>13} {fmt(t['bullet/dem']):>10}")
    if peak:
        print(f"peak resident memory of the interlock bench process: {max(peak):.1f} MB")
    if a.markdown:
        write_markdown(a, header, table, timed, read(a.load), check, peak)


def write_markdown(a, header, table, timed, load, check, peak):
    out = ["# Performance", ""]
    steps = sorted({r["steps"] for r in timed if "steps" in r})
    when = ", ".join(x for x in (header.get("date"), f"commit {header['commit']}" if header.get("commit") else None,
                                 header.get("machine")) if x)
    out += [f"The figures down to the hand-written measurements are generated by `bash scripts/bench.sh` (validation/performance.py)"
            f" from one run of it{': ' + when if when else ''}, {'/'.join(map(str, steps)) or '?'} timed steps"
            " per configuration (the engines: the median of three rounds, the configurations alternated), on the packings of data/packings (1000 grains settled after a free-fall fill). This VM's"
            " speed drifts by up to 1.5× within an hour, so absolute times say little; the ratios compare codes timed"
            " seconds apart in that run. A code's 2 threads are OpenMP threads (the DEM and Bullet, docs/bullet.md \"Threads\"),"
            " 2 worker threads (YADE) or 2 MPI ranks (LAMMPS). What each code computes, and where it is not the same"
            " physics, is in \"The peers\" below.", ""]
    out += ["## Per step, and the targets", "",
            "ms per step; a ratio is the first code's time over the second's at the same thread count."
            f" Targets: Bullet/DEM ≤ {TARGETS['bullet/dem'][0]:g} at equal threads, Bullet/LAMMPS ≤"
            f" {TARGETS['bullet/lammps'][0]:g} on two threads against two MPI ranks, DEM/LAMMPS ≤"
            f" {TARGETS['dem/lammps'][0]:g} (✓ met, ✗ not met; a ratio without a mark is not judged at that count).", "",
            "| packing | threads | DEM | Bullet | YADE | LAMMPS | Bullet/DEM | Bullet/LAMMPS | DEM/LAMMPS | DEM/YADE |",
            "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]

    def judged(t, key):
        v = t[key]
        limit, threads = TARGETS[key]
        if v is None:
            return "–"
        return f"{v:.2f}" if threads not in (None, t["threads"]) else f"{v:.2f} {'✓' if v <= limit else '✗'}"

    for t in table:
        out.append(f"| {short(t['packing'])} | {t['threads']} | {fmt(t['dem'])} | {fmt(t['bullet'])} | {fmt(t['yade'], 2)}"
                   f" | {fmt(t['lammps'])} | {judged(t, 'bullet/dem')} | {judged(t, 'bullet/lammps')}"
                   f" | {judged(t, 'dem/lammps')} | {fmt(t['dem/yade'])} |")
    out.append("")
    for key, (limit, threads) in TARGETS.items():
        values = [t[key] for t in table if t[key] is not None and threads in (None, t["threads"])]
        if values:
            met = sum(v <= limit for v in values)
            where = "" if threads is None else f" on {threads} threads"
            out.append(f"- {LABELS[key]} ≤ {limit:g}{where}: met in {met} of {len(values)} configurations"
                       f" ({min(values):.2f}–{max(values):.2f}).")
    for t1 in (t for t in table if t["threads"] == 1):
        t2 = next((t for t in table if t["packing"] == t1["packing"] and t["threads"] == 2), None)
        gain = ratio(t1["bullet"], t2["bullet"] if t2 else None)
        if gain is not None:
            out.append(f"- Bullet's second thread, {short(t1['packing'])}: one thread over two {gain:.2f}"
                       f" (target ≥ {SPEEDUP:g} {'✓' if gain >= SPEEDUP else '✗'}).")
    out.append("")

    phases = [r for r in timed if "engine" in r and not r.get("adaptive")]
    if phases:
        out += ["## Where a step goes", "",
                "`interlock bench` splits each step into phases that mean the same in both engines: **broadphase**,"
                " finding candidate pairs (the DEM's neighbour-list rebuilds; Bullet's AABB update and btDbvtBroadphase);"
                " **contacts**, from the candidate pairs to every grain's force and torque (detection, the law on pairs"
                " and walls, the sums), split further into each engine's own two passes; **integration**, moving the"
                " grains; **other**, the rest of the step. ms per step.", "",
                "| packing | engine | threads | step | broadphase | contacts | the engine's passes | integration | other |",
                "| --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
        for r in sorted(phases, key=lambda r: (r["packing"], r["engine"] != "dem", r["threads"])):
            parts = ", ".join(f"{k} {v:.3f}" for k, v in r.get("contact_parts", {}).items())
            used = r.get("engine_threads", r["threads"])
            threads = f"{r['threads']} (steps on {used})" if used != r["threads"] else f"{r['threads']}"
            out.append(f"| {short(r['packing'])} | {r['engine']} | {threads} | {r['ms_per_step']:.3f}"
                       f" | {r['broadphase']:.3f} | {r['contacts']:.3f} | {parts} | {r['integration']:.3f} | {r['other']:.3f} |")
        out.append("")

    if load:
        out += ["## The engines under load", "",
                "The same benchmark with one competing process (`yes > /dev/null`) on the two cores: each engine fixed at"
                " 1 and 2 threads, and with the adaptive choice between them (`integration.adaptive_threads`, the"
                " default: it times both and keeps the faster, engine/thread_choice.hpp), three rounds with the"
                " settings alternated; each figure is the median of its rounds, and the spread of the one-thread"
                " rounds (slowest over fastest) is how far the machine's noise alone moves a figure. Target: the"
                " adaptive choice never slower than one thread (✓: its median at most the one-thread median, or"
                " above it by less than that spread).", "",
                "| packing | engine | 1 thread | 2 threads | adaptive | its steps on one thread | adaptive / 1 thread"
                " | spread of 1 thread |",
                "| --- | --- | --- | --- | --- | --- | --- | --- |"]
        by = {}
        for r in load:
            if "ms_per_step" in r:
                by.setdefault((r["packing"], r.get("engine", "dem"), r["threads"], bool(r.get("adaptive"))), []).append(r)
        median = lambda rs: statistics.median(r["ms_per_step"] for r in rs) if rs else None
        for packing, engine in sorted({(pk, en) for pk, en, _, _ in by}, key=lambda k: (k[0], k[1] != "dem")):
            one, two = by.get((packing, engine, 1, False), []), by.get((packing, engine, 2, False), [])
            adaptive = next((rs for (pk, en, _, ad), rs in by.items() if pk == packing and en == engine and ad), [])
            share = (f"{statistics.median(r['percent_steps_on_fewer_threads'] for r in adaptive):.0f}%"
                     if adaptive else "–")
            times = [r["ms_per_step"] for r in one]
            spread = max(times) / min(times) if len(times) > 1 else None
            rel = ratio(median(adaptive), median(one))
            mark = "" if rel is None else (" ✓" if rel <= max(1.0, spread or 1.0) else " ✗")
            out.append(f"| {short(packing)} | {engine} | {fmt(median(one))} | {fmt(median(two))} | {fmt(median(adaptive))}"
                       f" | {share} | {fmt(rel, 2)}{mark} | {fmt(spread, 2)} |")
        out.append("")

    if check or peak:
        out += ["## Checks of the run", ""]
        if check:
            out.append(f"- LAMMPS's damping conversion (`lammps_bench.py --check`, a head-on collision of two spheres"
                       f" of the grain's mass at dt = {check['dt']:.3g} s): restitution {check['restitution']:.4f}"
                       f" against the scene's {check['expected']:g}. A conversion off by the effective mass would give"
                       " about 0.06 or 0.6; the rest is LAMMPS's explicit dashpot.")
        if peak:
            out.append(f"- Peak resident memory of the `interlock bench` process: {max(peak):.1f} MB (target < 200 MB).")
        out.append("")

    out += ["---", "", "# The measurements behind the code", "",
            f"Hand-written ({a.notes}), by subject: the protocol's time on whole taps and runs, Bullet's two"
            " threads, each engine's step, threads under load, the alternatives measured and not adopted, the"
            " scale-out to 10,000 grains beside LAMMPS, the peers.", "", ""]
    notes = open(a.notes).read().strip() + "\n"
    with open(a.markdown + ".tmp", "w") as f:
        f.write("\n".join(out) + notes)
    os.replace(a.markdown + ".tmp", a.markdown)
    print(f"wrote {a.markdown}")


if __name__ == "__main__":
    main()
