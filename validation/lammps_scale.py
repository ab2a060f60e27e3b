#!/usr/bin/env python3
"""Scale-out: the exported LAMMPS deck against interlock's engines on 1000 and 10,000 grains.

    /usr/bin/python3 validation/lammps_scale.py [--rounds 3] [--steps 1000] [--interlock BIN]

For each packing (data/packings/settled-phi0.798-n1000.h5, and a 10,000-grain one made here
if missing: the free-fall fill of data/scenes/paper.toml with --set fill.count=10000 and a
cylinder sqrt(10) times wider, container.radius = 0.158 m, so that the pile has the same height,
DEM, one thread, out/scale/settled-phi0.798-n10000.h5, about 15 minutes), in each round, one
after the other:
- `interlock export lammps ... --from PACKING`, the deck cut after its rest state 0 and run for
  STEPS steps on 1 and on 2 MPI ranks (LAMMPS's own "Loop time");
- `interlock bench PACKING --engines dem bullet --threads 1 2 --steps STEPS`.
Stop the long runs while it measures (`kill -STOP`): the ratios compare codes timed seconds
apart. Writes data/lammps/scale-out.json (the medians over the rounds, ms a step) and prints the
table; docs/performance.md quotes it ("Scale-out").
"""
import argparse
import json
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import runfile  # noqa: E402

ROOT = runfile.ROOT
SCENE = os.path.join(ROOT, "data", "scenes", "paper.toml")
SMALL = os.path.join(ROOT, "data", "packings", "settled-phi0.798-n1000.h5")
LARGE = os.path.join(ROOT, "out", "scale", "settled-phi0.798-n10000.h5")
LARGE_SETS = ["fill.count=10000", "container.radius=0.158"]
OUT = os.path.join(ROOT, "data", "lammps", "scale-out.json")


def sets(packing):
    return (LARGE_SETS if packing == LARGE else []) + ["grain.sphericity=0.798"]


def make_large(binary):
    if os.path.exists(LARGE):
        return
    os.makedirs(os.path.dirname(LARGE), exist_ok=True)
    print(f"lammps_scale: making {LARGE} (a fill of 10,000 grains, DEM, one thread)", file=sys.stderr)
    cmd = [binary, "run", SCENE, "--engine", "dem", "--taps", "0", "--no-progress", "-o", LARGE,
           "--set", "integration.threads=1", "--set", "output.child_spheres=false"]
    for s in sets(LARGE):
        cmd += ["--set", s]
    subprocess.run(["nice"] + cmd, check=True)


def lammps_ms(binary, packing, steps, ranks, work):
    """ms a step of the exported deck, run from the packing's rest state for `steps` steps."""
    deck = os.path.join(work, os.path.basename(packing) + ".deck")
    if not os.path.exists(os.path.join(deck, "in.interlock")):
        cmd = [binary, "export", "lammps", SCENE, "--from", packing, "-o", deck]
        for s in sets(packing):
            cmd += ["--set", s]
        subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
        text = open(os.path.join(deck, "in.interlock")).read()
        cut = text.index("include rest_state.lmp\n") + len("include rest_state.lmp\n")
        open(os.path.join(deck, "in.time"), "w").write(text[:cut] + f"\nrun {steps}\n")
    cmd = ["lmp", "-in", "in.time", "-log", "none", "-screen", "log.time"]
    if ranks > 1:
        cmd = ["mpirun", "--allow-run-as-root", "--oversubscribe", "-np", str(ranks)] + cmd
    subprocess.run(cmd, cwd=deck, check=True, stdout=subprocess.DEVNULL)
    loops = re.findall(r"Loop time of ([0-9.eE+-]+) on (\d+) procs for (\d+) steps", open(os.path.join(deck, "log.time")).read())
    seconds, procs, n = loops[-1]
    assert int(procs) == ranks and int(n) == steps, loops[-1]
    return 1000.0 * float(seconds) / steps


def interlock_ms(binary, packing, steps):
    out = subprocess.run([binary, "bench", packing, "--engines", "dem", "bullet", "--threads", "1", "2", "--steps",
                          str(steps), "--json"], check=True, capture_output=True, text=True).stdout
    return {(r["engine"], r["threads"]): r["ms_per_step"] for r in map(json.loads, out.splitlines()) if "engine" in r}


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--rounds", type=int, default=3)
    p.add_argument("--steps", type=int, default=1000)
    p.add_argument("--interlock", default=runfile.BIN)
    a = p.parse_args()
    make_large(a.interlock)
    times = {}
    with tempfile.TemporaryDirectory() as work:
        for _ in range(a.rounds):
            for packing in (SMALL, LARGE):
                name = os.path.basename(packing).removesuffix(".h5")
                for ranks in (1, 2):
                    times.setdefault((name, "lammps", ranks), []).append(lammps_ms(a.interlock, packing, a.steps, ranks, work))
                for key, ms in interlock_ms(a.interlock, packing, a.steps).items():
                    times.setdefault((name,) + key, []).append(ms)
    rows = [{"packing": k[0], "code": k[1], "threads": k[2], "ms_per_step": statistics.median(v), "rounds": v}
            for k, v in sorted(times.items())]
    result = {"date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()), "steps": a.steps, "rows": rows,
              "command": "validation/lammps_scale.py " + " ".join(sys.argv[1:])}
    os.makedirs(os.path.dirname(OUT), exist_ok=True)
    json.dump(result, open(OUT, "w"), indent=1)
    ms = {(r["packing"], r["code"], r["threads"]): r["ms_per_step"] for r in rows}
    print("| packing | threads / ranks | DEM | Bullet | LAMMPS | DEM/LAMMPS | Bullet/LAMMPS |")
    print("| --- | --- | --- | --- | --- | --- | --- |")
    for name in sorted({k[0] for k in ms}):
        for t in (1, 2):
            d, b, l = ms[(name, "dem", t)], ms[(name, "bullet", t)], ms[(name, "lammps", t)]
            print(f"| {name} | {t} | {d:.3f} | {b:.3f} | {l:.3f} | {d / l:.2f} | {b / l:.2f} |")
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
