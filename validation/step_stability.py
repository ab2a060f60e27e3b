#!/usr/bin/python3
"""Is a pile at rest a stable fixed point of the time step?  Linear stability of a packing.

    /usr/bin/python3 validation/step_stability.py RUN.h5 [--snapshot KEY] [--n 10 20 40] [--json]

The time step dt = t_c/n is chosen from one contact (t_c of the lightest pair, docs/physics.md).
In a pile a grain touches several neighbours at once, so the stiffest collective mode of the
contact network is faster than one contact. This script linearises the DEM's equations of
motion about a stored snapshot and asks whether the DEM's step (velocity Verlet whose forces
use the extrapolated velocity v + a dt, src/engine/dem) is stable there:

  - contacts: every overlapping pair of child spheres of different grains, and every child that
    overlaps the floor or the cylinder wall, as in the engine (the container at rest);
  - per contact, the normal spring k_n and dashpot gamma_n along n (gamma_n from the pair's
    translational mass, as the engine's grain and wall laws), and the viscous tangential law
    -k_t v_t in the tangent plane (below the Coulomb bound, as in a pile at rest); the force
    acts at the contact point, so it couples translation and rotation of both grains;
  - the mass matrix: m for translation and the grain's inertia tensor in the world frame;
  - the geometric stiffness of the pre-loaded contacts (F/r ~ 10 N/m against k_n = 1e6 N/m) is
    left out.

With A = M^-1 K and B = M^-1 C the step maps (x, v, a) linearly:
    v_h = v + a dt/2, x' = x + v_h dt, a' = -A x' - B (v_h + a dt/2), v' = v_h + a' dt/2.
The packing at rest is a stable state of the step only if every eigenvalue of that map has
modulus at most 1. The shipped step takes both dashpots implicitly (contact.implicit_dashpots):
each contact direction's dashpot force is then a state of its own (implicit_step_matrix), and
the script prints the growth of both schemes. A free mode (a rattler, with no contact) neither
grows nor decays but drifts; the estimate below then reads 1 + 2 ln 2 / iterations. The script iterates the map from a random disturbance and prints, for each n,
its growth per step (the largest modulus), with the network's fastest undamped frequency and
fastest damping rates (normal and tangential dashpots) times dt: for one degree of freedom the
step is stable iff omega dt < 2 and c dt < 1 (roughly; both together lower the bound).
"""
import argparse
import json
import math
import sys

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

import runfile
from runfile import plan_of_run, rotation_matrices
from snapshot_contacts import child_contacts, children


def quat_matrix(q):
    return rotation_matrices(q)[0]


def contacts(snap, floor_z, radius):
    """(grain i, grain j or -1 for a wall, point, normal on i) for every overlap in the snapshot."""
    p, r, g = children(snap)
    out = child_contacts(snap)
    for a in range(len(p)):
        if p[a, 2] - r[a] < floor_z:
            out.append((g[a], -1, np.array([p[a, 0], p[a, 1], floor_z]), np.array([0.0, 0.0, 1.0])))
        rho = math.hypot(p[a, 0], p[a, 1])
        if rho + r[a] > radius:
            radial = np.array([p[a, 0] / rho, p[a, 1] / rho, 0.0])
            out.append((g[a], -1, p[a] + radial * (radius - rho), -radial))
    return out


def step_matrix(A, B, h):
    """The DEM's step for a = -A x - B v, in the scaled state (x, h v, h^2 a): every block is
    dimensionless and of order one (unscaled, a ~ 1e10 x and ARPACK returns spurious values)."""
    I = sp.identity(A.shape[0], format="csr")
    ax = -A
    av = -h * A - B
    aa = -0.5 * h * h * A - h * B
    top = sp.hstack([I, I, 0.5 * I])
    mid = sp.hstack([0.5 * h * h * ax, I + 0.5 * h * av, 0.5 * I + 0.5 * aa])
    bot = sp.hstack([h * h * ax, h * av, aa])
    return sp.vstack([top, mid, bot]).tocsr()


def implicit_step_matrix(A, J, Minv, c, y, h):
    """The shipped step (contact.implicit_dashpots = true): the spring as in step_matrix, and each
    contact direction's dashpot force a state of its own, F' = (y F - c J v_pred) / (1 + y), with
    y = c D h / 2 (D the contact's network mobility bound, as the engines compute it) and
    v_pred = v + a h/2 + a h/2 (the velocity the engines extrapolate). State (x, h v, h^2 a, f),
    f = h^2 F / m_ref (an acceleration-scale force), so that every block is of order one."""
    n = A.shape[0]
    m = J.shape[0]
    I = sp.identity(n, format="csr")
    keep = sp.diags(y / (1 + y))
    mref = 1.0 / Minv.diagonal()[0]
    # x' = x + hv + a2/2 (scaled); h v_pred = hv + a2, so the dashpot sees hv and a2 alike:
    # f' = keep f - (h / m_ref) c/(1+y) J (hv + a2); a2' = -h^2 A x' + m_ref Minv J^T f'.
    fv = -(h / mref) * sp.diags(c / (1 + y)) @ J
    back = mref * (Minv @ J.T)  # n x m
    ax = -h * h * A
    a_v = ax + back @ fv
    a_a = 0.5 * ax + back @ fv
    a_f = back @ keep
    # v' h = hv + (a2 + a2') / 2
    top = sp.hstack([I, I, 0.5 * I, sp.csr_matrix((n, m))])
    mid = sp.hstack([0.5 * ax, I + 0.5 * a_v, 0.5 * I + 0.5 * a_a, 0.5 * a_f])
    bot = sp.hstack([ax, a_v, a_a, a_f])
    frc = sp.hstack([sp.csr_matrix((m, n)), fv, fv, keep])
    return sp.vstack([top, mid, bot, frc]).tocsr()


def growth_per_step(step, iterations):
    """Iterate the linear map from a random state (what the engine does to a small disturbance):
    after a transient the norm grows by the largest |eigenvalue| per step. (ARPACK does not
    converge when sliding is undamped: k_t = 0 leaves a large eigenspace at exactly 1.)"""
    y = np.random.default_rng(1).standard_normal(step.shape[0])
    y /= np.linalg.norm(y)
    logs = []
    for _ in range(iterations):
        y = step @ y
        norm = np.linalg.norm(y)
        logs.append(math.log(norm))
        y /= norm
    return math.exp(np.mean(logs[len(logs) // 2:]))


def self_test():
    """One degree of freedom, where the limits are known in closed form (docs/physics.md): the
    undamped step is stable iff omega dt < 2, the viscous one iff c dt < 1."""
    one = sp.csr_matrix(np.ones((1, 1)))
    zero = sp.csr_matrix((1, 1))
    cases = [("omega dt = 1.9, no damping", 1.9 ** 2 * one, zero, False),
             ("omega dt = 2.1, no damping", 2.1 ** 2 * one, zero, True),
             ("c dt = 0.95, no spring", zero, 0.95 * one, False),
             ("c dt = 1.05, no spring", zero, 1.05 * one, True),
             ("omega dt = 0.3, c dt = 0.5", 0.09 * one, 0.5 * one, False)]
    failed = 0
    for name, A, B, unstable in cases:
        g = growth_per_step(step_matrix(A, B, 1.0), 2000)
        ok = (g > 1.001) == unstable
        failed += not ok
        print(f"{'ok  ' if ok else 'FAIL'} {name}: growth per step {g:.4f} ({'unstable' if unstable else 'stable'} expected)")
    # The implicit dashpot, one degree of freedom (m = 1, J = 1, D = 1/m): alone it is stable for
    # any c dt, the explicit limit c dt < 1 included. With the spring (explicit, and the velocity
    # extrapolated with the previous force) it is not unconditional: omega dt = 0.5 is stable at
    # c dt = 5 (growth 0.956) but not at c dt = 50 (1.169), the undamped limit omega dt < 2 stays.
    # (A contact at t_c/10 has omega dt = 0.34 and c dt = 0.27, times the network's factor in y.)
    for name, w, c, unstable in [("implicit, c dt = 1.05, no spring", 0.0, 1.05, False),
                                 ("implicit, c dt = 50, no spring", 0.0, 50.0, False),
                                 ("implicit, omega dt = 0.5, c dt = 5", 0.5, 5.0, False),
                                 ("implicit, omega dt = 0.5, c dt = 50", 0.5, 50.0, True),
                                 ("implicit, omega dt = 2.1, c dt = 0.01", 2.1, 0.01, True)]:
        step = implicit_step_matrix(w * w * one, one, one, np.array([c]), np.array([0.5 * c]), 1.0)
        g = growth_per_step(step, 2000)
        ok = (g > 1.001) == unstable
        failed += not ok
        print(f"{'ok  ' if ok else 'FAIL'} {name}: growth per step {g:.4f} ({'unstable' if unstable else 'stable'} expected)")
    return 1 if failed else 0


def analyse(run, snapshot=None, ns=(10, 14, 20, 40), tangential_damping=None, iterations=4000):
    """The linearised step about one snapshot of a run file, for each n of dt = t_c/n."""
    f = runfile.open_run(run)["file"]
    key = snapshot or sorted(f["snapshots"].keys())[-1]
    snap = f["snapshots"][key]
    mass = float(f["grain/mass"][0])
    inertia = f["grain/inertia"][:]
    # The program's own constants for the run's scene (`interlock plan --json`): k_n, k_t, the
    # smallest effective mass m_min and its contact time t_c (dt = t_c/n), and γ_n of a central
    # grain pair (m/2; the wall law's, of mass m, is √2 times it: γ_n ∝ √(m_eff k_n)).
    plan = plan_of_run(run)
    k_n = plan["k_n"]
    k_t = (plan["k_t"] or 0.0) if tangential_damping is None else tangential_damping
    offset = np.linalg.norm(f["grain/child_centers"][:], axis=1).max()
    m_min = plan["smallest_effective_mass"]
    t_c = plan["contact_time"]
    gamma = {False: plan["gamma_n_continuum"], True: math.sqrt(2.0) * plan["gamma_n_continuum"]}
    pos = snap["position"][:]
    quats = snap["orientation"][:]
    count = len(pos)
    cs = contacts(snap, float(f["container/floor_z"][0]), float(f["container/radius"][0]))
    rows, cols, kv, cv, tv = [], [], [], [], []
    # The implicit scheme's ingredients: one Jacobian row per contact direction, its dashpot
    # coefficient, and its network mobility D = (contacts of i + contacts of j) x the body's
    # mobility along that direction (normal: 1/m + d_max^2/I_min, tangential: 1/m + rho^2/I_min;
    # a wall contact counts the grain alone), as src/contact/contact_law.hpp (bodyMobility).
    i_min = np.linalg.eigvalsh(inertia).min()
    bounding = (np.linalg.norm(f["grain/child_centers"][:], axis=1) + f["grain/child_radii"][:]).max()
    mob_n = 1.0 / mass + offset ** 2 / i_min
    mob_t = 1.0 / mass + bounding ** 2 / i_min
    per_grain = np.zeros(count)
    for i, j, _, _ in cs:
        per_grain[i] += 1
        if j >= 0:
            per_grain[j] += 1
    jrows, jcols, jvals, coeff, mobility = [], [], [], [], []
    for i, j, point, normal in cs:
        t1 = np.cross(normal, [1.0, 0.0, 0.0] if abs(normal[0]) < 0.9 else [0.0, 1.0, 0.0])
        t1 /= np.linalg.norm(t1)
        t2 = np.cross(normal, t1)
        shared = max(per_grain[i], 1) + (max(per_grain[j], 1) if j >= 0 else 0)
        for direction, stiff, damp in [(normal, k_n, gamma[j < 0]), (t1, 0.0, k_t), (t2, 0.0, k_t)]:
            jac = {i: np.concatenate([direction, np.cross(point - pos[i], direction)])}
            if j >= 0:
                jac[j] = -np.concatenate([direction, np.cross(point - pos[j], direction)])
            row = len(coeff)
            for a, ja in jac.items():
                for u in range(6):
                    jrows.append(row)
                    jcols.append(6 * a + u)
                    jvals.append(ja[u])
            coeff.append(damp)
            mobility.append(shared * (mob_n if stiff else mob_t))
            for a, ja in jac.items():
                for b, jb in jac.items():
                    block = np.outer(ja, jb)
                    for u in range(6):
                        for v in range(6):
                            rows.append(6 * a + u)
                            cols.append(6 * b + v)
                            kv.append(stiff * block[u, v])
                            cv.append(damp * block[u, v])
                            tv.append(damp * block[u, v] if stiff == 0.0 else 0.0)
    dof = 6 * count
    K = sp.csr_matrix((kv, (rows, cols)), shape=(dof, dof))
    C = sp.csr_matrix((cv, (rows, cols)), shape=(dof, dof))
    Ct = sp.csr_matrix((tv, (rows, cols)), shape=(dof, dof))
    minv = np.zeros(dof)
    for g in range(count):
        R = quat_matrix(quats[g])
        world = R @ inertia @ R.T
        if np.allclose(world, np.diag(np.diag(world)), rtol=0, atol=1e-12 * np.abs(world).max()):
            minv[6 * g:6 * g + 6] = np.concatenate([np.full(3, 1.0 / mass), 1.0 / np.diag(world)])
        else:
            raise SystemExit("step_stability.py: anisotropic grains are not handled (inertia not diagonal in the world)")
    Minv = sp.diags(minv)
    A = (Minv @ K).tocsr()
    B = (Minv @ C).tocsr()
    # Fastest undamped mode of the network: omega_max^2 = largest eigenvalue of M^-1/2 K M^-1/2.
    s = sp.diags(np.sqrt(minv))
    w2 = spla.eigsh((s @ K @ s).tocsc(), k=1, which="LA", return_eigenvectors=False)[0]
    omega1 = math.sqrt(k_n / m_min)  # one contact between the lightest pair

    def fastest(matrix):  # largest eigenvalue of M^-1/2 X M^-1/2 (a rate, 1/s)
        return spla.eigsh((s @ matrix @ s).tocsc(), k=1, which="LA", return_eigenvectors=False)[0]
    c_all, c_t = fastest(C), fastest(Ct)
    c_n = fastest(C - Ct)
    result = {"run": run, "k_t": k_t, "snapshot": key, "grains": count, "contacts": len(cs),
              "grain_contacts": sum(1 for c in cs if c[1] >= 0), "wall_contacts": sum(1 for c in cs if c[1] < 0),
              "omega_max_over_single_contact": math.sqrt(w2) / omega1, "steps": []}
    J = sp.csr_matrix((jvals, (jrows, jcols)), shape=(len(coeff), dof))
    coeff, mobility = np.array(coeff), np.array(mobility)
    for n in ns:
        h = t_c / n
        growth = growth_per_step(step_matrix(A, B, h), iterations)
        implicit = growth_per_step(implicit_step_matrix(A, J, Minv, coeff, 0.5 * coeff * mobility * h, h), iterations)
        result["steps"].append({"n": n, "dt": h, "omega_max_dt": math.sqrt(w2) * h, "damping_dt": c_all * h,
                                "normal_damping_dt": c_n * h, "tangential_damping_dt": c_t * h,
                                "single_contact_tangential_dt": k_t * h / m_min, "growth_per_step": growth,
                                "growth_per_step_implicit": implicit})
    return result


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("run", nargs="?")
    ap.add_argument("--snapshot", help="snapshot key (default: the last)")
    ap.add_argument("--n", type=float, nargs="+", default=[10, 14, 20, 40], help="dt = t_c/n")
    ap.add_argument("--tangential-damping", type=float, help="k_t (N s/m) instead of the run's, to ask 'what if'")
    ap.add_argument("--iterations", type=int, default=4000, help="steps of the linearised map per n")
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--self-test", action="store_true", help="check the map against the one-degree-of-freedom limits")
    args = ap.parse_args()
    if args.self_test:
        return self_test()
    if not args.run:
        ap.error("a run file is required (or --self-test)")
    result = analyse(args.run, args.snapshot, args.n, args.tangential_damping, args.iterations)
    k_t = result["k_t"]
    key = result["snapshot"]
    count = result["grains"]
    if args.json:
        print(json.dumps(result))
        return 0
    print(f"{args.run} snapshot {key}: {count} grains, {result['grain_contacts']} grain contacts, "
          f"{result['wall_contacts']} wall contacts; fastest mode of the network = "
          f"{result['omega_max_over_single_contact']:.2f} x the single contact's")
    print(f"k_t = {k_t} N s/m. c_max dt: the fastest damping rate of the network times dt (all dashpots; normal "
          "only; tangential only); k_t dt/m_min: the single-contact number interlock checks")
    print("   n   dt (s)     omega_max dt  c_max dt (all, normal, tangential)  k_t dt/m_min  growth per step: "
          "explicit dashpots, implicit (shipped)")
    for r in result["steps"]:
        print(f"{r['n']:5g}  {r['dt']:.3e}  {r['omega_max_dt']:8.3f}     {r['damping_dt']:6.3f} {r['normal_damping_dt']:6.3f} "
              f"{r['tangential_damping_dt']:6.3f}             {r['single_contact_tangential_dt']:6.3f}      "
              f"{r['growth_per_step']:9.4f}  {r['growth_per_step_implicit']:9.4f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
