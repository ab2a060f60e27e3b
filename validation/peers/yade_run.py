#!/usr/bin/env python3
"""YADE runs the same grains from the same start: a third, independent code for the validation.

Run with YADE's interpreter (Debian package `yade`), one thread:

    yade -n -j 1 -x validation/peers/yade_run.py SCENE OUT.h5 [--seed S] [--taps K] [--set KEY=VALUE ...]
        [--dt-fraction N] [--segments N] [--verlet-dist F] [--check-every N] [--checkpoint-every STEPS]
        [--from RUN.h5 [--keep-velocities]] [--trace-every STEPS]

--from starts from a run file's last rest state instead of the fill's placement (rest state 0 is
that state relaxed, as `interlock run --from`); with --keep-velocities its velocities are kept,
so a state caught in motion (validation/settling.py's post-tap state) relaxes in YADE as in the
engines. --trace-every writes OUT.trace.csv: about every STEPS steps (at the next check of the
rest criterion), the time, the kinetic energy per grain and the fastest point, the columns of
validation/peers/lammps_run.py's trace.

A run stopped at any moment resumes when the same command is given again: every
--checkpoint-every steps of a relaxation, and after each rest state, the script saves YADE's
whole scene (O.save, OUT.h5.ckpt-ITER.yade.gz) and where the protocol stands (OUT.h5.ckpt.json,
replaced atomically and naming the scene file it belongs to); the rest states done are in
OUT.h5.part. A second start with other arguments is refused. Loading a scene is not neutral in
YADE (its collider sorts its bounds afresh, so interactions are created in another order and
forces are summed in another order: measured, a resumed 20-grain run left the uninterrupted one
within its first relaxation). So the run itself loads every checkpoint it saves and goes on from
the loaded scene; the checkpoints fall at fixed steps, and a resumed run equals the
uninterrupted one bit for bit.

What it shares with interlock, and what it does not:
- From interlock (`interlock plan SCENE --json --placement`, the same --set, --seed, --taps): the
  effective scene, the law's constants, the grain's child spheres with the union's exact mass and
  inertia, the container, the tap, the rest criterion, and the fill's initial placement (every
  number to 17 digits, so YADE starts from the very positions and orientations interlock's fill
  starts from).
- YADE's own: contact detection (InsertionSortCollider, sphere-sphere, sphere-facet and
  sphere-wall geometry; the collider's bounds enlarged by --verlet-dist times the smallest
  sphere radius, default 0.1 as interlock's neighbour lists, against YADE's own 0.5: a cost knob
  only, measured on the stored 1000-grain packings at 1.7-1.8x fewer seconds per step, since
  YADE evaluates every pair of overlapping bounds each step, 58,000 at 0.5 against 22,000 at 0.1
  for phi = 0.494; after 3,200 steps the grains' positions at 0.1 and 0.5 agree to 2e-11 m,
  closer than either does to a run at 0.3, i.e. to rounding: the interactions are created in
  another order), the law's evaluation (ViscElMat: a spring and a dashpot in the normal
  direction; ks = 0, cs = k_t in the tangential one), the
  integration of the clumps (NewtonIntegrator), and the moving container.
- Not the same law, measured: with ks = 0 YADE's ViscEl tangential force cs v_t is not bounded by
  Coulomb (its bound acts only on the elastic part, which ks = 0 keeps at zero). The script
  therefore refuses a scene with a tangential force; the comparison runs without one
  (friction.tangential_damping = 0) in every code.
- By construction different (docs/validation.md says so):
  - YADE's ViscEl law never pulls (F_n >= 0), so the scene must set contact.clamp_attractive =
    true (interlock's engines then clamp the same way); the script refuses a scene without it.
  - The cylinder is a polygon of `--segments` facets (default 128) whose faces touch the true
    radius; the floor is an exact plane (a YADE Wall). Off a face's mid-line its normal is not
    radial, so without a tangential force the polygon turns the pile about the axis, which the
    engines' exact cylinder never does; finer facets do not remove that (docs/lammps.md, the
    facet test: 1024 facets cost 1.6 times the time of 128 and settle no faster per tap).
  - YADE's dashpots are explicit: even without a tangential force its normal dashpots alone make
    a resting pile unstable at interlock's default t_c/10 (validation/step_stability.py
    data/packings/settled-phi0.798-n1000.h5 --n 10 20 --tangential-damping 0: growth 1.51 per step
    at t_c/10, 1.0003 at t_c/20), so YADE steps at t_c/20 (--dt-fraction).
  - The rest criterion (interlock's, from the plan) is checked every --check-every steps, not
    every step: a rest state can end up to that many steps later.
  - The container moves by YADE's HarmonicMotionEngine (velocity set each step, position
    integrated); after each tap it is put back exactly where it started.
- Z and C are counted from YADE's interactions (real, with a positive penetration depth); the
  normal force of each grain-grain contact is YADE's. The file is written in interlock's layout
  (docs/output.md) with a snapshot at every rest state, then `interlock measure OUT.h5` adds
  interlock's definitions of η, η_bulk, μr and λ, so that `interlock analyze` and the report read
  it like any run.

Clumps: YADE sums the member spheres' masses and inertias (overlaps counted more than once);
here each clump's mass and inertia are then set to the union's exact values from the plan. That
needs an isotropic inertia and a union whose centroid is the summed spheres' centroid: true for
every grain of this family (the arms are placed symmetrically); the script checks both.
"""
import argparse
import json
import math
import os
import subprocess
import sys
import time
import tomllib

import h5py
import numpy as np
from yade import geom, utils  # noqa: F401
from yade.wrapper import *  # noqa: F401,F403

# Under `yade -x` the script is sys.argv[0] (its __file__ is YADE's own).
sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(sys.argv[0])), ".."))
import runfile  # noqa: E402


def arguments():
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("scene")
    p.add_argument("output")
    p.add_argument("--seed", type=int)
    p.add_argument("--taps", type=int)
    p.add_argument("--set", action="append", default=[], dest="sets")
    p.add_argument("--dt-fraction", type=float, default=20.0, help="dt = t_c / N (t_c of the plan's m_min)")
    p.add_argument("--segments", type=int, default=128, help="facets around the cylinder")
    p.add_argument("--verlet-dist", type=float, default=0.1,
                   help="the collider's bound enlargement in smallest sphere radii (YADE's verletDist; cost only)")
    p.add_argument("--check-every", type=int, default=50, help="steps between checks of the rest criterion")
    p.add_argument("--checkpoint-every", type=int, default=50000,
                   help="steps between checkpoints within a relaxation (and one after each rest state)")
    p.add_argument("--from", dest="start", help="start from this run file's last rest state")
    p.add_argument("--keep-velocities", action="store_true",
                   help="with --from: that state in motion, relaxed to rest as rest state 0")
    p.add_argument("--trace-every", type=int,
                   help="write OUT.trace.csv: time, kinetic energy per grain and fastest point every this many steps")
    p.add_argument("--allow-unbounded-tangential", action="store_true",
                   help="run a scene with a tangential force although YADE's is not Coulomb-bounded")
    p.add_argument("--interlock", default=runfile.BIN)
    a = p.parse_args(sys.argv[1:])
    if not a.verlet_dist > 0.0:
        p.error(f"--verlet-dist {a.verlet_dist}: must be positive (smallest sphere radii)")
    if a.keep_velocities and not a.start:
        p.error("--keep-velocities needs --from (the state whose velocities are kept)")
    if a.trace_every is not None and a.trace_every < 1:
        p.error(f"--trace-every {a.trace_every}: must be at least 1 step")
    return a


def fail(message):
    sys.stderr.write("yade_run.py: " + message + "\n")
    sys.stderr.flush()
    os._exit(2)


def quat_matrix(q):
    return runfile.rotation_matrices(np.array(q))[0]


class Run:
    def __init__(self, a):
        self.a = a
        self.plan = plan = runfile.plan(a.scene, a.sets, binary=a.interlock, placement=True, seed=a.seed, taps=a.taps)
        if not plan["clamp_attractive"]:
            fail(f"{a.scene}: YADE's ViscEl law never pulls; run with --set contact.clamp_attractive=true "
                 "(interlock's engines then use the same clamped law)")
        # The tangential model (interlock plan's contact_models; a plan without it is eq. (3)'s).
        tangential = (plan.get("contact_models") or {}).get("tangential") or {}
        self.spring = tangential.get("model") == "spring"
        if self.spring and tangential.get("damping", 0.0) > 0.0:
            fail(f"{a.scene}: [friction] damping > 0: YADE's ViscEl spring takes its tangential dashpot without a "
                 "Coulomb bound on it; run the spring with damping = 0 (ks > 0, cs = 0: the spring with Coulomb slip)")
        if not self.spring and (plan["k_t"] or 0.0) > 0.0 and (plan["friction"] or 0.0) > 0.0 and not a.allow_unbounded_tangential:
            fail(f"{a.scene}: YADE's ViscEl law does not bound its viscous tangential force by Coulomb when ks = 0 "
                 "(measured: a sphere launched at 1 m/s on the floor rolls without slipping within 0.01 s, where "
                 "interlock's bounded force takes 0.073 s), so it cannot run the paper's tangential law: run with "
                 "--set friction.tangential_damping=0 (no tangential force in any code), or pass "
                 "--allow-unbounded-tangential to run YADE's own law anyway")
        if plan["container"] is None or plan["container"]["lid_z"] is not None:
            fail(f"{a.scene}: needs a [container] without a lid")
        if "fill" not in plan["effects"]:
            fail(f"{a.scene}: needs a [fill] (the protocol: fill, then taps)")
        if tomllib.loads(plan["scene_text"]).get("fill", {}).get("batch_height", 0.0) > 0.0:
            fail(f"{a.scene}: [fill] batch_height: the slab pour is interlock's own protocol; this script pours "
                 "the column at once")
        inertia = np.array(plan["inertia"])
        moments = np.linalg.eigvalsh(inertia)
        if moments.max() - moments.min() > 1e-9 * moments.max():
            fail("the grain's inertia is not isotropic; this script sets the clump's moments only for isotropic grains")
        self.mass, self.moment = plan["mass"], float(moments.mean())
        self.centres = np.array(plan["child_centers"])
        self.radii = np.array(plan["child_radii"])
        summed = (self.centres * self.radii[:, None] ** 3).sum(0) / (self.radii ** 3).sum()
        if np.linalg.norm(summed) > 1e-9 * plan["diameter"]:
            fail("the summed spheres' centroid is not the union's: YADE's clump origin would differ")
        self.dt = plan["contact_time"] / a.dt_fraction
        self.velocities = None
        if a.start:
            self.start_from(a.start)
        self.gravity = plan["gravity"] if "gravity" in plan["effects"] else 0.0
        self.weight = self.mass * plan["gravity"]
        self.taps = plan["taps"] if "tapping" in plan["effects"] else 0
        self.build()
        self.record = {"taps": {}, "snapshots": [], "forces": []}
        self.wall_start = time.perf_counter()

    def start_from(self, path):
        """The run file's last rest state as the start: its positions and orientations replace the
        fill's placement (grains in the file's grain_id order), and with --keep-velocities its
        velocities are kept. The file's grain must be this scene's."""
        with h5py.File(path, "r") as f:
            centres, radii = f["grain/child_centers"][...], f["grain/child_radii"][...]
            if centres.shape != self.centres.shape or np.abs(centres - self.centres).max() > 1e-12 * self.plan["diameter"] \
                    or np.abs(radii - self.radii).max() > 1e-12 * self.plan["diameter"]:
                fail(f"--from {path}: its grain is not this scene's (child spheres differ)")
            names = sorted(f["snapshots"])
            if not names:
                fail(f"--from {path}: no rest state to start from")
            g = f["snapshots"][names[-1]]
            order = np.argsort(g["grain_id"][...])
            state = {key: g[key][...][order] for key in ("position", "orientation", "velocity", "angular_velocity")}
        if len(state["position"]) != len(self.plan["placement"]["position"]):
            fail(f"--from {path}: {len(state['position'])} grains, the scene has {len(self.plan['placement']['position'])}")
        self.plan["placement"] = {"position": state["position"].tolist(), "orientation": state["orientation"].tolist()}
        if self.a.keep_velocities:
            self.velocities = (state["velocity"], state["angular_velocity"])

    def build(self):
        plan, a = self.plan, self.a
        k_n, k_t, mu = plan["k_n"], plan["k_t"] or 0.0, plan["friction"] or 0.0
        # The Cundall-Strack spring ([friction] model = "spring"): ViscElMat's ks > 0 and cs = 0 is
        # that spring with Coulomb slip (its shear displacement turned with the contact, as
        # interlock's); in series like kn, so each material carries 2 k_s, the walls too (a
        # grain-wall pair then gets k_s, as in interlock's wall law).
        k_s = (plan["contact_models"]["tangential"]["stiffness"] if self.spring else 0.0)
        if self.spring:
            k_t = 0.0
        gamma_pair, gamma_wall = plan["gamma_n_continuum"], plan["gamma_n_wall_continuum"]
        # ViscElMat combines two materials in series (x1 x2 / (x1 + x2), measured: the pair's kn
        # and cn come out as one half of equal materials'): the grains' material carries twice
        # the pair values; the walls' is chosen so that a grain-wall pair gets the wall law of
        # interlock (m_eff = m: gamma_n of the wall, the grains' k_n, and k_t, mu if the walls
        # are frictional).
        density = self.mass / (math.pi * plan["diameter"] ** 3 / 6.0)  # members' masses are replaced below
        grain = O.materials.append(ViscElMat(kn=2 * k_n, cn=2 * gamma_pair, ks=2 * k_s, cs=2 * k_t,
                                             frictionAngle=math.atan(mu), density=density))
        frictional = plan["frictional_walls"] and (k_t > 0 or k_s > 0)
        wall_cn = 1.0 / (1.0 / gamma_wall - 1.0 / (2 * gamma_pair))
        wall = O.materials.append(ViscElMat(kn=2 * k_n, cn=wall_cn, ks=2 * k_s if frictional else 0.0,
                                            cs=2 * k_t if frictional else 0.0,
                                            frictionAngle=math.atan(mu) if frictional else 0.0, density=density))
        self.grain_of = {}
        self.clumps = []
        self.ori0 = []  # YADE's clump orientation at the start (its own principal frame)
        start = plan["placement"]
        for g, (x, q) in enumerate(zip(start["position"], start["orientation"])):
            world = np.array(x) + self.centres @ quat_matrix(q).T
            spheres = [utils.sphere(tuple(map(float, c)), float(r), material=grain) for c, r in zip(world, self.radii)]
            cid, members = O.bodies.appendClumped(spheres)
            state = O.bodies[cid].state
            if np.linalg.norm(np.array(state.pos) - np.array(x)) > 1e-9 * plan["diameter"]:
                fail(f"grain {g}: YADE put the clump at {tuple(state.pos)}, not at its centroid {tuple(x)}")
            state.mass = self.mass
            state.inertia = Vector3(self.moment, self.moment, self.moment)
            if self.velocities is not None:  # the clump and its members (the first step's dashpots read theirs)
                v, w = (Vector3(*map(float, u[g])) for u in self.velocities)
                # A clump's rotation is integrated from its angular momentum (world frame), not angVel.
                state.vel, state.angVel, state.angMom = v, w, w * self.moment
                for m in members:
                    member = O.bodies[m].state
                    member.vel, member.angVel = v + w.cross(member.pos - state.pos), w
            self.clumps.append(cid)
            self.ori0.append(state.ori)
            for m in members:
                self.grain_of[m] = g
        self.q0 = [Quaternion(q[0], q[1], q[2], q[3]) for q in start["orientation"]]
        c = plan["container"]
        top = max(p[2] for p in start["position"]) + 2 * plan["diameter"]
        height = top - c["floor_z"]
        n = a.segments
        cylinder = geom.facetCylinder(center=(0, 0, c["floor_z"] + height / 2), radius=c["radius"] / math.cos(math.pi / n),
                                      height=height, segmentsNumber=n, wallMask=4, material=wall)
        self.container = list(O.bodies.append(cylinder))
        self.container.append(O.bodies.append(utils.wall(position=c["floor_z"], axis=2, sense=1, material=wall)))
        self.container_home = [Vector3(O.bodies[i].state.pos) for i in self.container]
        O.engines = [
            ForceResetter(),
            InsertionSortCollider([Bo1_Sphere_Aabb(), Bo1_Facet_Aabb(), Bo1_Wall_Aabb()], verletDist=-a.verlet_dist),
            InteractionLoop([Ig2_Sphere_Sphere_ScGeom(), Ig2_Facet_Sphere_ScGeom(), Ig2_Wall_Sphere_ScGeom()],
                            [Ip2_ViscElMat_ViscElMat_ViscElPhys()], [Law2_ScGeom_ViscElPhys_Basic()]),
            HarmonicMotionEngine(ids=self.container, A=Vector3(0, 0, 0), f=Vector3(0, 0, 0), dead=True, label="drive"),
            NewtonIntegrator(gravity=(0, 0, -self.gravity), damping=0.0, label="newton"),
        ]
        O.dt = self.dt

    def kinetic(self):
        energy, fastest = 0.0, 0.0
        reach = self.plan["bounding_radius"]
        self.fastest_id = self.clumps[0]
        for cid in self.clumps:
            s = O.bodies[cid].state
            v, w = s.vel.norm(), s.angVel.norm()
            energy += 0.5 * self.mass * v * v + 0.5 * self.moment * w * w
            if v + w * reach > fastest:
                fastest, self.fastest_id = v + w * reach, cid
        return energy / len(self.clumps), fastest

    def where(self, cid):
        """Where a grain is: its centre's gap to the wall (r_wall - r - r_b) and its height above the floor (mm)."""
        x, c = O.bodies[cid].state.pos, self.plan["container"]
        gap = c["radius"] - math.hypot(x[0], x[1]) - self.plan["bounding_radius"]
        return f"{gap * 1e3:.2f} mm from the wall, {(x[2] - c['floor_z']) * 1e3:.1f} mm up"

    def wall_rotation(self):
        """The pile's angular momentum about the cylinder's axis, as the speed at the wall (m/s) of
        the rigid rotation that carries it (validation/settling.py axial_spin; the clumps' inertia
        is isotropic here, as YADE integrates them)."""
        lz = iz = 0.0
        for cid in self.clumps:
            s = O.bodies[cid].state
            x, v = s.pos, s.vel
            lz += self.mass * (x[0] * v[1] - x[1] * v[0]) + self.moment * s.angVel[2]
            iz += self.mass * (x[0] ** 2 + x[1] ** 2) + self.moment
        return lz / iz * self.plan["container"]["radius"] if iz > 0 else 0.0

    def relax(self, tap, cursor=None):
        """interlock's criterion (docs/physics.md), checked every --check-every steps; `cursor`
        continues a relaxation saved by a checkpoint (its start, rest_since and fastest)."""
        r = self.plan["relax"]
        start, rest_since, fastest = (O.time, None, 0.0) if cursor is None else cursor
        printed = time.perf_counter()
        while O.time - start < r["max_time"]:
            if O.iter - self.saved_iter >= self.a.checkpoint_every:
                self.checkpoint(tap, "relax", (start, rest_since, fastest))
            steps(self.a.check_every)
            energy, speed = self.kinetic()
            if self.a.trace_every and O.iter >= self.next_trace:
                self.next_trace = O.iter + self.a.trace_every
                self.trace.write(f"{O.iter},{O.time:.9g},{energy:.9g},{speed:.9g}\n")
            if time.perf_counter() - printed >= 60.0:  # a long relaxation reports once a minute
                printed = time.perf_counter()
                sys.stderr.write(f"  relaxing: t = {O.time:.3f} s  steps {O.iter}  kinetic energy {energy:.2e} J per grain"
                                 f"  fastest point {speed:.3f} m/s (its grain {self.where(self.fastest_id)})"
                                 f"  rotation at the wall {self.wall_rotation() * 1e3:+.3f} mm/s"
                                 f"  wall {printed - self.wall_start:.0f} s\n")
                sys.stderr.flush()
            if not (math.isfinite(energy) and math.isfinite(speed)):
                fail(f"non-finite state at t = {O.time} s")
            fastest = max(fastest, speed)
            if energy < r["kinetic_energy"] and speed < r["max_speed"]:
                rest_since = O.time if rest_since is None else rest_since
                if O.time - rest_since >= r["min_duration"]:
                    return O.time - start, True, fastest
            else:
                rest_since = None
        return O.time - start, False, fastest

    def tap(self):
        """One period of z = A sin(w (t - t0)): HarmonicMotionEngine sets v = -A w sin(w t + fi)."""
        self.tap_index += 1
        omega, amplitude = self.plan["tap_omega"], self.plan["tap_amplitude"]
        drive = [e for e in O.engines if e.label == "drive"][0]
        drive.A = Vector3(0, 0, amplitude)
        drive.f = Vector3(0, 0, omega / (2 * math.pi))
        drive.fi = Vector3(0, 0, -math.pi / 2 - omega * O.time)
        drive.dead = False
        steps(round(2 * math.pi / omega / self.dt))  # one period, a whole number of YADE's steps
        drive.dead = True
        for i, home in zip(self.container, self.container_home):
            O.bodies[i].state.vel = Vector3(0, 0, 0)
            O.bodies[i].state.pos = home
        return self.relax(self.tap_index)

    def rest_state(self, tap, relax):
        n = len(self.clumps)
        contacts, neighbours = np.zeros(n, dtype=np.int32), [set() for _ in range(n)]
        walls, forces = 0, []
        for i in O.interactions:
            if not i.isReal or not i.geom.penetrationDepth > 0.0:
                continue
            a, b = self.grain_of.get(i.id1), self.grain_of.get(i.id2)
            if a is not None and b is not None:
                contacts[a] += 1
                contacts[b] += 1
                neighbours[a].add(b)
                neighbours[b].add(a)
                forces.append(i.phys.normalForce.norm() / self.weight)
            else:
                walls += 1
        z = np.array([len(s) for s in neighbours], dtype=np.int32)
        pos, ori, vel, ang = [], [], [], []
        for cid, start_yade, start in zip(self.clumps, self.ori0, self.q0):
            s = O.bodies[cid].state
            q = s.ori * start_yade.conjugate() * start  # interlock's body frame, body to world
            pos.append(tuple(s.pos))
            qw, qx, qy, qz = q[3], q[0], q[1], q[2]  # minieigen: coefficients x, y, z, w; its constructor takes w, x, y, z
            ori.append((qw, qx, qy, qz) if qw >= 0 else (-qw, -qx, -qy, -qz))
            vel.append(tuple(s.vel))
            ang.append(tuple(s.angVel))
        duration, at_rest, fastest = relax
        row = {"relax_time": duration, "relax_reached_rest": 1.0 if at_rest else 0.0, "relax_max_speed": fastest,
               "time": O.time, "steps": float(O.iter), "wall_seconds": time.perf_counter() - self.wall_start,
               "Z": z.mean(), "C": contacts.mean(), "rattler_fraction": float((contacts == 0).mean()),
               "wall_contacts": walls / n}
        for key, value in row.items():
            self.record["taps"].setdefault(key, []).append(float(value))
        self.record["snapshots"].append(dict(tap=tap, position=np.array(pos), orientation=np.array(ori),
                                             velocity=np.array(vel), angular_velocity=np.array(ang),
                                             contacts=contacts, neighbours=z, forces=np.array(forces)))
        sys.stderr.write(f"  tap {tap}/{self.taps}  t = {O.time:.3f} s  steps {O.iter}  wall {row['wall_seconds']:.0f} s"
                         f"  Z {row['Z']:.3f}  C {row['C']:.3f}{'' if at_rest else '  (not at rest)'}\n")
        sys.stderr.flush()

    def write(self, path, complete):
        version = subprocess.run([self.a.interlock, "--version"], capture_output=True, text=True).stdout.strip()
        runfile.write_peer_run(
            path, self.plan, "yade",
            f"yade {yade_version()}, validation/peers/yade_run.py (verlet_dist {self.a.verlet_dist:g}), constants from {version}",
            self.dt, self.record["taps"], self.record["snapshots"], self.centres, self.radii, self.mass, self.a.scene,
            "\n".join(self.a.sets + ([f"run.seed={self.a.seed}"] if self.a.seed is not None else [])), complete)

    # --- checkpoints -------------------------------------------------------------------------
    def identity(self):
        """What a checkpoint must match to be resumed by this command."""
        a = self.a
        return {"scene": os.path.abspath(a.scene), "scene_text": self.plan["scene_text"], "seed": a.seed,
                "taps": a.taps, "sets": a.sets, "dt_fraction": a.dt_fraction, "segments": a.segments,
                "from": os.path.abspath(a.start) if a.start else None, "keep_velocities": a.keep_velocities,
                "trace_every": a.trace_every,
                "verlet_dist": a.verlet_dist,
                "check_every": a.check_every, "checkpoint_every": a.checkpoint_every}

    def checkpoint(self, tap, phase, cursor=None):
        """The scene (O.save) and where the protocol stands: `phase` "relax" (within the
        relaxation after tap `tap`, cursor = (start, rest_since, fastest)) or "done" (tap `tap`'s
        rest state recorded). The JSON is replaced last, so it always names a complete scene.
        The scene is then loaded back, so that the run goes on exactly as a resumed one would."""
        out = self.a.output
        state = f"{out}.ckpt-{O.iter}.yade.gz"
        O.save(state)
        O.load(state)
        self.saved_iter = O.iter
        info = {"identity": self.identity(), "state": os.path.basename(state), "tap": tap, "phase": phase,
                "cursor": list(cursor) if cursor else None, "rest_states": len(self.record["snapshots"]),
                "wall_seconds": time.perf_counter() - self.wall_start, "iter": O.iter}
        tmp = out + ".ckpt.json.tmp"
        with open(tmp, "w") as f:
            json.dump(info, f)
        os.replace(tmp, out + ".ckpt.json")
        self.remove_checkpoints(keep=os.path.basename(state))  # earlier scenes of this run

    def remove_checkpoints(self, keep=None):
        """Every checkpoint file of this run; with `keep`, only the saved scenes other than it."""
        out = self.a.output
        folder = os.path.dirname(os.path.abspath(out))
        for name in os.listdir(folder):
            if name.startswith(os.path.basename(out) + ".ckpt") and name != keep and (
                    keep is None or name.startswith(os.path.basename(out) + ".ckpt-")):
                os.remove(os.path.join(folder, name))

    def resume(self):
        """The checkpoint of this run, loaded, or None (a fresh start)."""
        out = self.a.output
        path = out + ".ckpt.json"
        if not os.path.exists(path):
            return None
        info = json.load(open(path))
        if info["identity"] != self.identity():
            fail(f"{path}: a checkpoint of another command (scene, seed, taps, --set or step differ); remove "
                 f"{out}.ckpt.json, {out}.ckpt-*.yade.gz and {out}.part to start afresh")
        O.load(os.path.join(os.path.dirname(os.path.abspath(out)), info["state"]))
        if O.iter != info["iter"]:
            fail(f"{path}: the saved scene is at step {O.iter}, the checkpoint says {info['iter']}")
        self.saved_iter = O.iter
        self.read_record(out + ".part", info["rest_states"])
        self.wall_start = time.perf_counter() - info["wall_seconds"]
        sys.stderr.write(f"  resumed: tap {info['tap']} ({info['phase']}), t = {O.time:.3f} s, steps {O.iter}\n")
        return info

    def read_record(self, part, rest_states):
        """The first `rest_states` rest states of the partial file, as self.record."""
        self.record = {"taps": {}, "snapshots": [], "forces": []}
        if rest_states == 0:
            return
        with h5py.File(part, "r") as f:
            for key in f["taps"]:
                self.record["taps"][key] = [float(v) for v in f["taps"][key][:rest_states]]
            names = sorted(f["snapshots"])[:rest_states]
            for name in names:
                g = f["snapshots"][name]
                self.record["snapshots"].append(dict(
                    tap=int(name), position=g["position"][()], orientation=g["orientation"][()],
                    velocity=g["velocity"][()], angular_velocity=g["angular_velocity"][()],
                    contacts=g["contacts"][()], neighbours=g["neighbours"][()],
                    forces=f[f"forces/{name}/normal_over_mg"][()]))
        if len(self.record["snapshots"]) != rest_states:
            fail(f"{part}: holds {len(self.record['snapshots'])} rest states, the checkpoint says {rest_states}")

    def run(self):
        out = self.a.output
        part = out + ".part"
        self.saved_iter = 0
        info = self.resume()
        self.tap_index = 0
        self.next_trace = 0
        if self.a.trace_every:
            self.trace = self.open_trace(info)
        if info is None or (info["phase"] == "relax" and info["tap"] == 0):
            self.rest_state(0, self.relax(0, info["cursor"] if info else None))
            self.write(part, False)
            self.checkpoint(0, "done")
            first = 1
        elif info["phase"] == "relax":  # within the relaxation after tap info["tap"]
            self.tap_index = info["tap"]
            self.rest_state(self.tap_index, self.relax(self.tap_index, info["cursor"]))
            self.write(part, False)
            self.checkpoint(self.tap_index, "done")
            first = self.tap_index + 1
        else:
            self.tap_index = info["tap"]
            first = self.tap_index + 1
        for tap in range(first, self.taps + 1):
            self.rest_state(tap, self.tap())
            self.write(part, False)
            self.checkpoint(tap, "done")
        self.write(part, True)
        subprocess.run([self.a.interlock, "measure", part], check=True, stdout=sys.stderr)
        os.replace(part, out)
        self.remove_checkpoints()

    def open_trace(self, info):
        """OUT.trace.csv, header written afresh; a resumed run keeps the rows up to its checkpoint's
        step and goes on from there."""
        path = self.a.output + ".trace.csv"
        header = ",".join(runfile.TRACE_COLUMNS) + "\n"
        rows = []
        if info is not None and os.path.exists(path):
            rows = [line for line in open(path).readlines()[1:] if int(line.split(",")[0]) <= info["iter"]]
        with open(path + ".tmp", "w") as f:
            f.write(header + "".join(rows))
        os.replace(path + ".tmp", path)
        if rows:
            self.next_trace = int(rows[-1].split(",")[0]) + self.a.trace_every
        return open(path, "a", buffering=1)


def steps(n):
    """n steps; O.step() in a loop (O.run(n, True) waits by polling, ~40 ms per call measured)."""
    for _ in range(n):
        O.step()


def yade_version():
    try:
        import yade.config
        return yade.config.version
    except Exception:  # noqa: BLE001  (the version string is informative only)
        return "unknown"


if __name__ == "__main__":
    args = arguments()
    O.numThreads  # noqa: B018  (one thread: `yade -j 1`)
    try:
        Run(args).run()
    except subprocess.CalledProcessError as e:
        fail(f"{' '.join(e.cmd)} failed (exit {e.returncode})")
    sys.stdout.flush()
    os._exit(0)  # yade would otherwise enter its interactive shell
