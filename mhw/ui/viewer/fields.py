"""The viewer's fields: what is shown for a mode, a kernel, a scale t and a centre.

Fast from the pairs in memory (:class:`SpectralFields`: one product with Φ, Eq. 21 truncated),
and refined by the library (:func:`mhw.apply_kernel`'s ``"hybrid"`` route where the pairs leave
out more than the accuracy asks); the status line that says which one is shown.
"""

from __future__ import annotations

import logging
import math
import time
import warnings
from collections.abc import Callable

import numpy as np
import numpy.typing as npt

from mhw.apps.curvature import mean_curvature, vertex_normals
from mhw.errors import AccuracyWarning, remedy, render
from mhw.mesh.mesh import Mesh
from mhw.spectral.budget import SPEAK_SECONDS, progress_log
from mhw.spectral.harmonics import Spectrum
from mhw.ui.viewer.base import Field, State, ViewerBase
from mhw.wavelets.apply import apply_kernel
from mhw.wavelets.kernels import Kernel, biharmonic, heat, mexican_hat
from mhw.wavelets.transforms import cwt, kernel_rows

log = logging.getLogger("mhw.ui.viewer")

KERNELS: dict[str, Callable[[float], Kernel]] = {"heat": heat, "mexican_hat": mexican_hat,
                                                 "biharmonic": biharmonic}
MODES = ("kernel", "cwt", "curvature", "keypoints")


def _field_kernel(mode: str, kernel: str, t: float) -> Kernel:
    """The kernel whose truncation the field of ``mode`` suffers (the CWT and curvature: a wavelet)."""
    if mode == "curvature":
        return mexican_hat(t)
    return KERNELS[kernel](t)


class SpectralFields:
    """The viewer's fast fields: what depends on neither t nor the centre, computed once.

    ``phi`` (n, K) the eigenvectors in memory, ``lam`` (K,), ``coords`` (K, 3) = Φᵀ M v, the
    normals (n, 3). Each field is then one product with Φ: the spectral (truncated) field of
    Eq. 21, which :func:`mhw.apply_kernel` computes with ``method="spectral"``.
    """

    def __init__(self, spectrum: Spectrum, mesh: Mesh) -> None:
        self.k = spectrum.k
        self.lam = np.asarray(spectrum.values, dtype=np.float64)
        self.phi = np.array(spectrum.vectors, order="C")  # out of the memory map, once
        self.coords = spectrum.forward(mesh.vertices)
        self.vertices = mesh.vertices
        self.normals = vertex_normals(mesh) if mesh.dim == 2 else None
        self.unit2 = spectrum.length_unit ** 2

    def row(self, kernel: str, t: float, center: int) -> npt.NDArray[np.floating]:
        """θ_t(center, ·) from the pairs: Φ (g(λ) ⊙ φ(center)), (n,)."""
        g = np.asarray(KERNELS[kernel](t)(self.lam), dtype=np.float64).reshape(-1)
        return self.phi @ (g * self.phi[center]).astype(self.phi.dtype)

    def transform(self, kernel: Callable[[float], Kernel], t: float) -> Field:
        """The kernel applied to the coordinates from the pairs: (n, 3)."""
        g = np.asarray(kernel(t)(self.lam), dtype=np.float64).reshape(-1)
        return np.asarray(self.phi @ (g[:, None] * self.coords).astype(self.phi.dtype), dtype=np.float64)

    def field(self, mode: str, kernel: str, t: float, center: int) -> Field:
        """The field of ``mode`` (n,), as :meth:`mhw.ui.viewer.Viewer.field` has it, from the pairs alone."""
        if mode == "kernel":
            return np.asarray(self.row(kernel, t, center), dtype=np.float64)
        if mode == "cwt" and kernel == "heat":
            return np.linalg.norm(self.transform(heat, t) - self.vertices, axis=1)
        if mode == "cwt":
            return np.linalg.norm(self.transform(KERNELS[kernel], t), axis=1)
        w = self.transform(mexican_hat, t)  # the curvature: H = ±‖W_v‖ / 2 (mhw.mean_curvature)
        h = np.linalg.norm(w, axis=1) / self.unit2
        if self.normals is None:
            return h
        sign = np.sign(np.einsum("nc,nc->n", w, self.normals))
        sign[sign == 0] = 1.0
        return h / 2.0 * sign


class FieldsMixin(ViewerBase):
    """The :class:`mhw.ui.viewer.Viewer`'s fields of its state, fast or refined, and their titles."""

    def _prepare_spectrum(self) -> SpectralFields | None:
        """Compute the pairs (saying so on the ``mhw.progress`` log, which the command line shows,
        where the library's own estimate line and bar do not) and the fast tables."""
        s = self.spectrum
        if s.k == 0:
            return None
        start = time.perf_counter()
        store = s._store
        cached = s._values is not None or (store is not None and store.pairs(s.operator.key, s.dtype) >= s.k)
        # no figure of time here: below SPEAK_SECONDS the estimate is rough; above it mhw.spectrum
        # states its own estimate
        guess = s.estimate.seconds if s.estimate is not None else None
        if not cached and (guess is None or guess <= SPEAK_SECONDS):
            progress_log.info("viewer: computing %d pairs of %s vertices ...", s.k, f"{s.n:,}")
        s.values  # noqa: B018 (the solve, or the cache's read)
        took = time.perf_counter() - start
        if not cached:
            progress_log.info("viewer: %d pairs in %.1f s", s.k, took)
        fast = SpectralFields(s, self.mesh)
        log.info("viewer: %d pairs (%s) and the fast tables in %.2f s", s.k, "cached" if cached else "computed",
                 time.perf_counter() - start)
        return fast

    def _title_of(self) -> str:
        t = self.t
        if self.mode == "kernel":
            return f"{self.kernel} at vertex {self.vertex_number(self.center)}, t = {t:.4g}"
        if self.mode == "cwt":
            return (f"‖h_t * v − v‖, t = {t:.4g}" if self.kernel == "heat"
                    else f"‖W_v(x, t)‖, {self.kernel}, t = {t:.4g}")
        if self.mode == "curvature":
            return f"mean curvature, t = {t:.4g}"
        return "keypoints"

    def field(self) -> tuple[Field, str]:
        """The scalars of the current state (n,) and a title: the library's result
        (:func:`mhw.apply_kernel`: ``"hybrid"`` where the pairs leave out more than the accuracy,
        else ``"auto"``), with its AccuracyWarnings kept for the status."""
        values, self._short = self._library_field(self._state())
        return values, self._title_of()

    def _state(self) -> State:
        """What the field depends on: (mode, kernel, t, centre; None where the mode ignores it)."""
        return (self.mode, self.kernel, self.t, self.center if self.mode == "kernel" else None)

    def _library_field(self, state: State) -> tuple[Field, bool]:
        """The field of ``state`` by the library, and whether its bound missed the accuracy."""
        mode, kernel, t, center = state
        s, m = self.spectrum, self.mesh
        # the hybrid where the pairs fall short: "auto" could grow the pairs, a solve that would
        # hold the window for seconds
        accuracy = self.accuracy
        method = "hybrid" if s.k and self._needs_refining(mode, kernel, t) else "auto"
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", AccuracyWarning)
            if mode == "kernel" and center is not None:  # the kernel mode's state has its centre
                values = kernel_rows(s, KERNELS[kernel](t), center, method=method, accuracy=accuracy).values
            elif mode == "cwt" and kernel == "heat":
                values = np.linalg.norm(apply_kernel(s, m.vertices, heat(t), method=method,
                                                        accuracy=accuracy).values - m.vertices, axis=1)
            elif mode == "cwt":
                order = 1 if kernel == "mexican_hat" else 2
                values = np.linalg.norm(cwt(s, m.vertices, [t], order=order, method=method,
                                                   accuracy=accuracy).coefficients[0], axis=1)
            elif mode == "curvature":
                values = mean_curvature(s, m, t, method=method, accuracy=accuracy).values
            else:
                values = np.zeros(m.n_vertices)
        for w in caught:  # anything but the accuracy goes on as a warning
            if not issubclass(w.category, AccuracyWarning):
                warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
        return np.asarray(values, dtype=np.float64), any(issubclass(w.category, AccuracyWarning) for w in caught)

    def _needs_refining(self, mode: str | None = None, kernel: str | None = None, t: float | None = None) -> bool:
        """Whether the pairs leave out more of the field's kernel than the accuracy (the current
        state's by default): sup of |g| beyond λ_K against its peak (the fast view is then the
        truncated field)."""
        mode, kernel, t = mode or self.mode, kernel or self.kernel, self.t if t is None else t
        s = self.spectrum
        if self._fast is None or s.complete or mode == "keypoints":
            return False
        g = _field_kernel(mode, kernel, t)
        peak = float(np.max(g.sup(0.0)))
        return bool(peak > 0 and float(np.max(g.sup(s.lambda_tail))) > self.accuracy * peak)

    def _values(self, state: State) -> tuple[Field, bool]:
        """The field of ``state`` and whether it is final: the library's result (cached for the
        state), or the fast spectral one while a refinement waits for the hand to stop."""
        if self._refined_state is not None and self._refined_state[0] == state:
            return self._refined_state[1], True
        fast = self._fast
        if fast is not None and fast.k != self.spectrum.k:  # the "auto" route grew the pairs
            fast = self._fast = SpectralFields(self.spectrum, self.mesh)
        refine = fast is None or self._needs_refining()
        if fast is None or (refine and self.refine_delay is None):
            values, short = self._library_field(state)
            self._refined_state = (state, values, short)
            return values, True
        return fast.field(self.mode, self.kernel, self.t, self.center), not refine

    def _status_text(self, final: bool) -> str:
        s = self.spectrum
        if self.mode == "keypoints":
            return "the slider keeps the keypoints of scale t and coarser; a click or p names the nearest"
        if not final:
            return f"fast view from the {s.k} pairs; refining when the hand stops ..."
        refined = self._refined_state
        if refined is not None and refined[0] == self._state() and refined[2]:  # its bound missed the accuracy
            from mhw.wavelets.bounds import required_k

            need = int(min(required_k(s.n, self.t, self.accuracy), s.n))
            t_ok = math.log(1 / self.accuracy) / s.lambda_tail if s.k else float("nan")
            how = render(remedy("k", need))
            return (f"fine scales need more pairs: start with {how}"
                    + (f", or slide to t ≥ {t_ok:.3g}" if math.isfinite(t_ok) else ""))
        if s.k == 0:
            return "eigen-free (no pairs): each change takes a moment"
        return "refined: the pairs and the rest eigen-free" if self._needs_refining() else ""
