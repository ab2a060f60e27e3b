#!/usr/bin/env python3
"""Time YADE on an interlock packing, with the paper's law.

Run with YADE's interpreter (Debian package `yade`):

    yade -n -j THREADS -x validation/peers/yade_bench.py PACKING.h5 STEPS

It reads the packing (the last snapshot of an interlock run file): every grain becomes a YADE
clump of its child spheres at the same positions; the container is a cylinder of facets with
a floor. The material is ViscElMat with ks = 0 and cs > 0, i.e. a viscous tangential force
bounded by Coulomb, like the paper's eq. (3) (docs/performance.md). kn and cn of two ViscElMat materials
combine in series, so each material gets twice the pair values. YADE computes clump inertia by
summing the member spheres (overlaps counted twice); that changes the dynamics slightly but not
the cost per step, which is all this script measures. The collider's bounds are enlarged by 0.1
times the smallest sphere radius (YADE's verletDist; its default 0.5 made YADE 1.7-1.8 times
slower per step here, for the same dynamics to rounding: validation/peers/yade_run.py). It
prints one JSON line.
"""
import json
import math
import sys
import time

import os

import numpy as np
from yade import geom, utils  # noqa: F401  (yade's namespace provides O, engines, materials)
from yade.wrapper import *  # noqa: F401,F403

# Under `yade -x` the script is sys.argv[0] (its __file__ is YADE's own).
sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(sys.argv[0])), ".."))
import runfile  # noqa: E402

path, steps = sys.argv[1], int(sys.argv[2])
f = runfile.open_run(path)["file"]
snapshots = sorted(f["snapshots"].keys())
snap = f["snapshots"][snapshots[-1]]
positions = snap["position"][:]
mass = float(f["grain/mass"][0])
dt = float(f.attrs["dt"])
radius = float(f["container/radius"][0])
floor_z = float(f["container/floor_z"][0])
density = mass / float(np.pi * (f["grain"].attrs["diameter"]) ** 3 / 6.0)

# The law's constants from `interlock plan` of the run's own scene (not derived again here).
plan = runfile.plan_of_run(path)
kn, mu, kt = plan["k_n"], plan["friction"] or 0.0, plan["k_t"] or 0.0
gamma_grain = plan["gamma_n_continuum"]  # a central grain pair, m_eff = m/2
# Series combination: each material carries twice the pair value.
material = O.materials.append(ViscElMat(kn=2 * kn, cn=2 * gamma_grain, ks=0.0, cs=2 * kt,
                                        frictionAngle=math.atan(mu), density=density))


# Every grain a clump of its child spheres at their world centres (runfile.children).
child_centres, child_radii, grain_of = runfile.children(snap)
for g in range(len(positions)):
    members = np.flatnonzero(grain_of == g)
    O.bodies.appendClumped([utils.sphere(tuple(child_centres[i]), float(child_radii[i]), material=material) for i in members])

height = float(positions[:, 2].max() + 0.05)
O.bodies.append(geom.facetCylinder(center=(0, 0, floor_z + height / 2), radius=radius, height=height,
                                   segmentsNumber=64, wallMask=6, material=material))

O.engines = [
    ForceResetter(),
    InsertionSortCollider([Bo1_Sphere_Aabb(), Bo1_Facet_Aabb()], verletDist=-0.1),
    InteractionLoop([Ig2_Sphere_Sphere_ScGeom(), Ig2_Facet_Sphere_ScGeom()],
                    [Ip2_ViscElMat_ViscElMat_ViscElPhys()],
                    [Law2_ScGeom_ViscElPhys_Basic()]),
    NewtonIntegrator(gravity=(0, 0, -plan["gravity"]), damping=0.0),
]
O.dt = dt
O.run(200, True)  # warm-up: collider and interactions settle
start = time.perf_counter()
O.run(steps, True)
seconds = time.perf_counter() - start
print(json.dumps({"peer": "yade", "packing": path, "grains": int(len(positions)), "threads": int(O.numThreads),
                  "steps": steps, "ms_per_step": 1e3 * seconds / steps, "dt": dt}))
sys.stdout.flush()
os._exit(0)  # yade would otherwise enter its interactive shell
