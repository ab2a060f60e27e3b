"""The one Python reader of interlock run files, and the constants the scripts share.

    import runfile                                  # from validation/ (scripts add it to sys.path)
    run = runfile.open_run("data/runs/phi0.494-dem-seed1.h5")
    run["taps"]["eta"], run["phi"], run["scene"]["contact"]["restitution"]
    runfile.read_run(path)     # the same without the open file (taps and attributes only)
    runfile.force_histograms(run)                   # {tap: (edges, density)} of |F_n|/mg
    runfile.children(run["file"]["snapshots"]["00100"])   # child sphere centres, radii, grain
    runfile.analyze(path)      # `interlock analyze --json`: the summary and the eq. (4) fit
    runfile.plan_of_run(path)  # `interlock plan --json` of the run's recorded scene: dt, t_c, ...

Constants come from the program (`plan`, `analyze`), not derived again here; the paper's
Table I lives here only (TABLE_I). The layout of a run file: docs/output.md.
"""
import json
import os
import shutil
import subprocess
import tempfile
import tomllib

import h5py
import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

# Table I of Ludewig & Vandewalle (2012): Feret widths (units of D) and the packing at t = 0, 500.
TABLE_I = {0.959: dict(Fmin=0.965, Fmax=1.080, eta0=0.532, eta500=0.588, Z500=4.57, C500=5.49),
           0.798: dict(Fmin=1.010, Fmax=1.150, eta0=0.471, eta500=0.535, Z500=4.86, C500=7.07),
           0.621: dict(Fmin=1.065, Fmax=1.225, eta0=0.412, eta500=0.474, Z500=4.72, C500=7.32),
           0.494: dict(Fmin=1.160, Fmax=1.350, eta0=0.314, eta500=0.388, Z500=4.84, C500=8.11)}
SHAPES = sorted(TABLE_I, reverse=True)


def find_binary():
    """The interlock binary: $INTERLOCK, else this checkout's build, else `interlock` on the PATH."""
    build = os.path.join(ROOT, "build", "app", "interlock")
    for candidate in [os.environ.get("INTERLOCK"), build, shutil.which("interlock")]:
        if candidate and os.path.exists(candidate):
            return candidate
    return build


BIN = find_binary()


def campaign_binary():
    """The campaign's engine (data/runs/ENGINE), which the long studies run and resume with:
    built once by `bash scripts/runs.sh binary`, which prints its path."""
    out = subprocess.run(["bash", os.path.join(ROOT, "scripts", "runs.sh"), "binary"], check=True,
                         capture_output=True, text=True)
    return out.stdout.strip().splitlines()[-1]


def mean_se(values):
    """Mean and standard error of the finite values (one value: no error, nan)."""
    v = np.array([x for x in values if np.isfinite(x)])
    if len(v) == 0:
        return np.nan, np.nan
    return v.mean(), (v.std(ddof=1) / np.sqrt(len(v)) if len(v) > 1 else np.nan)


def rotation_matrices(q):
    """Rotation matrices (N x 3 x 3) of unit quaternions q (N x 4, w x y z), body to world."""
    q = np.atleast_2d(q)
    w, x, y, z = q.T
    return np.stack([np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
                     np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
                     np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1)], -2)


def children(snap):
    """World centres, radii and grain index of every child sphere of a snapshot (NK x 3, NK, NK):
    as stored, or, in a run written with output.child_spheres = false, from the grains' positions
    and orientations and the file's /grain/child_centers and child_radii."""
    if "child_position" in snap:
        return snap["child_position"][:], snap["child_radius"][:], snap["child_grain"][:].astype(int)
    grain = snap.file["grain"]
    centres, radii = grain["child_centers"][:], grain["child_radii"][:]
    x, rot = snap["position"][:], rotation_matrices(snap["orientation"][:])
    p = (x[:, None, :] + np.einsum("nij,kj->nki", rot, centres)).reshape(-1, 3)
    n, k = len(x), len(radii)
    return p, np.tile(radii, n), np.repeat(np.arange(n), k)


def open_run(path):
    """A run file as a dict: path, engine, seed, phi (rounded to 3 digits), taps (name -> array),
    grains, version, overrides, dt (s), scene (the recorded TOML, parsed), complete, and the open
    h5py file itself (file) for snapshots, forces and the checkpoint."""
    f = h5py.File(path, "r")
    snaps = f["snapshots"]
    return dict(path=path, file=f, engine=f.attrs["engine"], seed=int(f.attrs["seed"]),
                phi=round(float(f["grain"].attrs["sphericity"]), 3), taps={k: f["taps"][k][:] for k in f["taps"]},
                grains=int(snaps[sorted(snaps)[-1]]["position"].shape[0]) if len(snaps) else 0,
                version=f.attrs["version"], overrides=f.attrs.get("overrides", ""), dt=float(f.attrs["dt"]),
                scene=tomllib.loads(f.attrs["scene"]), complete=bool(f.attrs["complete"]))


def read_run(path):
    """open_run's dict without the open file: for scripts that need only the taps and attributes."""
    run = open_run(path)
    run.pop("file").close()
    return run


def force_histograms(run):
    """The contact-force distributions of an open run: {tap: (edges, density)} of |F_n|/mg, as
    stored (bins of 0.25), or binned the same way from the raw forces in files written before the
    histogram was stored."""
    out = {}
    for name, g in run["file"].get("forces", {}).items():
        if "histogram_edges" in g:
            out[int(name)] = (g["histogram_edges"][:], g["histogram_density"][:])
        else:
            x = g["normal_over_mg"][:]
            edges = np.arange(0.0, max(x.max(), 0.0) + 0.5, 0.25)
            counts, _ = np.histogram(x[x >= 0], bins=edges)
            out[int(name)] = (edges, counts / (len(x) * 0.25))
    return out


def eq4(t, eta_inf, eta0, tau):
    """The paper's eq. (4): eta(t) = eta_inf - (eta_inf - eta0) / (1 + ln(1 + t / tau))."""
    return eta_inf - (eta_inf - eta0) / (1.0 + np.log(1.0 + t / tau))


def fit_eq4(eta, free=False):
    """Eq. (4) fitted to eta at taps 0, 1, ... (scipy least squares), eta0 fixed at eta[0] unless
    `free` (as `interlock analyze` fits it: fixed); (tau, eta_inf, eta0) or None."""
    from scipy.optimize import curve_fit
    eta = np.asarray(eta, dtype=float)
    t = np.arange(len(eta), dtype=float)
    try:
        if free:
            p, _ = curve_fit(eq4, t, eta, p0=(eta[-1] + 0.01, eta[0], 5.0),
                             bounds=([0.0, 0.0, 1e-3], [1.0, 1.0, 1e6]), maxfev=20000)
            return p[2], p[0], p[1]
        p, _ = curve_fit(lambda x, inf, tau: eq4(x, inf, eta[0], tau), t, eta, p0=(eta[-1] + 0.01, 5.0),
                         bounds=([0.0, 1e-3], [1.0, 1e6]), maxfev=20000)
        return p[1], p[0], eta[0]
    except (RuntimeError, ValueError):
        return None


def analyze(path, binary=None, up_to=None):
    """`interlock analyze PATH --json`: the summary, the eq. (4) fit, with units; with up_to, of
    the run as it stood after that tap (`--up-to`)."""
    extra = ["--up-to", str(up_to)] if up_to is not None else []
    out = subprocess.run([binary or BIN, "analyze", path, "--json", *extra], check=True, capture_output=True, text=True)
    return json.loads(out.stdout)


def plan(scene_path, sets=(), binary=None, placement=False, seed=None, taps=None):
    """`interlock plan SCENE --json` with --set overrides: dt, contact_time, gamma_n, mass, ...;
    placement=True adds the grain's child spheres and inertia, the container, the effective
    scene text and the fill's initial placement (`--placement`)."""
    cmd = [binary or BIN, "plan", scene_path, "--json"] + (["--placement"] if placement else [])
    cmd += (["--seed", str(seed)] if seed is not None else []) + (["--taps", str(taps)] if taps is not None else [])
    for s in sets:
        cmd += ["--set", s]
    return json.loads(subprocess.run(cmd, check=True, capture_output=True, text=True).stdout)


def plan_of_run(path, binary=None):
    """The plan of the scene a run file records (its effective scene, overrides applied)."""
    with h5py.File(path, "r") as f:
        text = f.attrs["scene"]
    with tempfile.NamedTemporaryFile("w", suffix=".toml", delete=False) as tmp:
        tmp.write(text)
    try:
        return plan(tmp.name, binary=binary)
    finally:
        os.remove(tmp.name)


# The columns of a peer's kinetic-energy trace (OUT.trace.csv of lammps_run.py and yade_run.py,
# read by validation/settling.py): step, time, kinetic energy per grain, fastest point.
TRACE_COLUMNS = ["step", "time_s", "ke_per_grain_J", "max_speed_m_per_s"]

SUMMARY_COLUMNS = ["eta", "eta_bulk", "Z", "C", "mu_r", "wall_contacts", "relax_reached_rest", "relax_time", "time",
                   "steps", "wall_seconds"]


def write_peer_run(path, plan, engine, version, dt, taps, snapshots, centres, radii, mass, scene_file, overrides,
                   complete=True):
    """A run of another code in interlock's layout (docs/output.md, "Run files from another code"):
    `plan` the scene's `interlock plan --json --placement`, `taps` name -> one value per rest state,
    `snapshots` a list of dicts (tap, position, orientation, velocity, angular_velocity, contacts,
    neighbours, and optionally forces: normal forces over m g), the grain's body-frame child centres
    and radii and its mass. Written to PATH.tmp, then renamed: a reader never sees half a file."""
    tmp = path + ".tmp"
    with h5py.File(tmp, "w") as f:
        # Strings as interlock writes them: variable-length, ASCII character set (UTF-8 bytes).
        text = {"scene": plan["scene_text"], "scene_file": scene_file, "engine": engine, "version": version,
                "effects": " ".join(plan["effects"]), "overrides": overrides}
        for key, value in text.items():
            f.attrs.create(key, value.encode("utf-8"), dtype=h5py.string_dtype("ascii"))
        f.attrs["seed"] = np.uint64(plan["seed"])
        f.attrs["dt"] = float(dt)
        f.attrs["threads"] = np.uint64(1)
        f.attrs["complete"] = np.uint64(1 if complete else 0)
        g = f.create_group("grain")
        g.attrs["sphericity"] = float(plan["sphericity"])
        g.attrs["diameter"] = float(plan["diameter"])
        g["child_centers"] = centres
        g["child_radii"] = radii
        g["mass"] = np.array([mass])
        g["inertia"] = np.array(plan["inertia"])
        c = f.create_group("container")
        c["radius"] = np.array([plan["container"]["radius"]])
        c["floor_z"] = np.array([plan["container"]["floor_z"]])
        t = f.create_group("taps")
        for key, values in taps.items():
            t[key] = np.array(values, dtype=float)
        f.create_group("forces")  # present even without forces, as in interlock's own files
        for s in snapshots:
            name = f"{s['tap']:05d}"
            sg = f.create_group(f"snapshots/{name}")
            for key in ("position", "orientation", "velocity", "angular_velocity"):
                sg[key] = s[key]
            sg["grain_id"] = np.arange(len(s["position"]), dtype=np.int32)
            sg["contacts"] = np.asarray(s["contacts"], dtype=np.int32)
            sg["neighbours"] = np.asarray(s["neighbours"], dtype=np.int32)
            if s.get("forces") is not None:
                f[f"forces/{name}/normal_over_mg"] = s["forces"]
    os.replace(tmp, path)


def write_block(path, begin, end, block):
    """Put `block` (text starting with `begin`, ending with `end`) into the document at `path`:
    in place of the block already between those markers, else appended."""
    text = open(path).read()
    if begin in text:
        text = text[:text.index(begin)] + block + text[text.index(end) + len(end):]
    else:
        text = text.rstrip("\n") + "\n\n" + block + "\n"
    open(path, "w").write(text)


def summary(path):
    """A compact, committable summary of a run: who ran it, its per-rest-state columns that the
    reports use, and its cost (a few kB, where the run file holds a checkpoint and snapshots)."""
    run = read_run(path)
    return dict(code=str(run["engine"]), phi=run["phi"], seed=run["seed"], grains=run["grains"], dt=run["dt"],
                version=str(run["version"]), overrides=str(run["overrides"]), complete=run["complete"],
                taps={k: [None if not np.isfinite(x) else float(x) for x in run["taps"][k]]
                      for k in SUMMARY_COLUMNS if k in run["taps"]})


def holder(path):
    """The pid of the live `interlock run` writing this file (its lock file names it), or None."""
    try:
        pid = int(open(path + ".lock").read().split()[0])
        return pid if "interlock" in open(f"/proc/{pid}/cmdline").read() else None
    except (OSError, ValueError, IndexError):
        return None


def status(paths, recent=50):
    """One line per run file: taps done of those planned, relaxations at rest, steps, the run's own
    wall hours, seconds per tap over its last `recent` taps, the hours left at that pace, and
    whether a process is writing it. Reads files in progress (each is a complete rest state)."""
    print(f"{'run':28} {'taps':>9} {'at rest':>9} {'steps (M)':>9} {'hours':>6} {'s/tap':>6} {'left (h)':>8}  state")
    for path in paths:
        name = os.path.basename(path).removesuffix(".h5")
        try:
            run = read_run(path)
        except (OSError, KeyError) as e:
            print(f"{name:28} unreadable now: {e}")
            continue
        taps = run["taps"]
        planned = int(run["scene"].get("tapping", {}).get("taps", 0))  # the recorded scene has the overrides in it
        writer = holder(path)
        if "eta" not in taps or not len(taps["eta"]):
            print(f"{name:28} {'fill':>9} {'':>9} {'':>9} {'':>6} {'':>6} {'':>8}  {'writing' if writer else 'stopped'}")
            continue
        done = len(taps["eta"]) - 1
        wall = taps["wall_seconds"]
        k = min(recent, done)
        pace = (wall[-1] - wall[-1 - k]) / k if k > 0 else float("nan")
        left = "done" if run["complete"] else f"{(planned - done) * pace / 3600:.1f}" if k > 0 else "?"
        rest = taps.get("relax_reached_rest", np.array([]))
        state = "complete" if run["complete"] else f"writing (pid {writer})" if writer else "stopped"
        print(f"{name:28} {f'{done}/{planned}':>9} {f'{int(np.nansum(rest))}/{len(rest)}':>9} {taps['steps'][-1] / 1e6:9.2f}"
              f" {wall[-1] / 3600:6.2f} {pace:6.1f} {left:>8}  {state}")


def motion(paths, binary=None):
    """Which grains still move in each run file's last snapshot: those whose fastest point,
    |v| + |omega| r_b (r_b the grain's bounding radius, as the rest criterion takes it), is above the
    rest criterion's speed (the run's own relax.max_speed, from its recorded scene); their number, how
    many are in the top fifth of the pile, how many of the grains that can reach the cylinder wall
    (centre within r_b of it) move, the fastest translation and spin, and the mean contacts per
    grain of the moving and of the still grains (a grain's own count, grain-grain only)."""
    print(f"{'run':30} {'at rest':>7} {'moving':>6} {'in top 1/5':>10} {'at wall':>9} {'max |v| m/s':>11}"
          f" {'max |w| rad/s':>13} {'C moving':>8} {'C still':>7}")
    for path in paths:
        run = open_run(path)
        f, plan = run["file"], plan_of_run(path, binary)
        snap = f["snapshots"][sorted(f["snapshots"])[-1]]
        v = np.linalg.norm(snap["velocity"][:], axis=1)
        w = np.linalg.norm(snap["angular_velocity"][:], axis=1)
        z, c = snap["position"][:, 2], snap["contacts"][:]
        moving = v + w * plan["bounding_radius"] > plan["relax"]["max_speed"]
        top = z > z.min() + 0.8 * (z.max() - z.min())
        radial = np.hypot(snap["position"][:, 0], snap["position"][:, 1])
        wall = radial > f["container"]["radius"][()] - plan["bounding_radius"]  # can touch the cylinder
        rest = run["taps"].get("relax_reached_rest", [np.nan])[-1]
        mean_c = lambda m: f"{c[m].mean():.2f}" if m.any() else "–"  # noqa: E731
        print(f"{os.path.basename(path).removesuffix('.h5'):30} {'yes' if rest == 1 else 'no':>7} {int(moving.sum()):6d}"
              f" {int((moving & top).sum()):10d} {f'{int((moving & wall).sum())}/{int(wall.sum())}':>9} {v.max():11.1e} {w.max():13.2f} {mean_c(moving):>8} {mean_c(~moving):>7}")
        f.close()


if __name__ == "__main__":
    #   python3 validation/runfile.py summary RUN.h5 OUT.json
    #   python3 validation/runfile.py status RUN.h5 ...
    #   python3 validation/runfile.py motion RUN.h5 ...
    import sys
    if len(sys.argv) >= 3 and sys.argv[1] in ("status", "motion"):
        {"status": status, "motion": motion}[sys.argv[1]](sys.argv[2:])
        sys.exit(0)
    if len(sys.argv) != 4 or sys.argv[1] != "summary":
        sys.exit("usage: runfile.py summary RUN.h5 OUT.json | runfile.py status RUN.h5 ... | runfile.py motion RUN.h5 ...")
    data = summary(sys.argv[2])
    with open(sys.argv[3] + ".tmp", "w") as fh:
        json.dump(data, fh, indent=1)
    os.replace(sys.argv[3] + ".tmp", sys.argv[3])
