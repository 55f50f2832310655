"""Multi-scale feature detection with the MHW (paper Section 6.2, Fig. 8).

Features are local extrema of the wavelet response over space (a vertex and its
one-ring) and scale (the adjacent scales), as in SIFT, kept when the response
exceeds σ = mean(‖W_t‖), the paper's threshold.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt
import scipy.sparse as sp

from mhw._files import atomic_write_text
from mhw.apps.signatures import heat_kernel_signature, signature_scales
from mhw.errors import InputError, InputTypeError
from mhw.mesh.mesh import Mesh
from mhw.mesh.repair import vertex_adjacency
from mhw.spectral.harmonics import Spectrum, check_spectrum
from mhw.wavelets.bounds import ACCURACY
from mhw.wavelets.kernels import as_scales
from mhw.wavelets.transforms import CWTResult, check_mesh, cwt

if TYPE_CHECKING:
    import pyvista

__all__ = ["Features", "detect_features", "default_feature_scales", "repeatability", "signature_features",
           "heat_kernel_features", "heat_feature_scales", "PAPER_SCALES", "paper_scale_range",
           "flat_scale"]


@dataclass(frozen=True)
class Features:
    """Detected features, strongest first.

    Attributes (all of length N)
    ----------------------------
    vertex : int ndarray (N,)
        Vertex index of each feature.
    t : float ndarray (N,)
        The scale t at which it was found (the paper draws it as the ball size):
        ``scales[scale_index]``.
    scale_index : int ndarray (N,)
        Index of that scale in ``scales``.
    response : float ndarray (N,)
        The wavelet response there: ‖W_v(x, t)‖ for the coordinates, W(x, t)
        for a scalar signal.
    strength : float ndarray (N,)
        The scale-normalized response that was compared across scales and
        ranks the features (see ``strength`` in :func:`detect_features`).
    position : float ndarray (N, 3)
        Vertex positions.
    scales : float ndarray (T,)
        All scales searched.
    threshold : float ndarray (T,)
        The threshold used at each scale.
    bound : float ndarray (T,) or (T, c)
        The proven bound of the M-norm error of the CWT at each scale
        (:attr:`mhw.wavelets.CWTResult.bound`) the responses were read from.
    """

    vertex: np.ndarray
    t: np.ndarray
    scale_index: np.ndarray
    response: np.ndarray
    strength: np.ndarray
    position: np.ndarray
    scales: np.ndarray
    threshold: np.ndarray
    bound: np.ndarray = field(default_factory=lambda: np.zeros(0))

    def __len__(self) -> int:
        return int(self.vertex.shape[0])

    def as_set(self) -> set[tuple[int, int]]:
        """{(vertex, scale_index)}: what two detections must share to be identical."""
        return set(zip(self.vertex.tolist(), self.scale_index.tolist(), strict=True))

    def to_csv(self, path: str | os.PathLike, *, overwrite: bool = False) -> None:
        """Write ``vertex, t, response, strength, x, y, z`` rows atomically; an existing file only
        with ``overwrite=True``."""
        lines = ["vertex,t,response,strength,x,y,z"]
        for v, t, r, g, p in zip(self.vertex, self.t, self.response, self.strength,
                                 self.position, strict=True):
            lines.append(f"{v},{t:.10g},{r:.10g},{g:.10g},{p[0]:.10g},{p[1]:.10g},{p[2]:.10g}")
        atomic_write_text(path, "\n".join(lines) + "\n", overwrite=overwrite)

    def point_fields(self, *, k: int | None = None) -> dict:
        """The keyword arguments of :func:`mhw.save_mesh` that write the keypoints as a point set
        (``mhw.Mesh(features.position)``): ``fields`` ``vertex``, ``t``, ``scale_index``, ``response``
        and ``strength`` per keypoint, and ``field_data`` (``feature_scales``, ``feature_threshold``,
        ``feature_bound`` flattened row by row, ``k`` when given)."""
        data: dict[str, float | np.ndarray] = {"feature_scales": self.scales, "feature_threshold": self.threshold,
                                               "feature_bound": self.bound}
        if k is not None:
            data["k"] = int(k)
        fields = {"vertex": self.vertex, "t": self.t, "scale_index": self.scale_index,
                  "response": self.response, "strength": self.strength}
        return {"fields": fields, "field_data": data}

    def to_pyvista(self, mesh: Mesh, *, k: int | None = None) -> pyvista.DataSet:
        """The keypoints as a ``pyvista.PolyData`` of points (ParaView draws them with its glyphs), with
        their arrays (:meth:`point_fields`). ``mesh`` is the one they were found on, checked."""
        import pyvista as pv

        from mhw.mesh.convert import as_mesh
        from mhw.mesh.fields import field_record, fields_to_pyvista

        mesh = as_mesh(mesh)
        vertex = np.asarray(self.vertex, dtype=np.int64)
        if vertex.size and (vertex.max() >= mesh.n_vertices or
                            not np.array_equal(mesh.vertices[vertex], np.asarray(self.position))):
            raise InputError(f"these {len(self)} features were not found on this mesh ({mesh!r}): their "
                             "positions are not its vertices'; pass the mesh they were detected on")
        parts = self.point_fields(k=k)
        if not len(self):  # no keypoints: an empty point set, with the field data
            poly = pv.PolyData(np.zeros((0, 3)))
            for name, value in field_record(field_data=parts["field_data"]).items():
                poly.field_data[name] = value
            return poly
        return fields_to_pyvista(Mesh(self.position), **parts)

    def __repr__(self) -> str:
        return f"Features({len(self)} features over {self.scales.size} scales)"


#: The paper's scales (Section 6: t = 10 … 640, normalized units): the default feature scales and
#: the viewer's slider span them.
PAPER_SCALES = (10.0, 640.0)


def flat_scale(spectrum: Spectrum) -> float:
    """Sun et al.'s 4 ln 10 / λ_2 (normalized units), beyond which the heat kernel is within 1e-4
    of its mean and every field is flat; λ_2 is the first non-zero eigenvalue of the pairs as made,
    or Weyl's 4π / area without them (eigen-free)."""
    spectrum = check_spectrum(spectrum)
    if spectrum.k > spectrum.zero_count:
        lam2 = float(spectrum.values[spectrum.zero_count])
    else:
        lam2 = 4 * math.pi / float(spectrum.mass.sum())
    return 4 * math.log(10) / lam2 if lam2 > 0 else math.inf


def paper_scale_range(spectrum: Spectrum) -> tuple[float, float]:
    """:data:`PAPER_SCALES` cut at :func:`flat_scale` (and never below a factor 10 above 10):
    the range of the default feature scales and of the viewer's slider."""
    lo, hi = PAPER_SCALES
    return lo, max(min(hi, flat_scale(spectrum)), 10 * lo)


def default_feature_scales(spectrum: Spectrum, levels: int = 5) -> np.ndarray:
    """``levels`` geometric scales over :func:`paper_scale_range`: t = 10 … 640 normalized units
    on a shape large enough to change over them (10, 28.3, 80, 226, 640 by default).

    They depend on the mesh alone (through λ_2 or its area), never on how many pairs the
    spectrum holds: where the pairs do not resolve the finest, :func:`mhw.apply_kernel`'s
    ``"auto"`` route adds what they leave out, as for any scale.
    """
    if isinstance(levels, bool) or not isinstance(levels, (int, np.integer)) or levels < 1:
        raise InputError(f"levels must be a whole number ≥ 1, got {levels!r}")
    lo, hi = paper_scale_range(spectrum)
    return np.geomspace(lo, hi, int(levels)) if levels > 1 else np.array([lo])


def _neighbour_max(adj: sp.csr_matrix, values: np.ndarray) -> np.ndarray:
    """max over each vertex's neighbours of ``values`` (T, n) → (T, n); −inf without neighbours."""
    out = np.full(values.shape, -np.inf)
    has = np.diff(adj.indptr) > 0
    starts = adj.indptr[:-1][has]
    gathered = values[:, adj.indices]
    out[:, has] = np.maximum.reduceat(gathered, starts, axis=1)
    return out


def _maxima(r: np.ndarray, adj: sp.csr_matrix) -> np.ndarray:
    """Boolean (T, n): strict maxima of r over the vertex, its ring and the adjacent scales."""
    ring = _neighbour_max(adj, r)
    is_max = r > ring
    nb = np.maximum(r, ring)  # max over closed ring at each scale
    lower = np.full_like(r, -np.inf)
    upper = np.full_like(r, -np.inf)
    lower[1:] = nb[:-1]
    upper[:-1] = nb[1:]
    return is_max & (r > lower) & (r > upper)


def detect_features(spectrum: Spectrum, mesh: Mesh, scales: npt.ArrayLike | None = None, *,
                    signal: npt.ArrayLike | None = None,
                    threshold: float | str | None = "mean", top: int | None = None, strength: str | None = "mean",
                    method: str = "auto", accuracy: float = ACCURACY) -> Features:
    """Local extrema of the MHW transform over space and scale (Section 6.2).

    Parameters
    ----------
    spectrum, mesh
        The spectrum and the mesh it belongs to; an eigen-free spectrum (K = 0) makes the
        CWT eigen-free.
    scales : sequence of T floats, optional
        Default :func:`default_feature_scales` (five scales over the paper's t = 10 … 640).
    signal : (n,) or (n, c) array, optional
        Default: the vertex coordinates, with response ‖W_v(x, t)‖. A scalar
        signal gives signed W: maxima and minima both count (response |W|).
    threshold : "mean", float or None
        "mean": keep |response| > σ_t = mean(|response at t|) (the paper's rule);
        a float: an absolute level on the response; None: keep all extrema.
    top : int, optional
        Keep only the ``top`` strongest after thresholding.
    strength : "mean", "t" or None
        How the strength is made from the responses, comparable across scales before the scale-space
        extremum test and the ranking. "mean" (default): divide each scale by
        its σ_t = mean(|response|), so that the strength is the contrast
        against the paper's threshold; "t": multiply by t (t·ψ̂_t has the same
        peak at every t, as in scale-normalized SIFT); None: raw responses.
        The threshold itself is applied to the raw response at each scale.
    method, accuracy
        How the CWT is computed and the relative accuracy it aims at
        (:func:`mhw.apply_kernel`); ``Features.bound`` holds its proven bound.

    Returns
    -------
    Features
        Strongest first. Invariant to rigid motion, uniform scale (with a
        normalized spectrum), translation and renumbering.
    """
    check_mesh(spectrum, mesh)
    ts = as_scales(scales, lambda: default_feature_scales(spectrum), increasing=True)
    f = mesh.vertices if signal is None else np.asarray(signal, dtype=np.float64)
    res = cwt(spectrum, f, ts, method=method, accuracy=accuracy)
    return features_of(res, mesh, threshold=threshold, top=top, strength=strength)


def features_of(transform: CWTResult, mesh: Mesh, *, threshold: float | str | None = "mean",
                top: int | None = None, strength: str | None = "mean") -> Features:
    """The space–scale extrema of a CWT already computed (:func:`detect_features` without its CWT).

    ``transform`` is a :class:`mhw.wavelets.CWTResult` of ``mesh`` at increasing scales;
    ``threshold``, ``top`` and ``strength`` are those of :func:`detect_features`.
    """
    if top is not None and (isinstance(top, bool) or not isinstance(top, (int, np.integer)) or top < 1):
        raise InputError(f"top must be a whole number ≥ 1 (or None: all), got {top!r}")
    if not isinstance(transform, CWTResult):
        raise InputTypeError(f"expected an mhw.wavelets.CWTResult, got {type(transform).__name__}")
    res, ts = transform, transform.scales
    if res.coefficients.shape[1] != mesh.n_vertices:
        raise InputError(f"the transform has {res.coefficients.shape[1]} vertices, the mesh "
                         f"{mesh.n_vertices}")
    if ts.size > 1 and np.any(np.diff(ts) <= 0):
        raise InputError("the transform's scales must increase (the extrema compare adjacent scales)")
    w = np.asarray(res.coefficients)  # (T, n[, c])
    vector = w.ndim == 3
    raw = np.linalg.norm(w, axis=2) if vector else w
    mag = np.abs(raw)
    if strength == "mean":
        sigma = mag.mean(axis=1)
        r = raw / np.where(sigma > 0, sigma, 1.0)[:, None]
    elif strength == "t":
        r = raw * ts[:, None]
    elif strength is None:
        r = raw
    else:
        raise InputError(f"unknown strength {strength!r}; use 'mean', 't' or None")
    adj = vertex_adjacency(mesh)
    candidates = _maxima(r, adj) if vector else (_maxima(r, adj) | _maxima(-r, adj))
    if isinstance(threshold, str):
        if threshold != "mean":
            raise InputError(f"unknown threshold {threshold!r}; use 'mean', a number or None")
        level = mag.mean(axis=1)
    elif threshold is None:
        level = np.full(ts.size, -np.inf)
    else:
        level = np.full(ts.size, float(threshold))
    keep = candidates & (mag > level[:, None])
    ti, vi = np.nonzero(keep)
    strength = r[ti, vi]
    order = np.lexsort((vi, ti, -np.abs(strength)))  # strongest first, ties by scale, vertex
    if top is not None:
        order = order[: int(top)]
    ti, vi = ti[order], vi[order]
    return Features(
        vertex=vi.astype(np.int64),
        t=ts[ti],
        scale_index=ti.astype(np.int64),
        response=raw[ti, vi],
        strength=r[ti, vi],
        position=np.array(mesh.vertices[vi]),
        scales=ts,
        threshold=level,
        bound=np.asarray(res.bound),
    )


def _ring_adjacency(mesh: Mesh, rings: int) -> sp.csr_matrix:
    """Vertices within ``rings`` edges of each vertex, the vertex itself excluded: (n, n) CSR."""
    if isinstance(rings, bool) or not isinstance(rings, (int, np.integer)) or rings < 1:
        raise InputError(f"rings must be a positive integer, got {rings!r}")
    adj = vertex_adjacency(mesh)
    reach = adj.copy()
    for _ in range(int(rings) - 1):
        reach = reach + reach @ adj
    reach = sp.csr_matrix(reach, dtype=np.float64)
    reach.setdiag(0.0)
    reach.eliminate_zeros()
    reach.sort_indices()
    return reach


def signature_features(mesh: Mesh, values: npt.ArrayLike, scales: npt.ArrayLike, *, rings: int = 2,
                       top: int | None = None,
                       bound: npt.ArrayLike | None = None) -> Features:
    """Local maxima of a signature over each vertex's ``rings``-ring, scale by scale (Sun et al. 2009).

    ``values`` (T, n): a signature such as :func:`mhw.heat_kernel_signature` at
    ``scales`` (T,). A vertex is a feature at scale t when its value exceeds every
    value within ``rings`` edges (Sun et al. take the 2-ring of the HKS at a few
    large t). ``strength`` is the value over the scale's mean (which ranks them,
    strongest first); ``threshold`` is −∞: nothing is thresholded.
    """
    r = np.atleast_2d(np.asarray(values, dtype=np.float64))
    ts = as_scales(scales)
    if r.shape != (ts.size, mesh.n_vertices):
        raise InputError(f"values must have shape (T, n) = ({ts.size}, {mesh.n_vertices}), got {r.shape}")
    keep = r > _neighbour_max(_ring_adjacency(mesh, rings), r)
    ti, vi = np.nonzero(keep)
    mean = np.abs(r).mean(axis=1)
    strength = r[ti, vi] / np.where(mean > 0, mean, 1.0)[ti]
    order = np.lexsort((vi, ti, -strength))
    if top is not None:
        order = order[: int(top)]
    ti, vi = ti[order], vi[order]
    return Features(vertex=vi.astype(np.int64), t=ts[ti], scale_index=ti.astype(np.int64),
                    response=r[ti, vi], strength=strength[order], position=np.array(mesh.vertices[vi]),
                    scales=ts, threshold=np.full(ts.size, -np.inf),
                    bound=np.zeros(0) if bound is None else np.asarray(bound))


def heat_feature_scales(spectrum: Spectrum, levels: int = 5, ratio: float = 2.0) -> np.ndarray:
    """Geometric scales from Sun et al.'s finest, 4 ln 10 / λ_K (:func:`mhw.apps.signature_scales`'
    lower end), where what the pairs leave out of h_t(x, x) is about 10⁻⁴ of its peak: the HKS's
    tail bound proves the pairs meet 1e-3 there (:meth:`mhw.Spectrum.tail_weights`)."""
    return signature_scales(spectrum, 2)[0] * ratio ** np.arange(levels, dtype=np.float64)


def heat_kernel_features(spectrum: Spectrum, mesh: Mesh, scales: npt.ArrayLike | None = None, *, rings: int = 2,
                         top: int | None = None, accuracy: float = ACCURACY, method: str = "auto") -> Features:
    """HKS keypoints (Sun et al. 2009): :func:`signature_features` of h_t(x, x).

    ``scales`` default to :func:`heat_feature_scales`. ``bound`` holds the HKS's
    largest bound per scale.
    """
    check_mesh(spectrum, mesh)
    ts = as_scales(scales, lambda: heat_feature_scales(spectrum), increasing=True)
    hks = heat_kernel_signature(spectrum, ts, accuracy=accuracy, method=method)
    return signature_features(mesh, hks.values, ts, rings=rings, top=top, bound=hks.bound.max(axis=1))


def repeatability(mesh: Mesh, reference: npt.ArrayLike, detected: npt.ArrayLike, radius: float) -> float:
    """The SHREC'10/'11 repeatability of a feature detector.

    ``reference`` are the feature vertices found on the reference shape
    ``mesh``; ``detected`` are the vertices found on the transformed shape,
    already mapped to ``mesh``'s vertices by the ground-truth correspondence.
    A reference feature is repeated when a detected feature lies within
    geodesic distance ``radius`` of it (libigl's exact geodesics on ``mesh``).
    Returns the fraction of repeated reference features (1.0 for none).
    """
    import igl

    ref = np.unique(np.asarray(reference, dtype=np.int64))
    det = np.unique(np.asarray(detected, dtype=np.int64))
    if ref.size == 0:
        return 1.0
    if det.size == 0:
        return 0.0
    d = igl.exact_geodesic(np.array(mesh.vertices), np.array(mesh.faces), VS=det, VT=ref)
    return float(np.mean(np.asarray(d) <= radius))
