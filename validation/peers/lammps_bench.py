#!/usr/bin/env python3
"""Time LAMMPS on an interlock packing, with the paper's law, on 1 or more MPI ranks.

    python3 validation/peers/lammps_bench.py PACKING.h5 STEPS RANKS [--interlock BIN] [--keep DIR]

The strongest CPU peer of the benchmark (Debian `lammps`, GRANULAR and RIGID packages). The
packing (the last snapshot of an interlock run file) becomes:
- every grain a `fix rigid/small` body of its child spheres at the same positions, with the
  exact union mass and inertia tensor of the run file loaded through `infile` (LAMMPS would
  otherwise sum the spheres: 0.89x the union's inertia for phi = 0.798, overlaps counted twice);
- `pair_style gran/hooke`: Hookean normal force with a dashpot, a viscous tangential force
  capped by Coulomb, no shear history: the paper's law (eqs. 1-3);
- the cylinder and the floor as `fix wall/gran hooke` (zcylinder, zplane), gravity along -z on
  the child spheres, whose masses are set so that they sum to the grain's (their centroid is
  the grain's centroid by symmetry, so gravity has no torque).

Conversion of the constants (from `interlock plan` of the run's own scene): LAMMPS multiplies
its damping coefficients by the pair's effective mass, m_eff = m/2 for two grains and m for a
grain on a wall, so gamma_n(LAMMPS) = gamma_n / m_eff and gamma_t(LAMMPS) = k_t / m_eff, with
the grain law's gamma_n for the pairs and the wall law's (m_eff = m) for the walls.

Where it is not the same physics or stepping (it does not matter for the cost per step, which
is all this measures): LAMMPS's velocity Verlet with `fix rigid/small`'s Richardson quaternion
update; its dashpots are explicit, with the continuum gamma_n and no impulse window; the
relative velocity of a pair is taken at the contact point of each sphere surface. It prints one
JSON line: {"peer": "lammps", "threads": RANKS, "ms_per_step": ...}.
"""
import argparse
import json
import math
import os
import re
import shutil
import subprocess
import sys
import tempfile

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
import runfile  # noqa: E402

ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
ap.add_argument("packing")
ap.add_argument("steps", type=int)
ap.add_argument("ranks", type=int)
ap.add_argument("--interlock", help="interlock binary (for `interlock plan`)")
ap.add_argument("--keep", help="write the LAMMPS input here and keep it")
ap.add_argument("--check", action="store_true",
                help="instead: check the damping conversion with a head-on collision of two spheres of the "
                     "grain's mass in LAMMPS (restitution against the scene's), print one JSON line")
args = ap.parse_args()

run = runfile.open_run(args.packing)
f = run["file"]
snap = f["snapshots"][sorted(f["snapshots"])[-1]]
centres, radii, grain_of = runfile.children(snap)
positions, orientations = snap["position"][:], snap["orientation"][:]
mass = float(f["grain/mass"][0])
inertia_body = np.array(f["grain/inertia"][:]).reshape(3, 3)  # union's, body frame, about the centroid
radius = float(f["container/radius"][0])
floor_z = float(f["container/floor_z"][0])
plan = runfile.plan_of_run(args.packing, binary=args.interlock)
dt, kn, kt, mu = plan["dt"], plan["k_n"], plan["k_t"] or 0.0, plan["friction"] or 0.0
gamma_pair = plan["gamma_n_continuum"]                          # central pair, m_eff = m/2
gamma_wall = gamma_pair * math.sqrt(2.0)                        # m_eff = m: gamma_n scales as sqrt(m_eff)
g = plan["gravity"]

work = args.keep or tempfile.mkdtemp(prefix="lammps-bench-")
os.makedirs(work, exist_ok=True)


def lammps(script, ranks=1):
    """Run `script` in `work`; the log's text."""
    with open(os.path.join(work, "in.lmp"), "w") as out:
        out.write(script)
    cmd = ["lmp", "-in", "in.lmp", "-log", "log.lammps", "-screen", "none"]
    if ranks > 1:
        cmd = ["mpirun", "--allow-run-as-root", "--oversubscribe", "-np", str(ranks)] + cmd
    env = dict(os.environ, OMP_NUM_THREADS="1", OMPI_MCA_btl_vader_single_copy_mechanism="none")
    done = subprocess.run(cmd, cwd=work, env=env, capture_output=True, text=True)
    path = os.path.join(work, "log.lammps")
    log = open(path).read() if os.path.exists(path) else ""
    if done.returncode != 0:
        sys.stderr.write("lammps_bench: LAMMPS failed (exit %d)\n%s\n%s\n" % (done.returncode, done.stderr[-2000:], log[-3000:]))
        sys.exit(4)
    return log


if args.check:
    # Two spheres of the grain's mass and diameter, head-on at 0.1 m/s each, pair law as below:
    # LAMMPS's m_eff = m/2, so the rebound speed ratio must be the scene's restitution (up to
    # LAMMPS's own stepping of an explicit dashpot at this dt).
    d = float(f["grain"].attrs["diameter"])
    rho = mass / (math.pi * d ** 3 / 6.0)
    v0 = 0.1
    log = lammps(f"""units si
atom_style sphere
atom_modify map array
boundary f f f
comm_modify vel yes
region box block {-3 * d!r} {3 * d!r} {-d!r} {d!r} {-d!r} {d!r}
create_box 1 box
create_atoms 1 single {-0.5 * d - 0.2 * d!r} 0 0
create_atoms 1 single {0.5 * d + 0.2 * d!r} 0 0
set type 1 diameter {d!r}
set type 1 density {rho!r}
velocity all set NULL 0 0
set atom 1 vx {v0!r}
set atom 2 vx {-v0!r}
pair_style gran/hooke {kn!r} 0.0 {gamma_pair / (0.5 * mass)!r} {kt / (0.5 * mass)!r} {mu!r} 1
pair_coeff * *
fix move all nve/sphere
timestep {dt!r}
variable v1 equal vx[1]
variable v2 equal vx[2]
thermo_style custom step v_v1 v_v2
thermo_modify format float %.12g
thermo {int(round(1e-3 / dt))}
run {int(round(0.4 * d / v0 / dt))}
""")
    rows = [line.split() for line in log.splitlines() if re.match(r"^\s*\d+\s+-?[0-9.]", line)]
    v1, v2 = float(rows[-1][1]), float(rows[-1][2])
    e = (v2 - v1) / (2 * v0)
    print(json.dumps({"peer": "lammps", "check": "head-on restitution", "restitution": e,
                      "expected": plan["restitution"], "dt": dt, "contact_time_central": plan["contact_time_central"]}))
    sys.exit(0)
n_children = len(centres)
# Child spheres as atoms; their own mass does not matter (the body's comes from the infile),
# but it must be positive: the union's density over the children.
child_volume = 4.0 / 3.0 * math.pi * radii ** 3
density = mass / child_volume[: len(radii) // len(positions)].sum()
margin = 0.002
top = float(centres[:, 2].max() + radii.max() + 0.05)
with open(os.path.join(work, "packing.data"), "w") as out:
    out.write("interlock packing %s\n\n%d atoms\n1 atom types\n\n" % (args.packing, n_children))
    out.write("%.9g %.9g xlo xhi\n%.9g %.9g ylo yhi\n%.9g %.9g zlo zhi\n\n" %
              (-radius - margin, radius + margin, -radius - margin, radius + margin, floor_z - margin, top))
    out.write("Atoms # hybrid sphere molecular\n\n")
    for i, (c, r, gr) in enumerate(zip(centres, radii, grain_of)):
        out.write("%d 1 %.17g %.17g %.17g %.17g %.17g %d\n" % (i + 1, c[0], c[1], c[2], 2 * r, density, gr + 1))
with open(os.path.join(work, "bodies.txt"), "w") as out:
    out.write("# per body: id mass xcm ycm zcm ixx iyy izz ixy ixz iyz vx vy vz lx ly lz ix iy iz\n%d\n" % len(positions))
    rot = runfile.rotation_matrices(orientations)
    for b, (x, r) in enumerate(zip(positions, rot)):
        i = r @ inertia_body @ r.T  # space frame
        out.write("%d %.17g %.17g %.17g %.17g %.17g %.17g %.17g %.17g %.17g %.17g 0 0 0 0 0 0 0 0 0\n" %
                  (b + 1, mass, x[0], x[1], x[2], i[0, 0], i[1, 1], i[2, 2], i[0, 1], i[0, 2], i[1, 2]))
skin = 0.25 * float(radii.min())
script = f"""units si
atom_style hybrid sphere molecular
boundary f f f
processors 1 1 {args.ranks}
newton off
comm_modify vel yes
read_data packing.data
neighbor {skin!r} bin
neigh_modify delay 0 exclude molecule/intra all
pair_style gran/hooke {kn!r} 0.0 {gamma_pair / (0.5 * mass)!r} {kt / (0.5 * mass)!r} {mu!r} 1
pair_coeff * *
fix gravity all gravity {g!r} vector 0 0 -1
fix floor all wall/gran hooke {kn!r} 0.0 {gamma_wall / mass!r} {kt / mass!r} {mu!r} 1 zplane {floor_z!r} NULL
fix cylinder all wall/gran hooke {kn!r} 0.0 {gamma_wall / mass!r} {kt / mass!r} {mu!r} 1 zcylinder {radius!r}
# after the fixes that add forces: a rigid body sums at each run's setup only those defined before it
fix rigid all rigid/small molecule infile bodies.txt
timestep {dt!r}
thermo_style custom step
thermo 0
run 200
run {args.steps}
"""
log = lammps(script, args.ranks)
loops = re.findall(r"Loop time of ([0-9.eE+-]+) on (\d+) procs for (\d+) steps", log)
seconds, procs, steps = float(loops[-1][0]), int(loops[-1][1]), int(loops[-1][2])
print(json.dumps({"peer": "lammps", "packing": args.packing, "grains": int(len(positions)), "threads": procs,
                  "steps": steps, "ms_per_step": 1e3 * seconds / steps, "dt": dt}))
if not args.keep:
    shutil.rmtree(work, ignore_errors=True)
