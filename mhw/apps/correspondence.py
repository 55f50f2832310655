"""Descriptor matching in Kim, Lipman and Funkhouser's protocol (2011, the "Princeton" curves).

Every vertex of shape A is matched to the vertex of shape B whose descriptor is
nearest (:func:`match`); the error of a match is the geodesic distance on B from
the matched vertex to the true correspondent, divided by √(area of B)
(:func:`geodesic_errors`); the curve is the fraction of matches within each
error threshold (:func:`error_curve`), usually read at :data:`THRESHOLDS`.
Keypoint detectors are compared by their repeatability (SHREC'10/'11,
:func:`keypoint_repeatability`). The pairs with ground truth come from
:mod:`mhw.apps.poses`.

Descriptors are (T, n) arrays, scales first, as :mod:`mhw.apps.signatures` returns them.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from mhw.apps.features import repeatability
from mhw.errors import InputError
from mhw.mesh.mesh import Mesh

if TYPE_CHECKING:
    from mhw.apps.poses import ShapePair

__all__ = ["THRESHOLDS", "match", "geodesic_errors", "error_curve", "fractions_within",
           "keypoint_repeatability", "surface_area"]

#: The error levels (in √area units) the field reports the curves at.
THRESHOLDS = (0.05, 0.1, 0.25)
#: Rows of A matched per block of the brute-force search (bounds its memory).
MATCH_BLOCK = 2048


def _descriptor(d: npt.ArrayLike, what: str) -> np.ndarray:
    a = np.asarray(d, dtype=np.float64)
    if a.ndim == 1:
        a = a[None, :]
    if a.ndim != 2:
        raise InputError(f"{what} must be a (T, n) descriptor, got shape {a.shape}")
    if not np.isfinite(a).all():
        raise InputError(f"{what} has NaN or infinite values; compute it with a basis that resolves "
                         "its scales (see its bound)")
    return a


def match(descriptor_a: npt.ArrayLike, descriptor_b: npt.ArrayLike) -> np.ndarray:
    """For each vertex of A the vertex of B with the nearest descriptor (Euclidean): (n_A,).

    ``descriptor_a`` (T, n_A) and ``descriptor_b`` (T, n_B). Ties go to the lower index.
    """
    a, b = _descriptor(descriptor_a, "descriptor_a"), _descriptor(descriptor_b, "descriptor_b")
    if a.shape[0] != b.shape[0]:
        raise InputError(f"the descriptors have {a.shape[0]} and {b.shape[0]} scales; they must agree")
    bb = (b * b).sum(axis=0)
    out = np.empty(a.shape[1], dtype=np.int64)
    for start in range(0, a.shape[1], MATCH_BLOCK):
        block = a[:, start:start + MATCH_BLOCK]
        # ‖a − b‖² up to the row constant ‖a‖²: ‖b‖² − 2 a·b
        out[start:start + block.shape[1]] = np.argmin(bb[None, :] - 2.0 * (block.T @ b), axis=1)
    return out


def surface_area(mesh: Mesh) -> float:
    """The total area of a triangle mesh, in its units squared (libigl's double areas / 2)."""
    import igl

    return float(igl.doublearea(np.asarray(mesh.vertices), np.asarray(mesh.faces)).sum() / 2.0)


def geodesic_errors(mesh: Mesh, truth: npt.ArrayLike, matched: npt.ArrayLike, *, geodesics: str = "heat",
                    by_sqrt_area: bool = True) -> np.ndarray:
    """Geodesic distance on ``mesh`` (shape B) between ``truth[i]`` and ``matched[..., i]``.

    ``truth`` (m,); ``matched`` (m,) or (D, m) for D matchings of the same
    vertices (several descriptors share the distance solves); the result has the
    shape of ``matched``. Divided by √(area of B) when ``by_sqrt_area`` (Kim et al.).
    ``geodesics="heat"``: libigl's heat geodesics (Crane et al. 2013; one prefactored
    solve per distinct true vertex, a few percent from the exact distance on meshes
    of good quality); ``"exact"``: libigl's exact geodesics (slower). A correct
    match has error 0 exactly.
    """
    import igl

    if mesh.dim != 2 or mesh.n_faces == 0:
        raise InputError("geodesic errors need a triangle mesh")
    t = np.asarray(truth, dtype=np.int64).ravel()
    m = np.asarray(matched, dtype=np.int64)
    one = m.ndim == 1
    m = np.atleast_2d(m)
    if m.ndim != 2 or m.shape[1] != t.size:
        raise InputError(f"matched must have shape (m,) or (D, m) with m = {t.size} (the truth's length), "
                         f"got {np.shape(matched)}")
    n = mesh.n_vertices
    if t.size and (min(t.min(), m.min()) < 0 or max(t.max(), m.max()) >= n):
        raise InputError(f"vertex indices must be in 0…{n - 1} (the vertices of shape B)")
    if geodesics not in ("heat", "exact"):
        raise InputError(f"unknown geodesics {geodesics!r}; use 'heat' or 'exact'")
    v, f = np.asarray(mesh.vertices, dtype=np.float64), np.asarray(mesh.faces, dtype=np.int64)
    out = np.zeros(m.shape)
    wrong = t[None, :] != m
    sources = np.unique(t[wrong.any(axis=0)])
    if geodesics == "heat" and sources.size:
        data = igl.HeatGeodesicsData()
        igl.heat_geodesics_precompute(v, f, data)
    for src in sources:
        rows = np.flatnonzero(t == src)
        targets = m[:, rows]
        if geodesics == "heat":
            d = np.asarray(igl.heat_geodesics_solve(data, np.array([src], dtype=np.int64)))
            out[:, rows] = np.maximum(d[targets] - d[src], 0.0)
        else:
            uniq, inv = np.unique(targets, return_inverse=True)
            d = np.asarray(igl.exact_geodesic(v, f, VS=np.array([src], dtype=np.int64), VT=uniq))
            out[:, rows] = d[inv.reshape(targets.shape)]
    out[~wrong] = 0.0
    if by_sqrt_area:
        out /= np.sqrt(surface_area(mesh))
    return out[0] if one else out


def error_curve(errors: npt.ArrayLike, thresholds: npt.ArrayLike | None = None) -> np.ndarray:
    """The fraction of errors at most each threshold (the Princeton curve): (len(thresholds),).

    ``thresholds`` default to 0, 0.005, …, 0.25 (51 levels).
    """
    e = np.asarray(errors, dtype=np.float64).ravel()
    if e.size == 0:
        raise InputError("no errors to make a curve of")
    th = np.linspace(0.0, 0.25, 51) if thresholds is None else np.atleast_1d(np.asarray(thresholds, float))
    return (e[None, :] <= th[:, None]).mean(axis=1)


def fractions_within(errors: npt.ArrayLike) -> dict:
    """The fractions of errors within :data:`THRESHOLDS`, as ``{0.05: …, 0.1: …, 0.25: …}``."""
    return dict(zip(THRESHOLDS, error_curve(errors, THRESHOLDS).tolist(), strict=True))


def keypoint_repeatability(pair: ShapePair, keypoints_a: npt.ArrayLike, keypoints_b: npt.ArrayLike,
                           radius: float) -> float:
    """The fraction of A's keypoints with a keypoint of B within geodesic ``radius`` (SHREC'10/'11).

    ``pair`` is a :class:`mhw.apps.poses.ShapePair`; B's keypoints (vertices of B) are
    brought to A through ``pair.inverse`` and the distances are measured on A with
    libigl's exact geodesics (:func:`mhw.apps.repeatability`). ``radius`` in A's units.
    """

    kb = np.asarray(keypoints_b, dtype=np.int64)
    if kb.size and (kb.min() < 0 or kb.max() >= pair.target.n_vertices):
        raise InputError(f"keypoints_b must be vertices of shape B (0…{pair.target.n_vertices - 1})")
    return repeatability(pair.source, keypoints_a, pair.inverse[kb], radius)
