#!/usr/bin/python3
"""The pile's angular momentum about the cylinder's axis (validation/settling.py axial_spin, despin).

    /usr/bin/python3 tests/python/axial_spin_test.py INTERLOCK_BINARY

docs/lammps.md names YADE's polygonal cylinder as what keeps its frictionless piles from rest
under section 4's criterion, on the ground that the engines' exact cylinder exerts no torque
about its axis: without a tangential force the floor's force is vertical, the wall's radial and
the grains' forces on one another central, so L_z cannot change. Here a 30-grain pile
(data/scenes/quick.toml) is filled and tapped once by each engine and cut half a step after the
tap, in flight, with that law and with the paper's:
- without a tangential force |L_z| stays below 1e-10 of the scale sum m |r_xy| |v| (measured
  2026-12-25: 1.3e-15 in the DEM, 3.9e-15 in Bullet, the rounding of some 10^4 steps of summed
  forces);
- with the paper's law it is above 1e-3 of it (measured: 1.3e-2 in both), which shows that the
  measure sees a rotation when the walls' tangential forces give one;
- despin takes that rotation out: L_z then below 1e-12 of the scale, each grain's velocity
  changed by exactly -omega z x r and its angular velocity by -omega z, nothing else.
Broken on purpose and watched to fail (2026-12-25): the DEM's cylinder normal turned by 1e-3 rad
about the axis (src/engine/dem/dem_engine.cpp, after contact::wallTouch): its frictionless L_z
rose to 2.9e-5 of the scale; despin's correction of v_x with its sign flipped: L_z left at
1.2e-2 of the scale, as before despin, the velocities 2.5e-2 off the rigid rotation.
"""
import os
import shutil
import subprocess
import sys
import tempfile

import h5py
import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
sys.path.insert(0, os.path.join(ROOT, "validation"))
import runfile  # noqa: E402
import settling  # noqa: E402

SCENE = os.path.join(ROOT, "data", "scenes", "quick.toml")
SETS = ["fill.count=30", "container.radius=0.02", "tapping.taps=1", "integration.threads=1"]


def last_state(path):
    with h5py.File(path, "r") as f:
        g = f["snapshots"][sorted(f["snapshots"])[-1]]
        x, v, w = g["position"][...], g["velocity"][...], g["angular_velocity"][...]
        mass = float(f["grain/mass"][0])
    return x, v, w, mass


def main():
    binary = sys.argv[1]
    failures = []
    plan = runfile.plan(SCENE, SETS, binary=binary)
    with tempfile.TemporaryDirectory() as tmp:
        for engine in ("dem", "bullet"):
            for law, extra in (("no tangential force", settling.FRICTIONLESS), ("the paper's law", [])):
                out = os.path.join(tmp, f"{engine}-{len(extra)}.h5")
                sets = SETS + extra + [f"relax.max_time={0.5 * plan['dt']!r}"]
                subprocess.run([binary, "run", SCENE, "--engine", engine, "--seed", "1", "--no-progress", "-o", out]
                               + sum((["--set", s] for s in sets), []),
                               check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
                x, v, w, mass = last_state(out)
                scale = float((mass * np.hypot(x[:, 0], x[:, 1]) * np.linalg.norm(v, axis=1)).sum())
                lz, omega, _ = settling.axial_spin(out)
                rel = abs(lz) / scale
                print(f"{engine}, {law}: L_z = {lz:.3e} kg m^2/s, {rel:.2e} of the scale {scale:.3e}")
                if extra and not rel < 1e-10:
                    failures.append(f"{engine} without a tangential force: |L_z| is {rel:.2e} of the scale, not below 1e-10")
                if not extra and not rel > 1e-3:
                    failures.append(f"{engine} with the paper's law: |L_z| is {rel:.2e} of the scale, not above 1e-3")
                if not extra:
                    despun = os.path.join(tmp, f"{engine}-despun.h5")
                    shutil.copy(out, despun)
                    settling.despin(despun)
                    x2, v2, w2, _ = last_state(despun)
                    left = abs(settling.axial_spin(despun)[0]) / scale
                    rigid = omega * np.stack([-x[:, 1], x[:, 0], np.zeros(len(x))], axis=1)
                    dv = np.abs(v - v2 - rigid).max() / np.abs(v).max()
                    dw = np.abs(w - w2 - np.array([0.0, 0.0, omega])).max() / max(abs(omega), 1e-300)
                    print(f"{engine}, despun: L_z {left:.2e} of the scale; velocity off the rigid rotation by {dv:.1e}, "
                          f"angular velocity by {dw:.1e} (relative)")
                    if not (left < 1e-12 and dv < 1e-12 and dw < 1e-9 and np.array_equal(x, x2)):
                        failures.append(f"{engine} despun: L_z {left:.2e} of the scale, velocities off by {dv:.1e} and {dw:.1e}")
    for f in failures:
        print("FAILED: " + f)
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
