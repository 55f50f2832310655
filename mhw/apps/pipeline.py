"""One call from a mesh (or a file) to a result: decomposition, filtering, keypoints.

Each function takes a mesh (anything :func:`mhw.mesh.as_mesh` takes) or a file path, makes its
spectrum (:func:`spectrum_for`: K chosen from the scales with the truncation control of
:func:`mhw.wavelets.required_k` unless ``k`` is given, or K = 0 where the eigen-free route is
better), and returns one object carrying its result, the mesh and the spectrum it used
(:class:`PipelineResult`). The CLI, the viewer and ``mhw batch`` call these.
"""

from __future__ import annotations

import logging
import os
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from mhw.apps.curvature import curvature_of
from mhw.apps.features import Features, default_feature_scales, features_of
from mhw.apps.processing import enhance_gains, exaggerate_gains, filter_scales, smooth_gains
from mhw.errors import InputError, MhwWarning, remedy, warn
from mhw.mesh.convert import as_mesh
from mhw.mesh.io import load_mesh
from mhw.mesh.mesh import Mesh
from mhw.spectral.budget import check_fits, estimate_eigenbasis, progress_log
from mhw.spectral.cache import SpectralCache, resolve_cache
from mhw.spectral.eigen import check_solver
from mhw.spectral.harmonics import Spectrum, constant_part
from mhw.spectral.operator import laplace_beltrami
from mhw.wavelets.apply import METHODS, KernelResult, apply_kernel
from mhw.wavelets.bounds import ACCURACY, required_k
from mhw.wavelets.kernels import as_scales, heat, mexican_hat, stack
from mhw.wavelets.transforms import CWTResult, DWTResult, cwt, dwt, dwt_of, geometric_scales, idwt

__all__ = ["spectrum_for", "decompose", "filter_shape", "keypoints", "analyze", "PipelineResult", "Decomposition",
           "Keypoints", "FilteredShape", "Analysis", "DEFAULT_K", "MAX_K", "TRUNCATION"]

log = logging.getLogger("mhw")

#: K when no scale fixes it: the one default of the pipelines, `mhw eigen`, the batch and the viewer
#: (the paper uses K = 300 in all its experiments).
DEFAULT_K = 300
#: K is chosen so that what the dropped pairs can add at the smallest scale is below this; the
#: rest is added eigen-free (or more pairs are used) where the accuracy asks for it (mhw.apply_kernel).
TRUNCATION = 1e-2
#: The most eigenpairs a pipeline picks by itself; pass ``k`` to go beyond.
MAX_K = 2000
#: A pipeline goes eigen-free (``method="auto"``) when the eigen-solve is estimated above this.
EIGEN_FREE_SECONDS = 120.0


def _as_mesh(mesh_or_path: object) -> Mesh:
    """A file path read by :func:`mhw.load_mesh`; any mesh held in memory by :func:`mhw.mesh.as_mesh`."""
    if isinstance(mesh_or_path, (str, os.PathLike)):
        return load_mesh(mesh_or_path)
    return as_mesh(mesh_or_path, paths=True)


@dataclass(frozen=True, eq=False)
class PipelineResult:
    """What every pipeline returns: the spectrum it used (K = 0 on the eigen-free route) and the
    mesh it ran on, beside its result."""

    spectrum: Spectrum
    mesh: Mesh


@dataclass(frozen=True, eq=False)
class Decomposition(PipelineResult):
    """:func:`decompose`'s result: ``dwt``, the :class:`mhw.wavelets.DWTResult` of the coordinates (or signal)."""

    dwt: DWTResult


@dataclass(frozen=True, eq=False)
class Keypoints(PipelineResult):
    """:func:`keypoints`' result: ``features``, the :class:`mhw.apps.Features` found on ``mesh``, in the
    MHW transform ``cwt`` (its response at every vertex and scale: ‖W_v(x, t)‖ of the coordinates)."""

    features: Features
    cwt: CWTResult


@dataclass(frozen=True, eq=False)
class FilteredShape(PipelineResult):
    """:func:`filter_shape`'s result: the ``filtered`` mesh, the ``scales`` and the ``gains`` used, and
    ``bound`` (c,), a proven bound of the M-norm error of each filtered coordinate: Σ_j max_x |Γ_j(x)|
    times the band's bound, plus the residual's (the DWT's bounds, :class:`mhw.wavelets.DWTResult`)."""

    filtered: Mesh
    scales: np.ndarray
    gains: np.ndarray
    bound: np.ndarray


def spectrum_for(mesh: Mesh, *, t_min: float | None = None, k: int | None = None, laplacian: str = "cotan",
                 cache: bool | str | os.PathLike | SpectralCache | None = True, method: str = "auto",
                 solver: str = "auto", dtype: npt.DTypeLike = np.float64) -> Spectrum:
    """The spectrum a pipeline uses: ``k`` pairs if given, else enough for ``t_min``, else
    :data:`DEFAULT_K`; or none (K = 0), the eigen-free route.

    With ``t_min``, K = :func:`mhw.wavelets.required_k` (an exact eigenvalue count) for a
    truncation level :data:`TRUNCATION` at the smallest scale, capped at :data:`MAX_K` (with a
    warning). ``method`` is the kernel route of :func:`mhw.apply_kernel`: "chebyshev" gives
    K = 0 (every transform then runs on sparse products), "spectral", "hybrid" and "spatial"
    always solve; "auto" (default) goes eigen-free when the pairs are not cached and the scales
    need more than :data:`MAX_K` pairs (by Weyl's law: a capped basis would need the eigen-free
    tail anyway, on top of the solve), or the eigen-solve would not fit in memory or take more
    than :data:`EIGEN_FREE_SECONDS`. ``solver`` is the eigen-solver route
    (:data:`mhw.spectral.eigen.SOLVERS`). The solve is estimated once
    (:func:`mhw.spectral.budget.estimate_eigenbasis`), and the spectrum keeps that estimate for
    its progress bar. The route chosen, and why, goes to the ``mhw.progress`` log (the CLI shows it).
    """
    if method not in METHODS:
        raise InputError(f"unknown method {method!r}; choose one of {', '.join(METHODS)}")
    check_solver(solver)
    eigen_free = {"auto": None, "chebyshev": True}.get(method, False)
    op = laplace_beltrami(mesh, laplacian=laplacian)
    store = resolve_cache(cache)
    capped = k is None
    if k is None:
        k = DEFAULT_K if t_min is None else required_k(op.n, float(t_min), TRUNCATION)  # Weyl: no factorization
    k = int(min(k, op.n))
    held = store.pairs(op.key, dtype) if store is not None else 0  # the file's header, read once
    cached = held >= (min(k, MAX_K) if capped else k)
    why = None
    if eigen_free is None and not cached and capped and k > MAX_K:
        why = (f"the scales need K={k:,} eigenpairs, more than the {MAX_K:,} a pipeline computes by itself "
               "(a capped basis would need the eigen-free part too)")
    if why is None and eigen_free is not True:
        if capped and t_min is not None:
            k = max(required_k(Spectrum(op), float(t_min), TRUNCATION), min(50, op.n))
            if k > MAX_K:
                warn(f"t={t_min:g} would need K={k} eigenpairs for a truncation of {TRUNCATION:g}; using "
                     f"K={MAX_K} ({remedy('k')} uses more, or choose a larger smallest scale)", MhwWarning)
                k = MAX_K
        estimate = estimate_eigenbasis(op.n, k, dtype=dtype, nnz=op.stiffness.nnz)
        if eigen_free is None and held < k:
            if not estimate.fits:
                why = (f"the eigenbasis would need {estimate.peak_bytes / 1e9:.1f} GB, more than the memory "
                       "available")
            elif estimate.seconds > EIGEN_FREE_SECONDS:
                why = f"the eigenbasis would take {estimate.summary()}"
        if why is None:
            check_fits(estimate)
            log.info("pipeline: K=%d eigenpairs for n=%d", k, op.n)
            return Spectrum(op, k, cache=store, dtype=dtype, estimate=estimate, solver=solver)
    if why is not None:
        progress_log.info("eigen-free route (no eigenbasis): %s", why)
    log.info("pipeline: eigen-free (no eigenbasis) for n=%d", op.n)
    return Spectrum(op, 0, cache=store, dtype=dtype)


def decompose(mesh: object, scales: npt.ArrayLike | None = None, *, signal: npt.ArrayLike | None = None,
              k: int | None = None, accuracy: float = ACCURACY,
              laplacian: str = "cotan", cache: bool | str | os.PathLike | SpectralCache | None = True,
              method: str = "auto",
              solver: str = "auto", dtype: npt.DTypeLike = np.float64) -> Decomposition:
    """The DWT of the coordinates (or ``signal``) at ``scales`` (default 10, 40, 160, 640).

    ``mesh`` is a file path or any mesh :func:`mhw.mesh.as_mesh` takes. Returns a :class:`Decomposition`:
    ``.dwt.residual`` is the residual shape R_{t_J} and ``.dwt.details[j]`` the band
    W(·, t_{j+1}) (Fig. 9), ``.spectrum`` the spectrum used (:func:`spectrum_for`).
    """
    m = _as_mesh(mesh)
    ts = as_scales(scales, geometric_scales)
    spectrum = spectrum_for(m, t_min=float(ts.min()), k=k, laplacian=laplacian, cache=cache,
                            method=method, solver=solver, dtype=dtype)
    f = m.vertices if signal is None else signal
    return Decomposition(mesh=m, spectrum=spectrum, dwt=dwt(spectrum, f, ts, method=method, accuracy=accuracy))


def filter_shape(mesh: object, scales: npt.ArrayLike | None = None, gains: npt.ArrayLike | None = None, *,
                 smooth: float | None = None,
                 enhance: float | None = None, exaggerate: tuple[int, float] | None = None,
                 k: int | None = None, accuracy: float = ACCURACY, laplacian: str = "cotan",
                 cache: bool | str | os.PathLike | SpectralCache | None = True, method: str = "auto",
                 solver: str = "auto", dtype: npt.DTypeLike = np.float64) -> FilteredShape:
    """Filter a mesh's geometry band by band (Eqs. 24, 26; Figs. 10–11).

    Give the gains directly (J numbers or a (J, n) array), or one preset:
    ``smooth=amount``, ``enhance=amount``, ``exaggerate=(band, factor)``.
    ``scales`` default to :func:`mhw.apps.processing.filter_scales`. Returns a
    :class:`FilteredShape` (``.filtered``, ``.spectrum``, ``.scales``, ``.gains``, ``.bound``).
    """
    m = _as_mesh(mesh)
    ts = as_scales(scales, filter_scales)
    presets = [p for p in (smooth, enhance, exaggerate) if p is not None]
    if len(presets) + (gains is not None) > 1:
        raise InputError("give either gains or one of smooth=, enhance=, exaggerate=")
    if not presets and gains is None:
        raise InputError("give gains= or one of smooth=, enhance=, exaggerate= (the second positional "
                         "argument of filter_shape is the scales)")
    j = ts.size
    if smooth is not None:
        gains = smooth_gains(j, smooth)
    elif enhance is not None:
        gains = enhance_gains(j, enhance)
    elif exaggerate is not None:
        if isinstance(exaggerate, (str, bytes)) or np.ndim(exaggerate) != 1 or len(exaggerate) != 2:
            raise InputError(f"exaggerate= takes (band, factor), e.g. (1, 3.0), got {exaggerate!r}")
        gains = exaggerate_gains(j, exaggerate[0], exaggerate[1])
    spectrum = spectrum_for(m, t_min=float(ts.min()), k=k, laplacian=laplacian, cache=cache,
                            method=method, solver=solver, dtype=dtype)
    res = dwt(spectrum, m.vertices, ts, method=method, accuracy=accuracy)
    gains = np.ones(j) if gains is None else np.asarray(gains, dtype=np.float64)
    filtered = m.with_vertices(idwt(res, gains))  # checks the gains' shape
    largest = np.abs(gains).reshape(j, -1).max(axis=1)  # ‖Γ_j e‖_M ≤ max_x |Γ_j(x)| ‖e‖_M
    bound = np.tensordot(largest, np.asarray(res.bound), axes=(0, 0)) + np.asarray(res.residual_bound)
    return FilteredShape(mesh=m, spectrum=spectrum, filtered=filtered, scales=ts, gains=gains, bound=bound)


def keypoints(mesh: object, scales: npt.ArrayLike | None = None, *, signal: npt.ArrayLike | None = None,
              k: int | None = None, threshold: float | str | None = "mean",
              top: int | None = None, accuracy: float = ACCURACY, laplacian: str = "cotan",
              cache: bool | str | os.PathLike | SpectralCache | None = True, method: str = "auto",
              solver: str = "auto", dtype: npt.DTypeLike = np.float64) -> Keypoints:
    """Multi-scale MHW keypoints (Section 6.2, Fig. 8). Returns :class:`Keypoints` (``.features``).

    Without ``scales``, K defaults to :data:`DEFAULT_K` and the scales to
    :func:`mhw.apps.features.default_feature_scales` (the paper's t = 10 … 640; the route adds what
    the pairs leave out at the finest); with scales, K comes from the smallest one.
    """
    m = _as_mesh(mesh)
    if scales is None:
        spectrum = spectrum_for(m, k=k, laplacian=laplacian, cache=cache, method=method, solver=solver,
                                dtype=dtype)
        ts = default_feature_scales(spectrum)
    else:
        ts = as_scales(scales)
        spectrum = spectrum_for(m, t_min=float(ts.min()), k=k, laplacian=laplacian, cache=cache,
                                method=method, solver=solver, dtype=dtype)
    f = m.vertices if signal is None else np.asarray(signal, dtype=np.float64)
    transform = cwt(spectrum, f, as_scales(ts, increasing=True), method=method, accuracy=accuracy)
    feats = features_of(transform, m, threshold=threshold, top=top)
    return Keypoints(mesh=m, spectrum=spectrum, features=feats, cwt=transform)


@dataclass(frozen=True, eq=False)
class Analysis(PipelineResult):
    """:func:`analyze`'s result: the ``cwt``, the ``dwt``, the ``features`` found in that CWT, and
    the mean ``curvature`` at the CWT's scales (a :class:`mhw.KernelResult`: ``values`` (T, n),
    ``bound`` (T,))."""

    cwt: CWTResult
    dwt: DWTResult
    features: Features
    curvature: KernelResult


def analyze(mesh: object, scales: npt.ArrayLike | None = None, *, dwt_scales: npt.ArrayLike | None = None,
            k: int | None = None, accuracy: float = ACCURACY,
            laplacian: str = "cotan", cache: bool | str | os.PathLike | SpectralCache | None = True,
            method: str = "auto",
            solver: str = "auto", dtype: npt.DTypeLike = np.float64) -> Analysis:
    """The multi-scale analysis of a shape in one pass: CWT, DWT, keypoints and mean curvature.

    The MHW transform of the coordinates at ``scales`` (default
    :func:`mhw.apps.features.default_feature_scales`) and the heat smoothings of the DWT at
    ``dwt_scales`` (default: the same scales) are applied as one stacked kernel
    (:func:`mhw.wavelets.kernels.stack`), so that on the eigen-free route (large meshes, see
    :func:`spectrum_for`) one Chebyshev recurrence serves all of them. The keypoints
    (:func:`mhw.apps.features.features_of`) and the curvature (:func:`mhw.apps.curvature.curvature_of`)
    are read off that CWT. Every part carries its proven bound.
    """
    m = _as_mesh(mesh)
    if scales is None and dwt_scales is None:
        t_min = None
    else:
        t_min = min(float(np.min(as_scales(x))) for x in (scales, dwt_scales) if x is not None)
    source = spectrum_for(m, t_min=t_min, k=k, laplacian=laplacian, cache=cache, method=method,
                          solver=solver, dtype=dtype)
    ts = as_scales(scales, lambda: default_feature_scales(source), increasing=True)
    dts = as_scales(dwt_scales, lambda: ts, increasing=True)
    f = m.vertices
    res = apply_kernel(source, f, stack(mexican_hat(ts), heat(dts)), method=method,
                       accuracy=accuracy)
    values, bound, n_cwt = np.asarray(res.values), np.asarray(res.bound), ts.size
    transform = CWTResult(coefficients=values[:n_cwt], scales=ts, residual=constant_part(source, f),
                          bound=bound[:n_cwt], method=res.method[:n_cwt], order=1.0)
    bands = dwt_of(f, dts, values[n_cwt:], bound[n_cwt:], res.method[n_cwt:])
    return Analysis(mesh=m, spectrum=source, cwt=transform, dwt=bands, features=features_of(transform, m),
                    curvature=curvature_of(source, m, transform))
