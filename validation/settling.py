#!/usr/bin/python3
"""Where the settling differs: one post-tap state relaxed by each code at several steps.

    /usr/bin/python3 validation/settling.py [--state phi0.798] [--codes dem bullet dem-explicit lammps]
                                            [--jobs 1] [--replicas K] [--report-only]

The codes part on how long a pile takes to come to rest after a tap (docs/validation.md,
sections 4 and 5). This tells a numerical cause from a physical one: the same state, the grains'
positions, orientations and velocities right after a tap, is relaxed to the scene's rest
criterion by each code at each of its steps, and the codes are compared on the time to rest and
on the kinetic energy's decay.

The states (STATES below), each a packing at rest tapped once by the DEM (data/scenes/paper.toml,
the tap's last step then one more: relax.max_time of half a step), kept in data/settling/ with its
velocities (`interlock run --from ... --keep-velocities` restarts it; LAMMPS gets each body's
velocity and angular momentum, `interlock export lammps --keep-velocities`):
- `phi0.798`: data/packings/settled-phi0.798-n1000.h5 (1000 grains, the paper's law), every code;
- `phi0.798-n200-frictionless`: 200 grains in a 6 D cylinder with the law YADE can run (below),
  the fill and taps of docs/validation.md section 4, where YADE's piles took 1.25-1.40 s per tap
  to settle against the engines' 0.79-0.91 s; the DEM's fill of seed 1 under that law is the
  packing. The frictionless codes only: a 1000-grain pile under that law does not come to rest
  within 2 s at any step, so only this smaller one can compare times to rest;
- `phi0.798-n200-frictionless-strict`: the same post-tap state relaxed to section 4's own rest
  criterion (0.001 m/s for 0.05 s, SECTION4_REST), under which that gap was measured;
- `phi0.798-n200-frictionless-yade-tap`: the same packing tapped once by YADE instead (its
  container of moving facets, at its step t_c/20), relaxed by the DEM and YADE: whether what
  differs is YADE's relaxation or the state its tap leaves;
- `phi0.798-n200-frictionless-yade-tap-strict`: that YADE tap relaxed to section 4's criterion;
  its tap replicas and `-strict`'s, each relaxed by the DEM, compare the two tappers under the
  criterion where the gap was measured;
- `phi0.798-n200-frictionless-yade-tap-strict-despun`: the same YADE taps with the pile's rigid
  rotation about the cylinder's axis taken out (despin: L_z = 0), relaxed by the DEM: without a
  tangential force nothing in the engines' exact cylinder can stop that rotation (axial_spin);
- `phi0.798-n200-frictionless-dem-tap-n20`: the same packing tapped by the DEM at YADE's step
  t_c/20 (the others' DEM taps are at the shipped t_c/10): whether a state that settles longer
  comes from YADE's tap or from the step of the tap.
Then, at dt = t_c/n:
- `dem`, `bullet`: the engines as shipped (implicit dashpots), n = 10, 20, 40;
- `dem-explicit`: the DEM with LAMMPS's dashpots (explicit, the continuum gamma_n), n = 10, 20, 40;
- `lammps`: the exported deck (validation/peers/lammps_run.py), n = 20, 40, 80;
- `yade`: YADE (validation/peers/yade_run.py --from --keep-velocities), n = 20, 40, 80, without a
  tangential force (YADE cannot bound a viscous one by Coulomb) and with the clamped normal law:
  the law of docs/validation.md section 4, whose YADE piles took longer to settle than the engines';
  on the 1000-grain state at t_c/20 only: YADE takes about 75 steps a second there, so a 2 s
  relaxation costs 2.6 core-hours at t_c/20 and 5 at t_c/40, and this law's 1000-grain piles do
  not come to rest within 2 s at any step of the DEM; YADE's steps are compared on the 200-grain
  states, which do;
- `dem-frictionless`, `bullet-frictionless`: the engines with that same law, n = 10, 20, 40,
  YADE's counterparts.
The kinetic energy per grain and the fastest point every 2 ms of simulated time: the engines from
their trajectory (`output.trajectory_every`; the fastest point |v| + |omega| r_bound), LAMMPS from
its thermo output (each child's |v| + |omega| r), YADE at its checks of the rest criterion (every
50 steps, the first past each 2 ms).

The control (--replicas K): the same code at the same n relaxed K more times with n changed by
0.0001 k (dt_fraction n + 0.0001 k, k = 1..K: at most 5 parts in 10^5 of dt), far below any
truncation error the step study resolves. Its spread of the time to rest is what the time to rest does
without any change of physics or numerics that matters; a difference between codes or steps
smaller than it says nothing about them. Each run leaves a summary in data/settling/
(committed; the run files stay in out/settling/, a stopped YADE relaxation's checkpoint is parked
in data/settling/unfinished/ by --park and resumed from there); the report goes to docs/lammps.md between the
markers each state owns, with the decay curves in docs/settling.png (phi0.798) and
docs/settling-STATE.png.
"""
import argparse
import concurrent.futures
import json
import os
import re
import shutil
import subprocess
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import runfile  # noqa: E402
from runfile import BIN, ROOT  # noqa: E402

SCENE = os.path.join(ROOT, "data", "scenes", "paper.toml")
DATA = os.path.join(ROOT, "data", "settling")
RUNS = os.path.join(ROOT, "out", "settling")
# A stopped YADE relaxation's checkpoint (its .ckpt.json, the scene it names, its trace), parked
# by --park to be committed, so that a new machine resumes it (YADE's relaxations run for hours).
PARKED = os.path.join(DATA, "unfinished")
DOC = os.path.join(ROOT, "docs", "lammps.md")
# The law YADE can run (docs/validation.md section 4): no tangential force, F_n >= 0.
FRICTIONLESS = ["contact.clamp_attractive=true", "friction.tangential_damping=0"]
# The rest criterion of section 4's 200-grain taps (validation/Snakefile THREE_REST), under which
# YADE's piles took 1.25-1.40 s per tap against the engines' 0.79-0.91 s.
SECTION4_REST = ["relax.max_speed=0.001", "relax.min_duration=0.05"]
CODES = {"dem": dict(engine="dem", sets=[], steps=[10, 20, 40]),
         "bullet": dict(engine="bullet", sets=[], steps=[10, 20, 40]),
         "dem-explicit": dict(engine="dem", sets=["contact.implicit_dashpots=false", "contact.damping_for_step=false"],
                              steps=[10, 20, 40]),
         "lammps": dict(engine="lammps", sets=[], steps=[20, 40, 80]),
         "dem-frictionless": dict(engine="dem", sets=FRICTIONLESS, steps=[10, 20, 40]),
         "bullet-frictionless": dict(engine="bullet", sets=FRICTIONLESS, steps=[10, 20, 40]),
         "yade": dict(engine="yade", sets=FRICTIONLESS, steps=[20, 40, 80])}
SAMPLE = 0.002  # s of simulated time between samples of the kinetic energy
PLACES = ["wall", "surface", "floor", "interior"]  # where the fastest grain of a tail is (last_movers)
# Each state: its scene overrides, the packing it is tapped from (None: the DEM's fill of seed 1
# with the state's overrides), its tapper ((code, n); default the DEM at the scene's step), its
# codes and their steps, the control's runs (the shipped step of the engines, the step LAMMPS's
# study chose, YADE's step of section 4) and how many replicas each gets, how many times the tap
# is made again (tap_replicas; each such state relaxed by the first control run), whether the
# tapper's rotation about the axis is taken out of the state (despin), and where its report
# goes. `--all` runs all of it.
STATES = {
    "phi0.798": dict(phi="0.798", sets=[], packing=os.path.join(ROOT, "data", "packings", "settled-phi0.798-n1000.h5"),
                     codes=["dem", "bullet", "dem-explicit", "lammps", "dem-frictionless", "yade"],
                     control=[("dem", 10), ("dem", 20), ("bullet", 10), ("lammps", 40)], replicas=5, tap_replicas=0,
                     steps={"yade": [20]}, figure="settling.png", title="1000 grains"),
    "phi0.798-n200-frictionless": dict(
        phi="0.798", sets=["fill.count=200", "container.radius=0.03"] + FRICTIONLESS, packing=None,
        codes=["dem-frictionless", "bullet-frictionless", "yade"],
        control=[("dem-frictionless", 10), ("bullet-frictionless", 10), ("yade", 20)], replicas=5, tap_replicas=5,
        figure="settling-n200-frictionless.png", title="200 grains, no tangential force"),
    "phi0.798-n200-frictionless-strict": dict(
        phi="0.798", sets=["fill.count=200", "container.radius=0.03"] + FRICTIONLESS + SECTION4_REST,
        packing=os.path.join(DATA, "settled-phi0.798-n200-frictionless.h5"),
        codes=["dem-frictionless", "bullet-frictionless", "yade"],
        steps={"dem-frictionless": [10], "bullet-frictionless": [10], "yade": [20]},
        control=[("dem-frictionless", 10), ("yade", 20), ("bullet-frictionless", 10)], replicas=3, tap_replicas=5,
        figure="settling-n200-frictionless-strict.png",
        title="200 grains, no tangential force, section 4's rest criterion"),
    "phi0.798-n200-frictionless-yade-tap-strict": dict(
        phi="0.798", sets=["fill.count=200", "container.radius=0.03"] + FRICTIONLESS + SECTION4_REST,
        packing=os.path.join(DATA, "settled-phi0.798-n200-frictionless.h5"), tapper=("yade", 20),
        codes=["dem-frictionless", "yade"], steps={"dem-frictionless": [10], "yade": [20]},
        control=[("dem-frictionless", 10), ("yade", 20)], replicas=0, tap_replicas=5,
        figure="settling-n200-frictionless-yade-tap-strict.png",
        title="200 grains, no tangential force, tapped by YADE, section 4's rest criterion"),
    "phi0.798-n200-frictionless-yade-tap-strict-despun": dict(
        phi="0.798", sets=["fill.count=200", "container.radius=0.03"] + FRICTIONLESS + SECTION4_REST,
        packing=os.path.join(DATA, "settled-phi0.798-n200-frictionless.h5"), tapper=("yade", 20), despin=True,
        codes=["dem-frictionless"], steps={"dem-frictionless": [10]},
        control=[("dem-frictionless", 10)], replicas=0, tap_replicas=5,
        figure="settling-n200-frictionless-yade-tap-strict-despun.png",
        title="200 grains, no tangential force, tapped by YADE, its rotation about the axis removed, section 4's rest criterion"),
    "phi0.798-n200-frictionless-yade-tap": dict(
        phi="0.798", sets=["fill.count=200", "container.radius=0.03"] + FRICTIONLESS,
        packing=os.path.join(DATA, "settled-phi0.798-n200-frictionless.h5"), tapper=("yade", 20),
        codes=["dem-frictionless", "yade"], steps={"dem-frictionless": [10], "yade": [20]},
        control=[("dem-frictionless", 10), ("yade", 20)], replicas=5, tap_replicas=5,
        figure="settling-n200-frictionless-yade-tap.png", title="200 grains, no tangential force, tapped by YADE"),
    "phi0.798-n200-frictionless-dem-tap-n20": dict(
        phi="0.798", sets=["fill.count=200", "container.radius=0.03"] + FRICTIONLESS,
        packing=os.path.join(DATA, "settled-phi0.798-n200-frictionless.h5"), tapper=("dem", 20),
        codes=["dem-frictionless", "yade"], steps={"dem-frictionless": [10], "yade": [20]},
        control=[("dem-frictionless", 10), ("yade", 20)], replicas=5, tap_replicas=5,
        figure="settling-n200-frictionless-dem-tap-n20.png",
        title="200 grains, no tangential force, tapped by the DEM at t_c/20"),
}


def split(state):
    """A state's name and its tap replica: STATE-tT is STATE tapped at dt_fraction n + 0.0001 T."""
    m = re.fullmatch(r"(.*)-t(\d+)", state)
    return (m[1], int(m[2])) if m and m[1] in STATES else (state, 0)


def spec(state):
    return STATES[split(state)[0]]


def tapper(state):
    """The state's tapper, (code, n): the DEM at the scene's own step unless the state names one."""
    code, n = spec(state).get("tapper", ("dem", None))
    if n is None:
        plan = runfile.plan(SCENE, sets=scene_sets(state))
        n = round(plan["contact_time"] / plan["dt"])
    return code, n


def tapper_text(state):
    code, n = tapper(state)
    return ("YADE (its own moving facets)" if code == "yade" else "the DEM") + f" at t_c/{n}"


def steps_of(state, code):
    return spec(state).get("steps", {}).get(code, CODES[code]["steps"])


def scene_sets(state):
    st = spec(state)
    return [f"grain.sphericity={st['phi']}"] + st["sets"]


def markers(state):
    tag = "" if state == "phi0.798" else f" {state}"
    return f"<!-- settling.py{tag}: begin -->", f"<!-- settling.py{tag}: end -->"


def state_path(state):
    return os.path.join(DATA, f"post-tap-{state}.h5")


def axial_spin(path, snapshot=None):
    """The pile's angular momentum about the cylinder's axis (x = y = 0) in a run file's
    `snapshot` (its key, e.g. "00003"), by default its last state (the checkpoint's last rest state
    if it has one, as `interlock run --from` reads it, else its last snapshot): L_z (kg m^2/s), the
    rigid rotation that carries it, omega = L_z / I_z (rad/s), and that rotation's speed at the
    container's radius (m/s). Without a tangential force the exact cylinder, the floor and the
    grains' central forces exert no torque about the axis: L_z is conserved, a rotation once given
    is never damped."""
    import h5py
    with h5py.File(path, "r") as f:
        if snapshot is not None:
            g = f["snapshots"][snapshot]
        else:
            g = f["checkpoint/last_rest"] if "checkpoint/last_rest" in f else f["snapshots"][sorted(f["snapshots"])[-1]]
        x, v, w, q = (g[k][...] for k in ("position", "velocity", "angular_velocity", "orientation"))
        mass, inertia = float(f["grain/mass"][0]), f["grain/inertia"][...].reshape(3, 3)
        rim = float(f["container/radius"][0])
    r = runfile.rotation_matrices(q)
    i_world = np.einsum("gij,jk,glk->gil", r, inertia, r)
    lz = float((mass * (x[:, 0] * v[:, 1] - x[:, 1] * v[:, 0]) + np.einsum("gj,gj->g", i_world[:, 2, :], w)).sum())
    iz = float((mass * (x[:, 0] ** 2 + x[:, 1] ** 2) + i_world[:, 2, 2]).sum())
    return lz, lz / iz, lz / iz * rim


def despin(path):
    """Take the rigid rotation about the axis out of a run file's last state (every group
    `interlock run --from` may read: the checkpoint's last rest state, the last snapshot):
    v -= omega z x r, w -= omega z, so that L_z = 0 and nothing else changes."""
    import h5py
    omega = axial_spin(path)[1]
    with h5py.File(path, "r+") as f:
        groups = [f["snapshots"][sorted(f["snapshots"])[-1]]] + ([f["checkpoint/last_rest"]] if "checkpoint/last_rest" in f else [])
        for g in groups:
            x, v, w = g["position"][...], g["velocity"][...], g["angular_velocity"][...]
            v[:, 0] += omega * x[:, 1]
            v[:, 1] -= omega * x[:, 0]
            w[:, 2] -= omega
            g["velocity"][...], g["angular_velocity"][...] = v, w


def make_state(state):
    """The post-tap state: the state's packing tapped once by its tapper, cut half a step into its
    relaxation (so the state right after the tap's last step, one step more); for tap replica t
    (STATE-tT) with the tapper's step changed by 0.0001 t in n."""
    out = state_path(state)
    if os.path.exists(out):
        return out
    os.makedirs(DATA, exist_ok=True)
    sets = scene_sets(state) + ["output.child_spheres=false", "integration.threads=1"]
    packing = spec(state)["packing"]
    if packing is None:  # the DEM's fill of seed 1, at rest by the scene's criterion
        packing = os.path.join(DATA, f"settled-{split(state)[0]}.h5")
        if not os.path.exists(packing):
            subprocess.run(["nice", BIN, "run", SCENE, "--engine", "dem", "--seed", "1", "--taps", "0", "--no-progress",
                            "-o", packing + ".part"] + sum((["--set", x] for x in sets), []),
                           check=True, stdout=subprocess.DEVNULL)
            os.replace(packing + ".part", packing)
    code, n = tapper(state)
    t = split(state)[1]
    if "tapper" in spec(state) or t:  # the scene's own step stays as the scene has it
        sets.append(f"integration.dt_fraction={fraction(n, t)}")
    plan = runfile.plan(SCENE, sets=sets)
    cut = ["--set", f"relax.max_time={0.5 * plan['dt']!r}"] + sum((["--set", x] for x in sets), [])
    if code == "yade":  # YADE's own tap (its moving facets), checked every step so that it stops after one
        cmd = ["yade", "-n", "-j", "1", "-x", os.path.join(ROOT, "validation", "peers", "yade_run.py"), SCENE, out + ".part",
               "--from", packing, "--taps", "1", "--check-every", "1", "--dt-fraction", fraction(n, t), "--interlock", BIN] + cut
    else:
        cmd = [BIN, "run", SCENE, "--engine", "dem", "--from", packing, "--taps", "1", "--no-progress", "-o", out + ".part"] + cut
    subprocess.run(["nice"] + cmd, check=True, stdout=subprocess.DEVNULL)
    if spec(state).get("despin"):
        despin(out + ".part")
    os.replace(out + ".part", out)
    return out


def fraction(n, k):
    """dt = t_c / fraction: n itself for the main runs, n + 0.0001 k for the control's replica k."""
    return str(n) if k == 0 else f"{n + 1e-4 * k:.4f}"


def name(state, code, n, k):
    return f"{state}-{code}-n{n}" + (f"-r{k}" if k else "")


def summary_path(state, code, n, k=0):
    return os.path.join(DATA, name(state, code, n, k) + ".json")


def kinetic_trace(path):
    """Time since the relaxation began, kinetic energy per grain (J) and fastest point (m/s) at
    each trajectory sample of an interlock run file. A run started `--from` a state begins at
    t = 0, so the trajectory's time is the time since the relaxation began."""
    run = runfile.open_run(path)
    f = run.pop("file")
    tr = f["trajectory"]
    t = tr["time"][...]
    v, w, q = tr["velocity"][...], tr["angular_velocity"][...], tr["orientation"][...]
    mass = float(f["grain/mass"][0])
    inertia = np.array(f["grain/inertia"][...]).reshape(3, 3)
    radii, centres = f["grain/child_radii"][...], f["grain/child_centers"][...]
    bound = float(np.max(np.linalg.norm(centres, axis=1) + radii))
    f.close()
    ke, fastest = [], []
    for s in range(len(t)):
        r = runfile.rotation_matrices(q[s])  # body to world, one per grain
        i_world = np.einsum("gij,jk,glk->gil", r, inertia, r)
        rot = 0.5 * np.einsum("gi,gij,gj->g", w[s], i_world, w[s])
        ke.append(float((0.5 * mass * np.sum(v[s] ** 2, axis=1) + rot).mean()))
        fastest.append(float((np.linalg.norm(v[s], axis=1) + np.linalg.norm(w[s], axis=1) * bound).max()))
    return t.tolist(), ke, fastest


def last_movers(path, speed_limit, after):
    """Who keeps a relaxation from rest, from an engine's trajectory: at each sample later than
    `after` (s) at which some point is faster than `speed_limit`, where the fastest grain is (at
    the wall: within 1 mm of touching the cylinder; at the surface: its centre within one diameter
    of the mean height of the 50 highest centres; at the floor: within one diameter of it; else
    in the interior), how many grains are that fast, and the share of each place among all grains
    at the end (what chance alone would give)."""
    f = runfile.open_run(path)["file"]
    tr = f["trajectory"]
    t, x, v, w = tr["time"][...], tr["position"][...], tr["velocity"][...], tr["angular_velocity"][...]
    radii, centres = f["grain/child_radii"][...], f["grain/child_centers"][...]
    bound = float(np.max(np.linalg.norm(centres, axis=1) + radii))
    radius, floor = float(f["container/radius"][0]), float(f["container/floor_z"][0])
    diameter = float(f["grain"].attrs["diameter"])
    f.close()
    top = np.sort(x[-1][:, 2])[-50:].mean()

    def place(p):
        r = np.hypot(p[..., 0], p[..., 1])
        return np.where(r > radius - bound - 1e-3, 0, np.where(p[..., 2] > top - diameter, 1,
                                                              np.where(p[..., 2] < floor + diameter, 2, 3)))
    counts, moving = np.zeros(4), []
    for s in range(len(t)):
        speed = np.linalg.norm(v[s], axis=1) + np.linalg.norm(w[s], axis=1) * bound
        if t[s] <= after or speed.max() < speed_limit:
            continue
        counts[place(x[s][int(np.argmax(speed))])] += 1
        moving.append(int((speed >= speed_limit).sum()))
    base = np.bincount(place(x[-1]), minlength=4) / len(x[-1])
    return dict(places=PLACES, samples=int(counts.sum()), fastest_at=(counts / max(counts.sum(), 1)).tolist(),
                share=base.tolist(), median_moving=float(np.median(moving)) if moving else 0.0)


def run_one(state, code, n, k=0):
    out = summary_path(state, code, n, k)
    code_spec = CODES[code]
    h5 = os.path.join(RUNS, name(state, code, n, k) + ".h5")
    if os.path.exists(out):
        return out
    start = state_path(state)
    sets = scene_sets(state) + [f"integration.dt_fraction={fraction(n, k)}", "output.child_spheres=false",
                                "integration.threads=1"] + [x for x in code_spec["sets"] if x not in spec(state)["sets"]]
    plan = runfile.plan(SCENE, sets=sets)
    every = max(1, round(SAMPLE / plan["dt"]))
    os.makedirs(RUNS, exist_ok=True)
    if code_spec["engine"] == "yade":  # its own step (--dt-fraction) and checkpoints: run again, it resumes
        cmd = ["nice", "yade", "-n", "-j", "1", "-x", os.path.join(ROOT, "validation", "peers", "yade_run.py"), SCENE, h5,
               "--from", start, "--keep-velocities", "--taps", "0", "--trace-every", str(every), "--dt-fraction", fraction(n, k),
               "--interlock", BIN]
    elif code_spec["engine"] == "lammps":
        cmd = ["nice", "/usr/bin/python3", os.path.join(ROOT, "validation", "peers", "lammps_run.py"), SCENE, "-o", h5,
               "--from", start, "--keep-velocities", "--taps", "0", "--trace-every", str(every), "--interlock", BIN]
    else:
        cmd = ["nice", BIN, "run", SCENE, "--engine", code_spec["engine"], "--from", start, "--keep-velocities", "--taps", "0",
               "--force", "--no-progress", "-o", h5, "--set", f"output.trajectory_every={every}"]
    cmd += sum((["--set", s] for s in sets), [])
    if code_spec["engine"] == "yade":
        unpark(h5)
    if not run_logged(cmd, h5, f"settling: {code} dt_fraction = {fraction(n, k)}"):
        return None
    r = runfile.read_run(h5)
    taps = r["taps"]
    if code_spec["engine"] in ("lammps", "yade"):
        trace = np.genfromtxt(h5 + ".trace.csv", delimiter=",", names=True)
        t, ke, fastest = trace["time_s"].tolist(), trace["ke_per_grain_J"].tolist(), trace["max_speed_m_per_s"].tolist()
        movers = None
    else:
        t, ke, fastest = kinetic_trace(h5)
        settled = first_below(dict(time=t, ke=ke), "ke", plan["relax"]["kinetic_energy"])
        movers = last_movers(h5, plan["relax"]["max_speed"], settled or 0.0)
    result = dict(state=state, phi=float(spec(state)["phi"]), code=code, n=n, replica=k, dt=r["dt"], relax_time=float(taps["relax_time"][0]),
                  reached_rest=bool(taps["relax_reached_rest"][0] > 0.5), steps=int(taps["steps"][0]),
                  wall_seconds=float(taps["wall_seconds"][0]), Z=float(taps["Z"][0]), C=float(taps["C"][0]),
                  eta=float(taps["eta"][0]), time=t, ke_per_grain=ke, max_speed=fastest, last_movers=movers)
    json.dump(result, open(out, "w"))
    for f in checkpoint_files(PARKED, os.path.basename(h5)):  # summarised: its parked checkpoint is done with
        os.remove(f)
    return out


def checkpoint_files(folder, run):
    """A YADE run's checkpoint in `folder` (run: its file name, NAME.h5): the JSON, the scene it
    names, and the trace and rest states so far where there are any; [] if there is none."""
    info = os.path.join(folder, run + ".ckpt.json")
    if not os.path.exists(info):
        return []
    more = [os.path.join(folder, run + x) for x in (".trace.csv", ".part")]
    return [info, os.path.join(folder, json.load(open(info))["state"])] + [f for f in more if os.path.exists(f)]


def planned():
    """The run files (NAME.h5) of every run the states ask for: main runs, control, tap replicas."""
    return {name(*job) + ".h5" for state, st in STATES.items() for _, r, t in plans_of(state)
            for job in jobs_of(state, st["codes"], r, t)}


def park(runs=RUNS, parked=PARKED, wanted=None):
    """Copy every unfinished YADE run's checkpoint in `runs` (out/settling/) into `parked`
    (data/settling/unfinished/; the scene first, the JSON naming it last, so that the parked JSON
    names a parked scene), of the runs in `wanted` (their file names; default planned()): a run
    dropped from the plan is not parked."""
    wanted = planned() if wanted is None else wanted
    for fn in sorted(os.listdir(runs)) if os.path.isdir(runs) else []:
        if fn.endswith(".h5.ckpt.json") and fn[:-len(".ckpt.json")] in wanted:
            files = checkpoint_files(runs, fn[:-len(".ckpt.json")])
            os.makedirs(parked, exist_ok=True)
            for old in os.listdir(parked):  # an earlier parked scene of the same run
                if old.startswith(fn[:-len(".json")] + "-") and old.endswith(".yade.gz"):
                    os.remove(os.path.join(parked, old))
            for f in files[1:] + files[:1]:
                shutil.copyfile(f, os.path.join(parked, os.path.basename(f)))
            sys.stderr.write(f"settling: parked {fn}\n")


def unpark(h5, parked=PARKED):
    """Bring a parked checkpoint of run `h5` back beside `h5` if the run is unfinished and has none there."""
    run, runs = os.path.basename(h5), os.path.dirname(h5)
    if not complete(h5) and not checkpoint_files(runs, run):
        for f in checkpoint_files(parked, run):
            shutil.copyfile(f, os.path.join(runs, os.path.basename(f)))


def run_logged(cmd, h5, what):
    """Run `cmd`, which writes the run file `h5`, its output appended to H5.log, unless `h5` is
    complete already (a complete run file whose summary is missing is summarised, not run again).
    False, with a line naming `what` and the log, if it failed."""
    if complete(h5):
        return True
    with open(h5 + ".log", "a") as log:
        done = subprocess.run(cmd, stdout=log, stderr=subprocess.STDOUT)
    if done.returncode != 0:
        sys.stderr.write(f"{what} failed (exit {done.returncode}): {h5}.log\n")
    return done.returncode == 0


def complete(h5):
    try:
        return bool(runfile.read_run(h5)["complete"])
    except (OSError, KeyError):
        return False


def energy_at(r, when):
    """The kinetic energy per grain at the sample nearest `when` (s), or None past the end."""
    t = np.array(r["time"])
    if len(t) == 0 or when > t[-1] + SAMPLE:
        return None
    return r["ke_per_grain"][int(np.argmin(np.abs(t - when)))]


def first_below(r, key, limit):
    """The first sample time (s) at which r[key] is below limit, or None."""
    below = np.array(r[key]) < limit
    return float(np.array(r["time"])[np.argmax(below)]) if below.any() else None


def report(state):
    st = spec(state)
    phi = st["phi"]
    begin, end = markers(state)
    rows = []
    for code in st["codes"]:
        for n in steps_of(state, code):
            p = summary_path(state, code, n)
            rows.append((code, n, json.load(open(p)) if os.path.exists(p) else None))
    plan = runfile.plan(SCENE, sets=scene_sets(state))
    relax = plan["relax"]
    marks = [0.02, 0.05, 0.1, 0.2]
    ke_col, v_col = f"KE < {relax['kinetic_energy']:g} J from (s)", f"fastest < {relax['max_speed']:g} m/s from (s)"
    if state == "phi0.798":
        heading = "## Where the settling differs (validation/settling.py)"
        what = (f"One state, the stored φ = {phi} packing of {plan['grains']} grains right after a tap by the DEM "
                f"(data/settling/post-tap-{state}.h5, velocities included), relaxed by each code at dt = t_c/n to the "
                "scene's rest criterion")
        codes = ("`dem`, `bullet`, `dem-explicit` (the DEM with LAMMPS's explicit dashpots) and `lammps` with the paper's "
                 "law; `yade` and `dem-frictionless` with the law YADE can run (no tangential force, F_n ≥ 0: "
                 "docs/validation.md section 4), so that YADE is judged against the DEM under its own law. ")
    else:
        heading = f"### The same test on {st['title']} (validation/settling.py --state {state})"
        what = (f"A pile of {plan['grains']} grains, φ = {phi} ({', '.join(st['sets'][:2])}: docs/validation.md "
                "section 4's scene, a 6 D cylinder), the DEM's fill of seed 1 "
                f"tapped once by {tapper_text(state)}, "
                f"all under the law YADE can run (data/settling/post-tap-{state}.h5), relaxed by "
                "each code at dt = t_c/n to the scene's rest criterion")
        codes = "The engines and YADE, each with that law (no tangential force, F_n ≥ 0). "
    lines = [begin, "", heading, "",
             what + f" (data/scenes/paper.toml: kinetic energy below {relax['kinetic_energy']:g} J a grain and no point "
             f"faster than {relax['max_speed']:g} m/s for {relax['min_duration']:g} s, at most {relax['max_time']:g} s). "
             + codes + "The time to rest, the first sample at which each half of the criterion holds, the kinetic "
             "energy per grain at four times of the decay, and the pile at rest.", "",
             f"| code | n | dt (µs) | time to rest (s) | at rest | {ke_col} | {v_col} | "
             + " | ".join(f"KE at {m:g} s (J)" for m in marks) + " | Z | C | steps |", "| --- " * (10 + len(marks)) + "|"]
    have = 0
    fmt = lambda x: f"{x:.3f}" if x is not None else "never"
    for code, n, r in rows:
        if r is None:
            lines.append("| " + " | ".join([code, str(n), "–", "not run"] + [""] * (6 + len(marks))) + " |")
            continue
        have += 1
        ke = [energy_at(r, m) for m in marks]
        lines.append(f"| {code} | {n} | {r['dt'] * 1e6:.3f} | {r['relax_time']:.3f} | {'yes' if r['reached_rest'] else 'no'} | "
                     f"{fmt(first_below(r, 'ke_per_grain', relax['kinetic_energy']))} | "
                     f"{fmt(first_below(r, 'max_speed', relax['max_speed']))} | "
                     + " | ".join(f"{x:.2e}" if x is not None else "–" for x in ke)
                     + f" | {r['Z']:.2f} | {r['C']:.2f} | {r['steps']:,} |")
    lines += ["", f"{have} of {len(rows)} runs done."
              + (f" ![kinetic energy decay]({st['figure']})" if have else "")]
    states = [p for t in range(0, 100) if os.path.exists(p := state_path(f"{state}-t{t}" if t else state))]
    if states:
        spin = np.array([axial_spin(p) for p in states])
        which = f"states ({len(states)}: the tap and its replicas)" if len(states) > 1 else "state"
        lines += ["", f"The pile's angular momentum about the cylinder's axis in the post-tap {which} (settling.axial_spin): "
                  "L_z = " + ", ".join(f"{x:.3g}" for x in spin[:, 0])
                  + " kg m²/s; as a rigid rotation its speed at the wall is " + ", ".join(f"{x * 1e3:.3g}" for x in spin[:, 2])
                  + f" mm/s (the criterion's limit: {relax['max_speed'] * 1e3:g} mm/s)."
                  + (" The tapper's rotation is taken out of these states (despin)." if st.get("despin") else "")
                  + (" Without a tangential force nothing in the engines' exact cylinder exerts a torque about the axis: "
                     "a rotation the state carries is never damped there." if set(FRICTIONLESS) <= set(st["sets"]) else
                     " With the tangential force the floor and the wall exert torques about the axis: the rotation is damped.")]
    control = []
    for code, n in st["control"]:
        reps = [json.load(open(p)) for k in range(1, 100) if os.path.exists(p := summary_path(state, code, n, k))]
        main_run = next((r for c, m, r in rows if c == code and m == n and r is not None), None)
        if reps and main_run is not None:
            control.append((code, n, [main_run] + reps))
    if control:
        lines += ["", "### The control: the same code and step, dt changed by at most 5 parts in 10^5", "",
                  "Each run again at dt = t_c/(n + 0.0001 k), k = 1, 2, …: no change of physics or of numerics that "
                  "the step study can resolve, only a different rounding history. The spread of the time to rest "
                  "here is what the time to rest does by itself.", "",
                  "| code | n | runs | times to rest (s) | mean ± s.d. (s) | at rest | fastest point first below the limit (s) |",
                  "| --- | --- | --- | --- | --- | --- | --- |"]
        for code, n, rs in control:
            t = np.array([r["relax_time"] for r in rs])
            lines.append(f"| {code} | {n} | {len(rs)} | " + ", ".join(f"{x:.3f}" for x in t)
                         + f" | {t.mean():.3f} ± {t.std(ddof=1):.3f} | {sum(r['reached_rest'] for r in rs)} of {len(rs)} | "
                         + ", ".join(fmt(first_below(r, "max_speed", relax["max_speed"])) for r in rs) + " |")
    code0, n0 = st["control"][0]
    taps = [json.load(open(p)) for t in range(0, 100)
            if os.path.exists(p := summary_path(f"{state}-t{t}" if t else state, code0, n0))]
    if len(taps) > 1:
        t = np.array([r["relax_time"] for r in taps])
        lines += ["", f"### The tap's scatter: the tap made again, each state relaxed by {code0} at t_c/{n0}", "",
                  f"The packing tapped again by {tapper_text(state)}, its step changed by 0.0001 t in n "
                  "(t = 0, 1, …), each post-tap state relaxed once: the scatter of the tap and of the "
                  "relaxation together, what a pile-to-pile comparison of these tappers sees.", "",
                  "| tapper | relaxed by | states | times to rest (s) | mean ± s.e. (s) | s.d. (s) | at rest |",
                  "| --- | --- | --- | --- | --- | --- | --- |",
                  f"| {tapper_text(state)} | {code0} t_c/{n0} | {len(t)} | " + ", ".join(f"{x:.3f}" for x in t)
                  + f" | {t.mean():.3f} ± {t.std(ddof=1) / np.sqrt(len(t)):.3f} | {t.std(ddof=1):.3f} | "
                  f"{sum(r['reached_rest'] for r in taps)} of {len(taps)} |"]
    movers = {}
    for code in st["codes"]:
        for n in steps_of(state, code):
            for k in range(0, 100):
                p = summary_path(state, code, n, k)
                if os.path.exists(p) and (m := json.load(open(p)).get("last_movers")):
                    movers.setdefault((code, n), []).append(m)
    if movers:
        share = np.mean([m["share"] for ms in movers.values() for m in ms], axis=0)
        lines += ["", "### Who keeps the pile from rest", "",
                  "The engines' runs (the control's replicas pooled with each main run): from the first sample "
                  "with the kinetic energy below its limit, every sample at which some point is still faster than "
                  f"{relax['max_speed']:g} m/s, where the fastest grain is — at the wall (within 1 mm of touching "
                  "the cylinder), at the surface (its centre within one diameter of the mean height of the 50 "
                  "highest centres), at the floor (within one diameter), or in the interior — and how many grains "
                  "are that fast. The last row: each place's share of the grains, what chance alone would give.", "",
                  "| code | n | runs | samples | " + " | ".join(f"fastest {'in' if p == 'interior' else 'at'} the {p}" for p in PLACES)
                  + " | grains faster than the limit (median) |", "| --- " * (5 + len(PLACES)) + "|"]
        for (code, n), ms in movers.items():
            samples = sum(m["samples"] for m in ms)
            at = np.sum([np.array(m["fastest_at"]) * m["samples"] for m in ms], axis=0) / max(samples, 1)
            lines.append(f"| {code} | {n} | {len(ms)} | {samples} | " + " | ".join(f"{x:.2f}" for x in at)
                         + f" | {np.median([m['median_moving'] for m in ms]):g} |")
        lines.append("| share of the grains | | | | " + " | ".join(f"{x:.2f}" for x in share) + " | |")
    lines += ["", end]
    runfile.write_block(DOC, begin, end, "\n".join(lines))
    if have:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        fig, (ax, bx) = plt.subplots(2, 1, figsize=(7, 8), sharex=True)
        styles = {"dem": "-", "bullet": "--", "dem-explicit": ":", "lammps": "-.", "dem-frictionless": (0, (5, 1, 1, 1)),
                  "bullet-frictionless": (0, (3, 1, 1, 1, 1, 1)), "yade": (0, (1, 1))}
        for code, n, r in rows:
            if r is not None:
                ax.semilogy(r["time"], np.maximum(r["ke_per_grain"], 1e-14), linestyle=styles[code], label=f"{code} t_c/{n}")
                bx.semilogy(r["time"], np.maximum(r["max_speed"], 1e-6), linestyle=styles[code], lw=0.8)
        ax.axhline(relax["kinetic_energy"], color="grey", lw=0.5)
        bx.axhline(relax["max_speed"], color="grey", lw=0.5)
        bx.set_xlabel("time since the tap ended (s)")
        ax.set_ylabel("kinetic energy per grain (J)")
        bx.set_ylabel("fastest point (m/s)")
        ax.set_title(f"One post-tap state relaxed by each code, φ = {phi}, {st['title']}")
        ax.legend(fontsize=7, ncol=2)
        fig.tight_layout()
        fig.savefig(os.path.join(ROOT, "docs", st["figure"]), dpi=110)
    sys.stderr.write(f"settling: {DOC}: {have} of {len(rows)} runs\n")


def jobs_of(state, codes, replicas, tap_replicas):
    """The runs of one state, (post-tap state, code, n, k): its main runs (no replica counts), or
    its control's `replicas`, or its `tap_replicas` (each made state relaxed by the first control
    run), those of `codes`."""
    st = STATES[state]
    if tap_replicas:
        code, n = st["control"][0]
        return [(f"{state}-t{t}", code, n, 0) for t in range(1, tap_replicas + 1)] if code in codes else []
    if replicas:
        return [(state, code, n, k) for code, n in st["control"] if code in codes for k in range(1, replicas + 1)]
    return [(state, code, n, 0) for code in codes for n in steps_of(state, code)]


def plans_of(state):
    """What `--all` runs of a state, as (what, replicas, tap_replicas): its main runs, then its
    control and its tap replicas where STATES asks for them."""
    st = STATES[state]
    return ([("runs", 0, 0)] + [("control", st["replicas"], 0)] * bool(st["replicas"])
            + [("tap replicas", 0, st["tap_replicas"])] * bool(st["tap_replicas"]))


def status():
    """Each state: its main runs, control replicas and tap replicas summarised, of those STATES
    asks for, and its YADE relaxations parked in data/settling/unfinished/."""
    for state, st in STATES.items():
        counts, parked = [], 0
        for what, r, t in plans_of(state):
            jobs = jobs_of(state, st["codes"], r, t)
            counts.append(f"{what} {sum(os.path.exists(summary_path(*job)) for job in jobs)} of {len(jobs)}")
            parked += sum(os.path.exists(os.path.join(PARKED, name(*job) + ".h5.ckpt.json")) for job in jobs)
        print(f"  {state}: " + ", ".join(counts) + (f" ({parked} YADE relaxations parked)" if parked else ""))


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--state", default="phi0.798", choices=list(STATES))
    p.add_argument("--all", action="store_true",
                   help="every state, each with its main runs, its control and its tap replicas (STATES), and its report")
    p.add_argument("--codes", nargs="+", choices=list(CODES), help="default: the state's codes")
    p.add_argument("--jobs", type=int, default=1)
    p.add_argument("--replicas", type=int, default=0, metavar="K",
                   help="run only the control: K replicas of each of the state's control runs whose code is in --codes")
    p.add_argument("--tap-replicas", type=int, default=0, metavar="T",
                   help="the tap's scatter: the state's tap made T more times (its step changed by 0.0001 t in n), "
                        "each relaxed by the state's first control run (if its code is in --codes)")
    p.add_argument("--park", action="store_true",
                   help="copy the unfinished YADE relaxations' checkpoints into data/settling/unfinished/ "
                        "(to commit before a machine stops) and do nothing else")
    p.add_argument("--status", action="store_true", help="how far each state's runs are, and nothing else")
    p.add_argument("--report-only", action="store_true")
    a = p.parse_args()
    if a.park:
        return park()
    if a.status:
        return status()
    states = list(STATES) if a.all else [a.state]
    for state in states:
        st = STATES[state]
        codes = a.codes or st["codes"]
        if not a.report_only:
            for _, replicas, tap_replicas in plans_of(state) if a.all else [("", a.replicas, a.tap_replicas)]:
                make_state(state)
                with concurrent.futures.ThreadPoolExecutor(a.jobs) as pool:
                    list(pool.map(lambda job: (make_state(job[0]), run_one(*job)),
                                  jobs_of(state, codes, replicas, tap_replicas)))
        report(state)


if __name__ == "__main__":
    main()
