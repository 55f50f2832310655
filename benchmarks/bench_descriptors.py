"""Descriptors on deformable shapes: MHW, HKS, SI-HKS and WKS in Kim et al.'s protocol.

For every pair of :func:`mhw.apps.poses.shape_pairs` (each mesh × ``--poses`` ARAP poses ×
the kinds same / other triangulation / noise / scale), every vertex of a seeded
sample of shape A is matched to the vertex of B with the nearest descriptor, and the
geodesic error to the true correspondent (libigl's heat geodesics on B, divided by
√area B) is read at 0.05, 0.1 and 0.25. Keypoint repeatability at r = 2 mean edge
lengths (exact geodesics on A) compares the paper's MHW keypoints
(:func:`mhw.detect_features`), Sun et al.'s HKS keypoints
(:func:`mhw.apps.heat_kernel_features`) and the same 2-ring maxima of ψ_t(x, x).

Every descriptor of B uses the scales (energies) chosen on A's basis, so that the two
are compared on the same grid; all are in mhw's normalized units (mean vertex area
1), so a uniform scaling changes none of them.

    python benchmarks/bench_descriptors.py                 # the README table (about 10 min)
    python benchmarks/bench_descriptors.py --meshes spot --poses 1
    python benchmarks/bench_descriptors.py --plot data/descriptor_curves.png   # and the curves
    python benchmarks/bench_descriptors.py --fresh       # each descriptor on a spectrum of its own

One spectrum per shape serves all its descriptors, as a user reuses one; ``--fresh`` gives each
descriptor and detector a new spectrum of the same operator instead, and must print the same
figures (a call's answer does not depend on what ran before it on the spectrum).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
import warnings

import numpy as np

import mhw
from mhw.apps import correspondence, poses, signatures
from mhw.apps.features import default_feature_scales, heat_feature_scales, signature_features

MESHES = ("spot", "cow", "homer", "cheburashka", "woody")
DESCRIPTORS = ("MHW", "HKS", "SI-HKS", "WKS")
FRESH = False  # --fresh: every descriptor and detector on a new spectrum of the same operator


def own(basis):
    """``basis`` itself, or with ``--fresh`` a new spectrum of its operator and K (through the cache)."""
    return mhw.spectrum(basis.operator, basis.k) if FRESH else basis


def descriptors(basis, grid):
    """The four descriptors of a basis on ``grid`` (the scales and energies chosen on shape A)."""
    return {
        "MHW": signatures.multiscale_mhw(own(basis), grid["mhw"]).values,
        "HKS": signatures.heat_kernel_signature(own(basis), grid["hks"], divide_by_trace=True).values,
        "SI-HKS": signatures.scale_invariant_hks(own(basis), grid["si"]).values,
        "WKS": signatures.wave_kernel_signature(own(basis), grid["wks"], sigma=grid["sigma"]).values,
    }


def grid_of(basis):
    energies, sigma = signatures.wks_energies(basis)
    return {"mhw": signatures.signature_scales(basis, order=1), "hks": signatures.signature_scales(basis),
            "si": signatures.si_hks_scales(basis), "wks": energies, "sigma": sigma}


def keypoint_scales(basis):
    """Five octaves from where each detector's values are accurate (chosen on shape A)."""
    octaves = 2.0 ** np.arange(5)
    return {"MHW": default_feature_scales(basis), "HKS": heat_feature_scales(basis),
            "ψ(x,x)": signatures.signature_scales(basis, 2, order=1)[0] * octaves}


def keypoints(basis, mesh, scales):
    mhw_k = mhw.detect_features(own(basis), mesh, scales["MHW"])
    hks_k = mhw.apps.heat_kernel_features(own(basis), mesh, scales["HKS"])
    psi = mhw.mhw_signature(own(basis), scales["ψ(x,x)"]).values
    sig_k = signature_features(mesh, psi, scales["ψ(x,x)"])
    return {"MHW": np.unique(mhw_k.vertex), "HKS": np.unique(hks_k.vertex), "ψ(x,x)": np.unique(sig_k.vertex)}


def chance(pair, counts, radius, rng):
    """The repeatability of as many random vertices of B as a detector found there."""
    random_a = rng.choice(pair.source.n_vertices, size=counts[0], replace=False)
    random_b = rng.choice(pair.target.n_vertices, size=counts[1], replace=False)
    return correspondence.keypoint_repeatability(pair, random_a, random_b, radius)


def plot_curves(rows, path) -> None:
    """One panel per kind of pair: the fraction of matches within each error, per descriptor."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from mhw._files import atomic_path
    from mhw.ui.plot import correspondence_curves

    kinds = [k for k in poses.KINDS if any(r["kind"] == k for r in rows)]
    fig, axes = plt.subplots(1, len(kinds), figsize=(4.2 * len(kinds), 3.6), squeeze=False)
    th = np.linspace(0.0, 0.25, 51)
    for ax, kind in zip(axes[0], kinds, strict=True):
        errors = np.concatenate([r["errors"] for r in rows if r["kind"] == kind], axis=1)  # (D, m)
        curves = [correspondence.error_curve(e, th) for e in errors]
        correspondence_curves(th, curves, DESCRIPTORS, ax=ax, title=f"{kind} ({errors.shape[1]:,} matches)")
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=90, format="png")
    plt.close(fig)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--meshes", nargs="+", default=list(MESHES))
    ap.add_argument("--poses", type=int, default=3)
    ap.add_argument("--k", type=int, default=200, help="eigenpairs per shape")
    ap.add_argument("--samples", type=int, default=1000, help="vertices of A evaluated per pair (0: all)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--plot", help="also write the curves of each kind of pair to this PNG")
    ap.add_argument("--fresh", action="store_true", help="each descriptor and detector on a spectrum of its own")
    args = ap.parse_args(argv)
    global FRESH
    FRESH = args.fresh
    # every function is called as a user calls it (one spectrum per shape, reused by every descriptor):
    # the pairs a call uses depend on its arguments alone (tests/test_same_answer.py)
    caught = warnings.catch_warnings(record=True)
    seen = caught.__enter__()
    warnings.simplefilter("always", mhw.MhwWarning)
    # the sample and the chance draws from streams of their own, so that a detector finding one keypoint
    # more on one shape moves neither another shape's sample nor its own chance
    samples = np.random.default_rng(args.seed)
    draws = np.random.default_rng([args.seed, 1])
    rows, start = [], time.perf_counter()
    print(f"# K = {args.k}, Sun et al.'s full range of scales (signature_scales), "
          f"{args.poses} poses per mesh, {args.samples or 'all'} sample vertices per pair, "
          "heat geodesics on B; fractions of matches within 0.05 / 0.1 / 0.25 √area", flush=True)
    head = ["pair", "n_B", "dist."] + [f"{d} {t}" for d in DESCRIPTORS for t in ("5%", "10%", "25%")] \
        + ["rep MHW", "rep HKS", "rep ψ", "#kp MHW/HKS/ψ", "chance MHW/HKS"]
    print(" | ".join(head), flush=True)
    for name in args.meshes:
        mesh = mhw.load_mesh(os.path.join(mhw.data.data_dir(), f"{name}.obj"))
        basis_a = mhw.spectrum(mesh, args.k)
        grid = grid_of(basis_a)
        desc_a = descriptors(basis_a, grid)
        scales = keypoint_scales(basis_a)
        kp_a = keypoints(basis_a, mesh, scales)
        radius = 2.0 * poses.mean_edge_length(mesh)
        n = mesh.n_vertices
        sample = np.sort(samples.choice(n, size=min(args.samples, n), replace=False)) if args.samples \
            else np.arange(n)
        for pair in poses.shape_pairs(mesh, poses=args.poses, seed=args.seed, name=name):
            basis_b = mhw.spectrum(pair.target, args.k)
            desc_b = descriptors(basis_b, grid)
            matched = np.stack([correspondence.match(desc_a[d][:, sample], desc_b[d]) for d in DESCRIPTORS])
            errors = correspondence.geodesic_errors(pair.target, pair.truth[sample], matched)
            fr = {d: correspondence.fractions_within(errors[i]) for i, d in enumerate(DESCRIPTORS)}
            kp_b = keypoints(basis_b, pair.target, scales)
            rep = {k: correspondence.keypoint_repeatability(pair, kp_a[k], kp_b[k], radius) for k in kp_a}
            for k in ("MHW", "HKS"):
                rep[f"chance {k}"] = chance(pair, (len(kp_a[k]), len(kp_b[k])), radius, draws)
            row = {"pair": pair.name, "kind": pair.kind, "mesh": name, "n_b": pair.target.n_vertices,
                   "errors": errors,
                   "distortion": pair.distortion, "fractions": fr, "rep": rep,
                   "counts": {k: (len(kp_a[k]), len(kp_b[k])) for k in kp_a}}
            rows.append(row)
            cells = [pair.name, str(row["n_b"]), f"{pair.distortion:.3f}"]
            cells += [f"{fr[d][t]:.2f}" for d in DESCRIPTORS for t in correspondence.THRESHOLDS]
            cells += [f"{rep[k]:.2f}" for k in ("MHW", "HKS", "ψ(x,x)")]
            cells += ["/".join(str(len(kp_a[k])) for k in ("MHW", "HKS", "ψ(x,x)"))]
            cells += [f"{rep['chance MHW']:.2f}/{rep['chance HKS']:.2f}"]
            print(" | ".join(cells), flush=True)
    print(f"\n# means over pairs ({time.perf_counter() - start:.0f} s in all)")
    print("kind | pairs | " + " | ".join(f"{d} {t}" for d in DESCRIPTORS for t in ("5%", "10%", "25%"))
          + " | rep MHW | rep HKS | rep ψ")
    for kind in [*poses.KINDS, "all"]:
        sel = [r for r in rows if kind in ("all", r["kind"])]
        if not sel:
            continue
        cells = [kind, str(len(sel))]
        cells += [f"{np.mean([r['fractions'][d][t] for r in sel]):.3f}" for d in DESCRIPTORS
                  for t in correspondence.THRESHOLDS]
        cells += [f"{np.mean([r['rep'][k] for r in sel]):.3f}" for k in ("MHW", "HKS", "ψ(x,x)")]
        print(" | ".join(cells))
    print("\n# keypoint repeatability at r = 2 mean edge lengths, ARAP poses of the same triangulation, per mesh")
    print("mesh | MHW | HKS | ψ(x,x) | MHW ≥ HKS | keypoints A MHW/HKS/ψ | chance MHW/HKS")
    for name in args.meshes:
        sel = [r for r in rows if r["mesh"] == name and r["kind"] == "same"]
        if sel:
            m_, h_, s_, cm, ch = (np.mean([r["rep"][k] for r in sel])
                                  for k in ("MHW", "HKS", "ψ(x,x)", "chance MHW", "chance HKS"))
            counts = "/".join(str(sel[0]["counts"][k][0]) for k in ("MHW", "HKS", "ψ(x,x)"))
            print(f"{name} | {m_:.3f} | {h_:.3f} | {s_:.3f} | {'yes' if m_ >= h_ else 'no'} | {counts} | "
                  f"{cm:.3f}/{ch:.3f}")
    caught.__exit__(None, None, None)
    if args.plot:
        plot_curves(rows, args.plot)
        print(f"\n# curves written to {args.plot}")
    ours = [w for w in seen if issubclass(w.category, mhw.MhwWarning)]
    print(f"\n# mhw warnings during the run: {len(ours)}" + (f"; the first: {ours[0].message}" if ours else ""))
    return 0


if __name__ == "__main__":
    sys.exit(main())
