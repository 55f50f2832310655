"""One call from a mesh (or a file) to a result: decomposition, filtering, keypoints.

Each function takes a mesh or a file path, gets its eigenbasis from the spectral
cache, chooses K from the scales with the truncation control of
:func:`mhw.required_k` (unless ``k`` is given), and returns one object carrying
its result, the mesh and the basis it used (:class:`PipelineResult`). The CLI,
the viewer and ``mhw batch`` call these.
"""

from __future__ import annotations

import logging
import os
from dataclasses import dataclass

import numpy as np

from mhw.apply import ACCURACY, apply_kernel
from mhw.budget import estimate_eigenbasis, progress_log
from mhw.cache import resolve_cache
from mhw.curvature import curvature_of
from mhw.eigen import Eigenbasis, eigenbasis
from mhw.errors import InputError, InputTypeError, MhwWarning, remedy, warn
from mhw.features import Features, default_feature_scales, detect_features, features_of
from mhw.io import load_mesh
from mhw.kernels import as_scales, heat, mexican_hat, stack
from mhw.mesh import Mesh
from mhw.operator import LaplaceBeltrami, laplace_beltrami
from mhw.processing import enhance_gains, exaggerate_gains, filter_scales, smooth_gains
from mhw.transforms import CWTResult, DWTResult, constant_part, dwt, dwt_of, geometric_scales, idwt, required_k

__all__ = ["basis_for", "decompose", "filter_shape", "filter", "keypoints", "PipelineResult", "Decomposition",
           "Keypoints", "FilteredShape", "Analysis", "analyze", "pairs_used", "describe", "DEFAULT_K", "MAX_K"]

log = logging.getLogger("mhw")

#: K when no scale fixes it (the paper uses K = 300 in all its experiments).
DEFAULT_K = 300
#: The truncation level K is chosen for at the smallest scale: what the basis leaves out
#: beyond it is added eigen-free where the accuracy asks for it (mhw.apply_kernel).
WARN_TOL = 1e-2
#: The most eigenpairs a pipeline picks by itself; pass ``k`` to go beyond.
MAX_K = 2000
#: A pipeline goes eigen-free (``eigen_free=None``) when the eigen-solve is estimated above this.
EIGEN_FREE_SECONDS = 120.0


def _as_mesh(mesh_or_path) -> Mesh:
    if isinstance(mesh_or_path, Mesh):
        return mesh_or_path
    if isinstance(mesh_or_path, (str, os.PathLike)):
        return load_mesh(mesh_or_path)
    raise InputTypeError(f"expected an mhw.Mesh or a file path, got {type(mesh_or_path).__name__}")


@dataclass(frozen=True, eq=False)
class PipelineResult:
    """What every pipeline returns: the eigenbasis it used and the mesh it ran on, plus its result.

    Unpacking one as ``result, basis = ...`` (the tuples of mhw 0.1) still works for
    one release, with a DeprecationWarning.
    """

    basis: Eigenbasis | LaplaceBeltrami  # the operator alone on the eigen-free route
    mesh: Mesh

    _legacy_name = ""  # the field that was first in the tuple of 0.1

    def __iter__(self):
        warn(f"{type(self).__name__} is one object now: use .{self._legacy_name} and .basis instead of "
             "unpacking it (the tuple goes in the next release)", DeprecationWarning)
        return iter((getattr(self, self._legacy_name), self.basis))


@dataclass(frozen=True, eq=False)
class Decomposition(PipelineResult):
    """:func:`decompose`'s result: ``dwt``, the :class:`mhw.DWTResult` of the coordinates (or signal)."""

    dwt: DWTResult
    _legacy_name = "dwt"


@dataclass(frozen=True, eq=False)
class Keypoints(PipelineResult):
    """:func:`keypoints`' result: ``features``, the :class:`mhw.Features` found on ``mesh``."""

    features: Features
    _legacy_name = "features"


@dataclass(frozen=True, eq=False)
class FilteredShape(PipelineResult):
    """:func:`filter_shape`'s result: the ``filtered`` mesh, the ``scales`` and the ``gains`` used."""

    filtered: Mesh
    scales: np.ndarray
    gains: np.ndarray
    _legacy_name = "filtered"


def basis_for(mesh: Mesh, *, t_min: float | None = None, k: int | None = None,
              tol: float = WARN_TOL, method: str = "cotan", cache=True,
              eigen_free: bool | None = None, dtype=np.float64) -> Eigenbasis | LaplaceBeltrami:
    """The eigenbasis a pipeline uses: ``k`` pairs if given, else enough for ``t_min``;
    or the operator alone, for the eigen-free route.

    With ``t_min``, K = :func:`mhw.required_k` (exact eigenvalue count) for a
    truncation level ``tol`` at the smallest scale, capped at :data:`MAX_K`
    (with a warning); without either, :data:`DEFAULT_K`. The operator is the
    basis' own (``basis.operator``).

    ``eigen_free``: True returns the operator (every transform then runs on sparse
    products, :func:`mhw.apply_kernel`), False always solves; None (default) goes
    eigen-free when the basis is not cached and the scales need more than :data:`MAX_K`
    pairs (a basis capped there would need the eigen-free tail anyway, on top of the
    solve and its n × K vectors), or its eigen-solve would not fit in memory or would take
    more than :data:`EIGEN_FREE_SECONDS` (:func:`mhw.budget.estimate_eigenbasis`, asked
    once). The route chosen, and why, goes to the ``mhw.progress`` log (the CLI shows it).
    ``dtype`` (float64 or float32) stores the eigenvectors (:func:`mhw.eigenbasis`); every
    pipeline passes it through.
    """
    op = laplace_beltrami(mesh, method=method)
    if eigen_free is None:  # K from Weyl's law here: the exact count costs a factorization
        guess = k if k is not None else (DEFAULT_K if t_min is None else required_k(op.n, float(t_min), tol))
        why = _eigen_free_reason(op, int(min(guess, op.n)), cache, capped=k is None, dtype=dtype)
        eigen_free = why is not None
        if eigen_free:
            progress_log.info("eigen-free route (no eigenbasis): %s", why)
    if eigen_free:
        log.info("pipeline: eigen-free (no eigenbasis) for n=%d", op.n)
        return op
    if k is None:
        k = DEFAULT_K if t_min is None else max(required_k(op, float(t_min), tol), min(50, op.n))
        if k > MAX_K:
            warn(
                f"t={t_min:g} would need K={k} eigenpairs for tolerance {tol:g}; using "
                f"K={MAX_K} ({remedy('k')} uses more, or choose a larger smallest scale)",
                MhwWarning)
            k = MAX_K
    k = int(min(k, op.n))
    log.info("pipeline: K=%d eigenpairs for n=%d", k, op.n)
    return eigenbasis(op, k, cache=cache, dtype=dtype)


def pairs_used(source: Eigenbasis | LaplaceBeltrami) -> int:
    """The number of eigenpairs a result was computed with: 0 on the eigen-free route."""
    return source.k if isinstance(source, Eigenbasis) else 0


def describe(source: Eigenbasis | LaplaceBeltrami) -> str:
    """``"K=300"``, or ``"eigen-free"`` for an operator (messages of the CLI and the batch)."""
    return f"K={source.k}" if isinstance(source, Eigenbasis) else "eigen-free"


def _eigen_free_reason(op: LaplaceBeltrami, k: int, cache, capped: bool, dtype=np.float64) -> str | None:
    """Why the eigen-free route is better for a K-pair basis (None: it is not).

    ``capped``: K was chosen by the pipeline (and so is capped at :data:`MAX_K`).
    """
    store = resolve_cache(cache)
    if store is not None and store.has(op.key, min(k, MAX_K) if capped else k, dtype):
        return None
    if capped and k > MAX_K:
        return (f"the scales need K={k:,} eigenpairs, more than the {MAX_K:,} a pipeline computes by itself "
                "(a capped basis would need the eigen-free part too)")
    est = estimate_eigenbasis(op.n, k, dtype=dtype, nnz=op.stiffness.nnz)
    if not est.fits:
        return f"the eigenbasis would need {est.peak_bytes / 1e9:.1f} GB, more than the memory available"
    if est.seconds > EIGEN_FREE_SECONDS:
        return f"the eigenbasis would take {est.summary()}"
    return None


def decompose(mesh, scales=None, *, signal=None, k: int | None = None, tol: float = WARN_TOL,
              method: str = "cotan", cache=True, eigen_free: bool | None = None,
              dtype=np.float64) -> Decomposition:
    """The DWT of the coordinates (or ``signal``) at ``scales`` (default 10, 40, 160, 640).

    ``mesh`` is an :class:`mhw.Mesh` or a file path. Returns a :class:`Decomposition`:
    ``.dwt.residual`` is the residual shape R_{t_J} and ``.dwt.details[j]`` the band
    W(·, t_{j+1}) (Fig. 9), ``.basis`` the eigenbasis used.
    """
    m = _as_mesh(mesh)
    ts = as_scales(scales, geometric_scales)
    basis = basis_for(m, t_min=float(ts.min()), k=k, tol=tol, method=method, cache=cache,
                      eigen_free=eigen_free, dtype=dtype)
    f = m.vertices if signal is None else signal
    return Decomposition(mesh=m, basis=basis, dwt=dwt(basis, f, ts))


def filter_shape(mesh, scales=None, gains=None, *, smooth: float | None = None,
                 enhance: float | None = None, exaggerate: tuple[int, float] | None = None,
                 k: int | None = None, tol: float = WARN_TOL, method: str = "cotan",
                 cache=True, eigen_free: bool | None = None, dtype=np.float64) -> FilteredShape:
    """Filter a mesh's geometry band by band (Eqs. 24, 26; Figs. 10–11).

    Give the gains directly (J numbers or a (J, n) array), or one preset:
    ``smooth=amount``, ``enhance=amount``, ``exaggerate=(band, factor)``.
    ``scales`` default to :func:`mhw.processing.filter_scales`. Returns a
    :class:`FilteredShape` (``.filtered``, ``.basis``, ``.scales``, ``.gains``).
    """
    m = _as_mesh(mesh)
    ts = as_scales(scales, filter_scales)
    presets = [p for p in (smooth, enhance, exaggerate) if p is not None]
    if len(presets) + (gains is not None) > 1:
        raise InputError("give either gains or one of smooth=, enhance=, exaggerate=")
    if not presets and gains is None:
        # nothing to filter with; in mhw 0.1 the second positional argument was the gains
        raise InputError("give gains= or one of smooth=, enhance=, exaggerate= (the second positional "
                         "argument of filter_shape is the scales; in 0.1 it was the gains)")
    j = ts.size
    if smooth is not None:
        gains = smooth_gains(j, smooth)
    elif enhance is not None:
        gains = enhance_gains(j, enhance)
    elif exaggerate is not None:
        gains = exaggerate_gains(j, int(exaggerate[0]), float(exaggerate[1]))
    basis = basis_for(m, t_min=float(ts.min()), k=k, tol=tol, method=method, cache=cache,
                      eigen_free=eigen_free, dtype=dtype)
    res = dwt(basis, m.vertices, ts)
    gains = np.ones(j) if gains is None else np.asarray(gains, dtype=np.float64)
    return FilteredShape(mesh=m, basis=basis, filtered=m.with_vertices(idwt(res, gains)), scales=ts,
                         gains=gains)


def filter(*args, **kw):  # noqa: A001 - the old name, kept one release
    """Deprecated alias of :func:`filter_shape` (``filter`` shadowed the builtin)."""
    warn("mhw.filter is renamed mhw.filter_shape; the old name goes in the next release",
         DeprecationWarning)
    return filter_shape(*args, **kw)


def keypoints(mesh, scales=None, *, signal=None, k: int | None = None, threshold="mean",
              top: int | None = None, tol: float = WARN_TOL, method: str = "cotan",
              cache=True, eigen_free: bool | None = None, dtype=np.float64) -> Keypoints:
    """Multi-scale MHW keypoints (Section 6.2, Fig. 8). Returns :class:`Keypoints` (``.features``).

    Without ``scales``, K defaults to :data:`DEFAULT_K` and the scales to
    :func:`mhw.features.default_feature_scales` of that basis; with scales, K
    comes from the smallest one.
    """
    m = _as_mesh(mesh)
    if scales is None:
        basis = basis_for(m, k=k, tol=tol, method=method, cache=cache, eigen_free=eigen_free, dtype=dtype)
        ts = default_feature_scales(basis, tol=tol)
    else:
        ts = as_scales(scales)
        basis = basis_for(m, t_min=float(ts.min()), k=k, tol=tol, method=method, cache=cache,
                          eigen_free=eigen_free, dtype=dtype)
    feats = detect_features(basis, m, ts, signal=signal, threshold=threshold, top=top)
    return Keypoints(mesh=m, basis=basis, features=feats)


@dataclass(frozen=True, eq=False)
class Analysis(PipelineResult):
    """:func:`analyze`'s result: the ``cwt``, the ``dwt``, the ``features`` found in that CWT, and
    the mean ``curvature`` (T, n) at the CWT's scales with its ``curvature_bound`` (T,)."""

    cwt: CWTResult
    dwt: DWTResult
    features: Features
    curvature: np.ndarray
    curvature_bound: np.ndarray
    _legacy_name = "cwt"


def analyze(mesh, scales=None, *, dwt_scales=None, k: int | None = None, accuracy: float = ACCURACY,
            tol: float = WARN_TOL, method: str = "cotan", cache=True,
            eigen_free: bool | None = None, dtype=np.float64) -> Analysis:
    """The multi-scale analysis of a shape in one pass: CWT, DWT, keypoints and mean curvature.

    The MHW transform of the coordinates at ``scales`` (default
    :func:`mhw.features.default_feature_scales`) and the heat smoothings of the DWT at
    ``dwt_scales`` (default: the same scales) are applied as one stacked kernel
    (:func:`mhw.kernels.stack`), so that on the eigen-free route (large meshes, see
    :func:`basis_for`) one Chebyshev recurrence serves all of them. The keypoints
    (:func:`mhw.features.features_of`) and the curvature (:func:`mhw.curvature.curvature_of`)
    are read off that CWT. Every part carries its proven bound.
    """
    m = _as_mesh(mesh)
    if scales is None and dwt_scales is None:
        t_min = None
    else:
        t_min = min(float(np.min(as_scales(x))) for x in (scales, dwt_scales) if x is not None)
    source = basis_for(m, t_min=t_min, k=k, tol=tol, method=method, cache=cache, eigen_free=eigen_free,
                       dtype=dtype)
    ts = as_scales(scales, lambda: default_feature_scales(source), increasing=True)
    dts = as_scales(dwt_scales, lambda: ts, increasing=True)
    f = m.vertices
    res = apply_kernel(source, f, stack(mexican_hat(ts), heat(dts)), accuracy=accuracy)
    values, bound, n_cwt = np.asarray(res.values), np.asarray(res.bound), ts.size
    transform = CWTResult(coefficients=values[:n_cwt], scales=ts, residual=constant_part(source, f),
                          bound=bound[:n_cwt], method=res.method[:n_cwt], order=1.0)
    bands = dwt_of(f, dts, values[n_cwt:], bound[n_cwt:], res.method[n_cwt:])
    h, h_bound = curvature_of(transform, m, source.length_unit)
    return Analysis(mesh=m, basis=source, cwt=transform, dwt=bands, features=features_of(transform, m),
                    curvature=h, curvature_bound=h_bound)
