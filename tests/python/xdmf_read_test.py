#!/usr/bin/python3
"""The XDMF view read back by a real reader (meshio): a run's FILE.xdmf must give the container
mesh and, for every snapshot, each grain's data, equal to what the run file holds.

    /usr/bin/python3 tests/python/xdmf_read_test.py INTERLOCK_BINARY SCENE

It runs SCENE for 2 taps twice (with and without child spheres) into a temporary directory.
"""
import os
import subprocess
import sys
import tempfile

import h5py
import meshio
import numpy as np


def check(binary, scene, child_spheres):
    with tempfile.TemporaryDirectory() as tmp:
        out = os.path.join(tmp, "view.h5")
        subprocess.run([binary, "run", scene, "--taps", "2", "-o", out, "--no-progress",
                        "--set", f"output.child_spheres={'true' if child_spheres else 'false'}"],
                       check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        f = h5py.File(out, "r")
        radius = f["container/radius"][0]
        with meshio.xdmf.TimeSeriesReader(os.path.join(tmp, "view.xdmf")) as reader:
            points, cells = reader.read_points_cells()
            # The container: 48 wall facets (2 triangles each) and a 48-triangle floor fan, no point
            # outside the cylinder.
            assert [c.type for c in cells] == ["triangle"] and cells[0].data.shape == (144, 3), cells
            assert np.all(np.hypot(points[:, 0], points[:, 1]) <= radius * (1 + 1e-9))
            snapshots = sorted(f["snapshots"])
            assert reader.num_steps == len(snapshots), (reader.num_steps, snapshots)
            for k, name in enumerate(snapshots):
                t, data, _ = reader.read_data(k)
                snap = f["snapshots"][name]
                assert t == int(name), (t, name)
                n = len(snap["position"])
                for key in ("velocity", "angular_velocity", "orientation"):
                    assert np.array_equal(data[key], snap[key][:]), key
                assert np.array_equal(data["grain_id"], np.arange(n))
                # The per-grain contact counts average to the run's C and Z at that rest state.
                tap = int(name)
                assert np.isclose(data["contacts"].mean(), f["taps/C"][tap]), "C"
                assert np.isclose(data["neighbours"].mean(), f["taps/Z"][tap]), "Z"
                axes = [key for key in data if key.startswith("axis_")]
                assert len(axes) == (3 if child_spheres else 0), axes
                for key in axes:
                    assert np.allclose(np.linalg.norm(data[key], axis=1), 1.0), key
    print(f"XDMF read back by meshio {meshio.__version__}: child_spheres={child_spheres} ok")


if __name__ == "__main__":
    check(sys.argv[1], sys.argv[2], True)
    check(sys.argv[1], sys.argv[2], False)
