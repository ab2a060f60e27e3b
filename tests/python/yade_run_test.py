#!/usr/bin/python3
"""YADE started from a state in motion (validation/peers/yade_run.py --from --keep-velocities).

    /usr/bin/python3 tests/python/yade_run_test.py INTERLOCK_BINARY

The settling restart test (validation/settling.py) relaxes one post-tap state in every code, so
each code must start from the very positions, orientations and velocities the DEM left. Here a
30-grain pile (data/scenes/quick.toml, the law YADE can run: no tangential force, F_n >= 0) is
tapped once by the DEM and cut one step after the tap, in flight; YADE and the DEM then restart
it at the same step, t_c/20, and their kinetic energy per grain and fastest point are compared at
the same step, the first sample of each trace. Exits 77 (skipped) where Debian's yade is missing.

Why the tolerance is 1e-4 relative: over those 20 steps the codes differ only in how they
evaluate the few contacts of a pile in flight (YADE's explicit dashpots, the DEM's implicit ones,
YADE's polygonal cylinder) and in rounding: measured 2026-12-22, 1.4e-10 (kinetic energy) and
6e-10 (fastest point) for this pile; 7e-6 and 1e-9 for the 1000-grain state of
validation/settling.py after 50 steps, where more grains touch. A start that loses what the state
holds fails it by far more, each broken on purpose and watched to fail: the clumps' angular
momentum left at zero (YADE integrates a clump's rotation from it, not from its angular velocity):
kinetic energy 7% low; the member spheres' velocities left at zero: fastest point 6e-4 off; the
velocities dropped: kinetic energy 3e-10 J against 9e-5 J; the velocities given to other grains
than the file's (reversed): kinetic energy 2% low.
"""
import os
import shutil
import subprocess
import sys
import tempfile

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
sys.path.insert(0, os.path.join(ROOT, "validation"))
import runfile  # noqa: E402
import settling  # noqa: E402

SCENE = os.path.join(ROOT, "data", "scenes", "quick.toml")
SETS = ["fill.count=30", "container.radius=0.02", "tapping.taps=1"] + settling.FRICTIONLESS
EVERY = 20  # steps between trace samples: YADE checks its rest criterion every --check-every steps


def sets(*more):
    return sum((["--set", s] for s in SETS + list(more)), [])


def main():
    binary = sys.argv[1]
    if shutil.which("yade") is None:
        print("skipped: Debian's yade is not installed")
        return 77
    plan = runfile.plan(SCENE, SETS + ["integration.dt_fraction=20"], binary=binary)
    with tempfile.TemporaryDirectory() as tmp:
        state = os.path.join(tmp, "state.h5")
        # The fill and one tap, its relaxation cut half a step in: the state right after the tap.
        subprocess.run([binary, "run", SCENE, "--engine", "dem", "--seed", "1", "--no-progress", "-o", state]
                       + sets(f"relax.max_time={0.5 * plan['dt']!r}", "integration.threads=1"),
                       check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        duration = f"relax.max_time={EVERY * plan['dt'] * 1.5!r}"
        yade = os.path.join(tmp, "yade.h5")
        subprocess.run(["yade", "-n", "-j", "1", "-x", os.path.join(ROOT, "validation", "peers", "yade_run.py"), SCENE,
                        yade, "--from", state, "--keep-velocities", "--taps", "0", "--dt-fraction", "20",
                        "--check-every", str(EVERY), "--trace-every", str(EVERY), "--interlock", binary]
                       + sets(duration), check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        trace = np.genfromtxt(yade + ".trace.csv", delimiter=",", names=True)
        dem = os.path.join(tmp, "dem.h5")
        subprocess.run([binary, "run", SCENE, "--engine", "dem", "--from", state, "--keep-velocities", "--taps", "0",
                        "--no-progress", "-o", dem]
                       + sets(duration, "integration.dt_fraction=20", f"output.trajectory_every={EVERY}",
                              "integration.threads=1"),
                       check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        t, ke, fastest = settling.kinetic_trace(dem)
    first = np.atleast_1d(trace)[0]
    assert int(first["step"]) == EVERY, f"YADE's first sample at step {first['step']}, not {EVERY}"
    assert abs(first["time_s"] - t[0]) < 1e-9 * t[0], f"samples at {first['time_s']} s (YADE), {t[0]} s (DEM)"
    for name, theirs, ours in (("kinetic energy per grain", first["ke_per_grain_J"], ke[0]),
                               ("fastest point", first["max_speed_m_per_s"], fastest[0])):
        assert ours > 0.0 and abs(theirs - ours) < 1e-4 * ours, f"{name}: YADE {theirs}, DEM {ours} after {EVERY} steps"
        print(f"{name} after {EVERY} steps: YADE {theirs:.9g}, DEM {ours:.9g} (relative {abs(theirs - ours) / ours:.1e})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
