"""Contacts between the child spheres of a stored snapshot, recomputed from its geometry.

Shared by validation/figures.py (the Fig. 1-like picture) and validation/step_stability.py.
"""
import numpy as np
from scipy.spatial import cKDTree


def rotation_matrices(q):
    """Rotation matrices (N x 3 x 3) of unit quaternions q (N x 4, w x y z)."""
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


def child_contacts(snap):
    """(grain a, grain b, contact point, unit normal from b to a) for every overlapping pair of
    child spheres of different grains; the point is the middle of the overlap, as in the engines."""
    p, r, g = children(snap)
    out = []
    for a, b in sorted(cKDTree(p).query_pairs(2 * r.max())):
        if g[a] == g[b]:
            continue
        d = p[a] - p[b]
        dist = np.linalg.norm(d)
        if dist < r[a] + r[b]:
            n = d / dist
            out.append((g[a], g[b], p[b] + n * (r[b] - 0.5 * (r[a] + r[b] - dist)), n))
    return out
