#!/usr/bin/env python3
"""A scene's protocol in LAMMPS, written as an interlock run file.

    python3 validation/peers/lammps_run.py SCENE -o OUT.h5 [--set KEY=VALUE ...] [--seed S]
        [--from RUN.h5] [--taps N] [--ranks R] [--work DIR] [--interlock BIN]

`interlock export lammps` writes the deck (docs/lammps.md); LAMMPS runs it (`lmp`, one rank, or
`mpirun -np R`); its rest states (rest.txt, rest/children.K, rest/contacts.K) become an
interlock run file (engine "lammps", a snapshot at every rest state): each grain's centre is its
children's mass centre, its orientation the rotation that takes the body-frame children onto
theirs (least squares), Z and C per grain from the dumped contacts; then `interlock measure`
adds interlock's eta, eta_bulk and mu_r. The dumps hold no velocities (zero in the file) and no
forces (no lambda).

--chunk K runs the taps K at a time, each chunk a deck started `--from` the run's last rest state
(velocities zero there: the pile is at rest, below the scene's rest speed), and writes OUT.h5.part
after each chunk; run again with the same OUT, it resumes from the .part file's last rest state
(a chunk cut short is run again). Without --chunk the run is one deck, and an interrupted one is
run again from the start.
"""
import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
import tomllib

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
import runfile  # noqa: E402


def arguments():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("scene")
    p.add_argument("-o", "--output", required=True)
    p.add_argument("--set", dest="sets", action="append", default=[], help="a scene override, section.key=value")
    p.add_argument("--seed", type=int)
    p.add_argument("--from", dest="start", help="start from this run file's last rest state")
    p.add_argument("--step-study", help="LAMMPS's step study (data/lammps/step.toml): its step, passed to the export")
    p.add_argument("--keep-velocities", action="store_true",
                   help="with --from: that state in motion, relaxed to rest as rest state 0 (interlock run's flag)")
    p.add_argument("--taps", type=int)
    p.add_argument("--ranks", type=int, default=1)
    p.add_argument("--chunk", type=int, help="run the taps this many at a time, resumable (see above)")
    p.add_argument("--trace-every", type=int, help="also write OUT.trace.csv: every this many steps, the time, the "
                   "kinetic energy per grain and the fastest point (LAMMPS's thermo output; one deck only)")
    p.add_argument("--work", help="the deck's directory (default: a temporary one, removed after)")
    p.add_argument("--interlock", default=runfile.BIN)
    return p.parse_args()


def fail(message):
    sys.stderr.write(f"lammps_run: {message}\n")
    sys.exit(2)


def read_dump(path):
    """A LAMMPS text dump's entries as (column names, rows)."""
    with open(path) as f:
        lines = f.read().splitlines()
    at = next(i for i, line in enumerate(lines) if line.startswith("ITEM: ATOMS") or line.startswith("ITEM: ENTRIES"))
    names = lines[at].split()[2:]
    rows = np.array([[float(x) for x in line.split()] for line in lines[at + 1:] if line.strip()])
    return names, rows.reshape(-1, len(names))


def orientation(body, world, weights):
    """The unit quaternion (w, x, y, z) of the rotation R minimising sum w |R b - x|^2 (Kabsch)."""
    h = (weights[:, None] * body).T @ world
    u, _, vt = np.linalg.svd(h)
    d = np.sign(np.linalg.det(vt.T @ u.T))
    r = vt.T @ np.diag([1.0, 1.0, d]) @ u.T
    w = np.sqrt(max(0.0, 1.0 + r[0, 0] + r[1, 1] + r[2, 2])) / 2.0
    if w > 1e-6:
        q = np.array([w, (r[2, 1] - r[1, 2]) / (4 * w), (r[0, 2] - r[2, 0]) / (4 * w), (r[1, 0] - r[0, 1]) / (4 * w)])
    else:  # a half turn: from the largest diagonal element
        i = int(np.argmax(np.diag(r)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = np.sqrt(max(0.0, 1.0 + r[i, i] - r[j, j] - r[k, k])) * 2.0
        q = np.zeros(4)
        q[0] = (r[k, j] - r[j, k]) / s
        q[1 + i], q[1 + j], q[1 + k] = 0.25 * s, (r[j, i] + r[i, j]) / s, (r[k, i] + r[i, k]) / s
    q /= np.linalg.norm(q)
    return q if q[0] >= 0 else -q


RAW = ("time", "steps", "relax_time", "relax_reached_rest", "relax_max_speed", "wall_seconds", "Z", "C",
       "rattler_fraction")


def run_deck(a, plan, start, taps):
    """One exported deck run in LAMMPS: from the fill (start None) or from the last rest state of
    the run file `start`, for `taps` taps. Returns (the rest states' columns, their snapshots, the
    wall seconds of LAMMPS)."""
    common = [f"--set={s}" for s in a.sets] + ([f"--seed={a.seed}"] if a.seed is not None else []) + \
        ([f"--taps={taps}"] if taps is not None else [])
    work = a.work or tempfile.mkdtemp(prefix="lammps-run-")
    shutil.rmtree(work, ignore_errors=True)
    export = [a.interlock, "export", "lammps", a.scene, "-o", work] + common + (["--from", start] if start else []) + \
        (["--keep-velocities"] if a.keep_velocities and start == a.start else []) + \
        (["--step-study", a.step_study] if a.step_study else [])
    subprocess.run(export, check=True, stdout=sys.stderr)
    if a.trace_every:
        deck = os.path.join(work, "in.interlock")
        text = open(deck).read()
        assert "\nthermo 0\n" in text, "the deck's thermo line"
        open(deck, "w").write(text.replace("\nthermo 0\n", f"\nthermo {a.trace_every}\n"))
    cmd = ["lmp", "-in", "in.interlock", "-log", "log.lammps", "-screen", "none"]
    if a.ranks > 1:
        cmd = ["mpirun", "--allow-run-as-root", "--oversubscribe", "-np", str(a.ranks)] + cmd
    env = dict(os.environ, OMP_NUM_THREADS="1", OMPI_MCA_btl_vader_single_copy_mechanism="none")
    began = time.perf_counter()
    if subprocess.run(cmd, cwd=work, env=env).returncode != 0:
        fail(f"LAMMPS failed: {os.path.join(work, 'log.lammps')}")
    wall = time.perf_counter() - began
    if a.trace_every:
        write_trace(os.path.join(work, "log.lammps"), a.output + ".trace.csv")

    centres, radii = np.array(plan["child_centers"]), np.array(plan["child_radii"])
    k, n = len(radii), plan["grains"]
    weights = radii ** 3 / (radii ** 3).sum()  # the deck's child masses: in proportion to their volumes
    rest = np.loadtxt(os.path.join(work, "rest.txt"), ndmin=2)
    columns = {key: [] for key in RAW}
    snapshots = []
    for index, t, relaxation, reached, _, fastest, steps in rest:
        tap = int(index)
        _, atoms = read_dump(os.path.join(work, "rest", f"children.{tap}"))
        world = atoms[np.argsort(atoms[:, 0]), 2:5].reshape(n, k, 3)
        position = np.einsum("c,gcx->gx", weights, world)
        quat = np.array([orientation(centres, world[g] - position[g], weights) for g in range(n)]) if k > 1 \
            else np.tile([1.0, 0.0, 0.0, 0.0], (n, 1))
        _, pairs = read_dump(os.path.join(work, "rest", f"contacts.{tap}"))
        contacts = np.zeros(n, dtype=np.int32)
        touching = set()
        for _, i, j, _ in pairs:
            gi, gj = (int(i) - 1) // k, (int(j) - 1) // k
            contacts[gi] += 1
            contacts[gj] += 1
            touching.add((min(gi, gj), max(gi, gj)))
        neighbours = np.zeros(n, dtype=np.int32)
        for gi, gj in touching:
            neighbours[gi] += 1
            neighbours[gj] += 1
        row = {"time": t, "steps": steps, "relax_time": relaxation, "relax_reached_rest": reached,
               "relax_max_speed": fastest, "wall_seconds": wall if tap == int(rest[-1, 0]) else np.nan,
               "Z": neighbours.mean(), "C": contacts.mean(), "rattler_fraction": float((contacts == 0).mean())}
        for key, value in row.items():
            columns[key].append(float(value))
        snapshots.append(dict(tap=tap, position=position, orientation=quat, velocity=np.zeros((n, 3)),
                              angular_velocity=np.zeros((n, 3)), contacts=contacts, neighbours=neighbours))
    if not a.work:
        shutil.rmtree(work, ignore_errors=True)
    return columns, snapshots, wall


def write_trace(log, out):
    """The deck's thermo rows (step, time, kinetic energy per grain, fastest point) from a LAMMPS
    log, each step once, as CSV."""
    rows, header = {}, False
    for line in open(log):
        words = line.split()
        if words[:4] == ["Step", "Time", "v_ke_per_grain", "v_max_speed"]:
            header = True
            continue
        if header:
            try:
                step, t, ke, speed = int(words[0]), float(words[1]), float(words[2]), float(words[3])
            except (ValueError, IndexError):
                header = False
                continue
            rows[step] = (t, ke, speed)
    with open(out, "w") as f:
        f.write(",".join(runfile.TRACE_COLUMNS) + "\n")
        for step in sorted(rows):
            f.write(f"{step},{rows[step][0]:.9g},{rows[step][1]:.9g},{rows[step][2]:.9g}\n")


def read_part(path):
    """A chunked run's .part file: its raw columns and snapshots, to be continued."""
    run = runfile.open_run(path)
    f = run.pop("file")
    columns = {key: list(run["taps"][key]) for key in RAW}
    snapshots = [dict(tap=int(name), **{key: f["snapshots"][name][key][...] for key in
                                       ("position", "orientation", "velocity", "angular_velocity", "contacts",
                                        "neighbours")}) for name in sorted(f["snapshots"])]
    f.close()
    return columns, snapshots


def main():
    a = arguments()
    # The step study's step is the deck's (the export takes it); the plan, and so the run file's dt
    # and recorded scene, must have it too.
    steps = [f"integration.dt_fraction={tomllib.load(open(a.step_study, 'rb'))['fraction']}"] if a.step_study else []
    plan = runfile.plan(a.scene, sets=a.sets + steps, binary=a.interlock, placement=True, seed=a.seed, taps=a.taps)
    total = int(plan.get("taps") or 0)
    part = a.output + ".part"
    lammps = subprocess.run(["lmp", "-h"], capture_output=True, text=True).stdout.splitlines()
    version = next((line.strip() for line in lammps if "LAMMPS" in line and "(" in line), "LAMMPS")
    ours = subprocess.run([a.interlock, "--version"], capture_output=True, text=True).stdout.strip()
    centres, radii, mass = np.array(plan["child_centers"]), np.array(plan["child_radii"]), plan["mass"]

    def write(columns, snapshots, complete):
        runfile.write_peer_run(part, plan, "lammps", f"{version}, validation/peers/lammps_run.py, deck from {ours}",
                               plan["dt"], columns, snapshots, centres, radii, mass, a.scene, "\n".join(a.sets + steps),
                               complete)
        subprocess.run([a.interlock, "measure", part], check=True, stdout=sys.stderr)

    if a.trace_every and a.chunk:
        fail("--trace-every runs one deck: not with --chunk")
    if not a.chunk or total == 0:  # one deck (a fill alone has no taps to cut)
        columns, snapshots, wall = run_deck(a, plan, a.start, a.taps)
        write(columns, snapshots, True)
    else:
        if a.chunk < 1:
            fail("--chunk needs a positive number of taps")
        columns, snapshots, wall = (*read_part(part), 0.0) if os.path.exists(part) else (None, [], 0.0)
        if columns is None:  # the first chunk: the fill (or --from) and its first taps
            columns, snapshots, wall = run_deck(a, plan, a.start, min(a.chunk, total))
            write(columns, snapshots, len(snapshots) - 1 >= total)
        while len(snapshots) - 1 < total:
            done = len(snapshots) - 1
            more, shots, seconds = run_deck(a, plan, part, min(a.chunk, total - done))
            # The chunk's rest state 0 is the .part file's last one; its times and steps start again at 0.
            t0, s0 = columns["time"][-1], columns["steps"][-1]
            for key in RAW:
                values = more[key][1:]
                if key == "time":
                    values = [t0 + x for x in values]
                elif key == "steps":
                    values = [s0 + x for x in values]
                columns[key] += values
            for shot in shots[1:]:
                shot["tap"] += done
            snapshots += shots[1:]
            wall += seconds
            write(columns, snapshots, len(snapshots) - 1 >= total)
            sys.stderr.write(f"lammps_run: {part}: {len(snapshots) - 1} of {total} taps\n")
    os.replace(part, a.output)
    sys.stderr.write(f"lammps_run: {a.output}: {len(snapshots)} rest states, {wall:.0f} s of LAMMPS\n")


if __name__ == "__main__":
    main()
