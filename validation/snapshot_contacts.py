"""Contacts between the child spheres of a stored snapshot, recomputed from its geometry.

Shared by validation/figures.py (the Fig. 1-like picture) and validation/step_stability.py.
"""
import numpy as np
from scipy.spatial import cKDTree

from runfile import children, rotation_matrices  # noqa: F401  (children is re-exported)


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
