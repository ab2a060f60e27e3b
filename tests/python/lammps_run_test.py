#!/usr/bin/python3
"""A scene run in LAMMPS and read back as an interlock run (validation/peers/lammps_run.py).

    /usr/bin/python3 tests/python/lammps_run_test.py INTERLOCK_BINARY

A 30-grain scene (data/scenes/quick.toml, 30 grains in a 4 D cylinder, 1 tap) exported, run by
LAMMPS for its fill and one tap on one rank and on `mpirun -np 2`, each turned into a run file;
`interlock analyze` reads both. Exits 77 (skipped) where Debian's lammps or mpirun is missing.

What it checks, and why its tolerances are what they are:
- each run has its two rest states (after the fill, after the tap), both reached rest, and its
  eta, Z and C are those of a loose random pile of these grains (eta 0.3-0.6, Z 2-6, C >= Z):
  a dump missing grains (half of them: eta near 0.2) or contacts fails it;
- the two-rank run has the same rest-state count, every relaxation at rest, and eta within 0.05
  of the one-rank run's at each rest state. The two are not one trajectory: LAMMPS sums forces in
  another order on two ranks, and a pile's motion amplifies the rounding, so they are two piles
  of one ensemble. Over seeds 1-4 the one-rank eta scatters by a standard deviation of 0.015
  (tap 0: 0.392, 0.413, 0.426, 0.398; tap 1: 0.418, 0.445, 0.440, 0.436), so two independent
  piles by 0.021, and the ranks differed by 0.0005-0.040 (measured 2026-12-22; seed 1: 0.003 and
  0.007); 0.05 is 2.4 of those deviations, and a deck broken under MPI (a
  rank's grains or contacts missing from a rest state, a rest test over one rank's grains)
  moves eta by far more or leaves relaxations unfinished.
"""
import os
import shutil
import subprocess
import sys
import tempfile

import h5py

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))


def run(binary, ranks, out):
    subprocess.run([sys.executable, os.path.join(ROOT, "validation", "peers", "lammps_run.py"),
                    os.path.join(ROOT, "data", "scenes", "quick.toml"), "--set", "fill.count=30",
                    "--set", "container.radius=0.02", "--set", "tapping.taps=1", "--seed", "1",
                    "--ranks", str(ranks), "--interlock", binary, "-o", out],
                   check=True, stdout=subprocess.DEVNULL)
    analyzed = subprocess.run([binary, "analyze", out], check=True, capture_output=True, text=True).stdout
    assert "engine lammps" in analyzed and "1 taps (complete)" in analyzed, analyzed
    with h5py.File(out, "r") as f:
        taps = f["taps"]
        eta, z, c, rest = (taps[k][...] for k in ("eta", "Z", "C", "relax_reached_rest"))
    assert len(eta) == 2, f"{ranks} rank(s): {len(eta)} rest states, not 2"
    assert all(rest), f"{ranks} rank(s): a relaxation did not reach rest: {rest}"
    for k in range(2):
        assert 0.3 < eta[k] < 0.6, f"{ranks} rank(s), rest state {k}: eta {eta[k]}"
        assert 2 <= z[k] <= 6 and c[k] >= z[k], f"{ranks} rank(s), rest state {k}: Z {z[k]}, C {c[k]}"
    return eta


def main():
    binary = sys.argv[1]
    if shutil.which("lmp") is None or shutil.which("mpirun") is None:
        print("skipped: Debian's lammps (lmp) or mpirun is not installed")
        return 77
    with tempfile.TemporaryDirectory() as tmp:
        one = run(binary, 1, os.path.join(tmp, "one.h5"))
        two = run(binary, 2, os.path.join(tmp, "two.h5"))
    for k in range(2):
        assert abs(one[k] - two[k]) < 0.05, f"rest state {k}: eta {one[k]} on one rank, {two[k]} on two"
    print(f"eta on one rank {one}, on two {two}: same rest states, within 0.05")
    return 0


if __name__ == "__main__":
    sys.exit(main())
