#!/usr/bin/env python3
"""Print the benchmark's ratios from the JSON lines of scripts/bench.sh: DEM / YADE, DEM /
LAMMPS, Bullet / LAMMPS and Bullet / DEM per packing and thread count (LAMMPS's threads are MPI
ranks), measured in the same run."""
import json
import sys

rows = [json.loads(line) for line in open(sys.argv[1]) if line.startswith("{")]
peak = [r["peak_rss_mb"] for r in rows if "peak_rss_mb" in r]
runs = [r for r in rows if "ms_per_step" in r]
key = {}
for r in runs:
    engine = r.get("engine", r.get("peer"))
    key[(r["packing"], engine, r["threads"])] = r["ms_per_step"]
print(f"{'packing':34} {'thr':>3} {'dem ms':>9} {'bullet ms':>9} {'yade ms':>9} {'lammps ms':>9} {'dem/yade':>9}"
      f" {'dem/lammps':>10} {'bullet/lammps':>13} {'bullet/dem':>10}")
for packing in sorted({p for p, _, _ in key}):
    for threads in (1, 2):
        dem = key.get((packing, "dem", threads))
        bullet = key.get((packing, "bullet", threads))
        yade = key.get((packing, "yade", threads))
        lammps = key.get((packing, "lammps", threads))
        fmt = lambda v: f"{v:9.3f}" if v is not None else f"{'-':>9}"
        ratio = lambda a, b: f"{a / b:.3f}" if a is not None and b is not None else "-"
        print(f"{packing:34} {threads:3d} {fmt(dem)} {fmt(bullet)} {fmt(yade)} {fmt(lammps)} {ratio(dem, yade):>9}"
              f" {ratio(dem, lammps):>10} {ratio(bullet, lammps):>13} {ratio(bullet, dem):>10}")
if peak:
    print(f"peak resident memory of the interlock bench process: {max(peak):.1f} MB")
