"""Repeatability of MHW keypoints, as the SHREC'10/'11 feature-detection benchmarks define it.

    python benchmarks/bench_keypoints.py [--meshes rocker-arm.obj spot.obj ...] [--k 300]

For each mesh the keypoints of the original are the reference. A reference
feature is repeated when the transformed shape has a feature within geodesic
radius r of its ground-truth correspondent (libigl exact geodesics on the
original). Printed: the fraction repeated for r = 1, 2 and 4 mean edge
lengths, and the number of features, under
  - rigid motion + uniform scale + renumbering (should be identical: 1.0 at r = 0),
  - Gaussian noise of 0.5 % of the mean edge length (three seeds),
  - another triangulation of the same surface (one midpoint subdivision).
"""

from __future__ import annotations

import argparse
import warnings

import numpy as np

import mhw


def mean_edge(mesh):
    e = mesh.edges
    return float(np.linalg.norm(mesh.vertices[e[:, 0]] - mesh.vertices[e[:, 1]], axis=1).mean())


def features(basis, mesh, scales=None):
    """The keypoints with no warning about the transform's accuracy (repeatability is what is measured)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", mhw.MhwWarning)
        return mhw.detect_features(basis, mesh, scales)


def detect(mesh, k, scales):
    basis = mhw.spectrum(mesh, k)
    return features(basis, mesh, scales)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--meshes", nargs="+", default=["rocker-arm.obj", "spot.obj", "fandisk.obj",
                                                     "homer.obj", "cheburashka.obj"])
    p.add_argument("--k", type=int, default=300)
    args = p.parse_args()
    # every function is called as a user calls it (one spectrum per shape, reused by every descriptor):
    # the pairs a call uses depend on its arguments alone (tests/test_same_answer.py)
    data = mhw.data.data_dir()
    radii = (1.0, 2.0, 4.0)
    print(f"{'mesh':<18}{'transformation':<28}{'features':>9}" + "".join(f"   r={r:g}h" for r in radii))
    for name in args.meshes:
        import igl

        mesh = mhw.load_mesh(data / name)
        h = mean_edge(mesh)
        basis = mhw.spectrum(mesh, args.k)
        ref = features(basis, mesh)
        scales = ref.scales

        def row(label, count, mapped, mesh=mesh, ref=ref, h=h, name=name):
            reps = [mhw.apps.repeatability(mesh, ref.vertex, mapped, r * h) for r in radii]
            print(f"{name:<18}{label:<28}{count:>9d}" + "".join(f"{x:9.3f}" for x in reps))

        print(f"{name:<18}{'reference':<28}{len(ref):>9d}")
        rng = np.random.default_rng(0)
        q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        perm = rng.permutation(mesh.n_vertices)
        moved = mhw.Mesh((mesh.vertices @ q.T * 2.5 + 1.0)[perm], np.argsort(perm)[mesh.faces])
        got = detect(moved, args.k, scales)
        same = {(int(perm[v]), int(i)) for v, i in zip(got.vertex, got.scale_index, strict=True)}
        print(f"{name:<18}{'rigid+scale+renumber':<28}{len(got):>9d}   identical: {same == ref.as_set()}")
        for seed in (1, 2, 3):
            noise = np.random.default_rng(seed).normal(scale=0.005 * h, size=mesh.vertices.shape)
            noisy = mesh.with_vertices(mesh.vertices + noise)
            got = detect(noisy, args.k, scales)
            row(f"noise 0.5% h (seed {seed})", len(got), got.vertex)
        v2, f2 = igl.upsample(np.array(mesh.vertices), np.array(mesh.faces), 1)
        fine = mhw.Mesh(v2, f2)
        got = detect(fine, args.k, scales * fine.n_vertices / mesh.n_vertices)
        keep = got.vertex < mesh.n_vertices
        mapped = got.vertex[keep]
        rest = got.vertex[~keep]
        if rest.size:
            d = np.linalg.norm(fine.vertices[rest][:, None] - mesh.vertices[None], axis=2)
            mapped = np.concatenate([mapped, d.argmin(axis=1)])
        row("midpoint subdivision (x4)", len(got), mapped)


if __name__ == "__main__":
    main()
