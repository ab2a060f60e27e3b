#!/usr/bin/env python3
"""Is a pile "at rest" a converged state? Continue each of some piles with each engine and watch Z and C.

    /usr/bin/python3 validation/rest_crossover.py SCENE PILE.h5 [PILE.h5 ...] --out SUMMARY.json
        [--set KEY=VALUE ...] [--engines dem bullet] [--segments 5] [--segment-time 0.12]

Each pile (a run file; its last rest state) is restarted by `interlock run SCENE --from PILE`
(velocities zeroed) with every engine, and relaxed for --segments segments of one vanishing tap
(Γ = 1e-6) plus --segment-time seconds under a criterion that is never met, so that each segment
ends with a rest state measured as usual. If Z and C still move over the segments, the pile was
called at rest while it was still closing contacts; if the engines continue the same pile to
the same Z and C, a difference between the piles they made is not in their contact mechanics.

Written for the three-code comparison (docs/validation.md, section 4): its frictionless piles
were called at rest by the default criterion while their C still rose. The summary (a few kB)
is committed; the run files stay in out/validation/rest-crossover.
"""
import argparse
import json
import os
import subprocess
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import runfile  # noqa: E402

OUT = os.path.join(runfile.ROOT, "out", "validation", "rest-crossover")


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("scene")
    p.add_argument("piles", nargs="+")
    p.add_argument("--out", required=True, help="summary (JSON)")
    p.add_argument("--set", action="append", default=[], dest="sets")
    p.add_argument("--engines", nargs="+", default=["dem", "bullet"])
    p.add_argument("--segments", type=int, default=5)
    p.add_argument("--segment-time", type=float, default=0.12, help="s of relaxation after each vanishing tap")
    p.add_argument("--interlock", default=runfile.BIN)
    a = p.parse_args()
    never = [f"tapping.taps={a.segments}", "tapping.gamma=1e-6", "tapping.frequency=25", "relax.kinetic_energy=1e-30",
             "relax.max_speed=1e-30", "relax.min_duration=0.01", f"relax.max_time={a.segment_time}",
             "integration.threads=1"]
    os.makedirs(OUT, exist_ok=True)
    rows = []
    for pile in a.piles:
        source = runfile.read_run(pile)
        # The pile's own grain, unless the command names one (interlock refuses a pile of another shape).
        shape = [] if any(x.startswith("grain.sphericity=") for x in a.sets) else \
            [f"grain.sphericity={source['scene']['grain']['sphericity']}"]
        for engine in a.engines:
            name = f"{os.path.splitext(os.path.basename(pile))[0]}-by-{engine}"
            h5 = os.path.join(OUT, name + ".h5")
            cmd = [a.interlock, "run", a.scene, "--from", pile, "--engine", engine, "--no-progress", "--force",
                   "-o", h5] + [x for s in a.sets + shape + never for x in ("--set", s)]
            sys.stderr.write(f"rest_crossover: {name}\n")
            with open(h5 + ".log", "w") as log:
                subprocess.run(cmd, check=True, stdout=log, stderr=subprocess.STDOUT)
            t = runfile.read_run(h5)["taps"]
            rows.append(dict(pile=os.path.basename(pile), pile_engine=source["engine"], engine=engine,
                             pile_relax_time=float(source["taps"]["relax_time"][-1]),
                             pile_reached_rest=bool(source["taps"]["relax_reached_rest"][-1] == 1),
                             time=[float(x) for x in t["time"] - t["time"][0]], Z=[float(x) for x in t["Z"]],
                             C=[float(x) for x in t["C"]], max_speed=[float(x) for x in t["relax_max_speed"]]))
    with open(a.out + ".tmp", "w") as f:
        json.dump(dict(scene=os.path.relpath(os.path.abspath(a.scene), runfile.ROOT), sets=a.sets,
                       segments=a.segments, segment_time=a.segment_time, rows=rows), f, indent=1)
    os.replace(a.out + ".tmp", a.out)
    for r in rows:
        print(f"{r['pile']} continued by {r['engine']}: C " + " ".join(f"{c:.2f}" for c in r["C"]) +
              "  Z " + " ".join(f"{z:.2f}" for z in r["Z"]))


if __name__ == "__main__":
    main()
