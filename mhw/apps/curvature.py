"""Mean curvature from the CWT of the vertex coordinates (paper Section 6.2, Fig. 7).

As t → 0⁺ the MHW tends to the Laplace–Beltrami operator (Eq. 18), and for the
embedding v of a surface −Δv = 2H n. So half the norm of W_v(x, t), signed by
the vertex normal, tends to the mean curvature H.
"""

from __future__ import annotations

import numpy as np

from mhw.errors import MeshError
from mhw.mesh.mesh import Mesh
from mhw.spectral.harmonics import Spectrum
from mhw.wavelets.apply import KernelResult
from mhw.wavelets.bounds import ACCURACY
from mhw.wavelets.transforms import CWTResult, check_mesh, cwt

__all__ = ["mean_curvature", "curvature_of", "vertex_normals"]


def vertex_normals(mesh: Mesh) -> np.ndarray:
    """Unit area-weighted vertex normals (n, 3) from libigl (zero rows where undefined)."""
    import igl

    if mesh.dim != 2:
        raise MeshError("vertex normals need a triangle mesh")
    n = igl.per_vertex_normals(mesh.vertices, mesh.faces,
                               igl.PER_VERTEX_NORMALS_WEIGHTING_TYPE_AREA)
    n = np.nan_to_num(np.asarray(n, dtype=np.float64))
    if n.shape[0] < mesh.n_vertices:
        n = np.vstack([n, np.zeros((mesh.n_vertices - n.shape[0], 3))])
    return n


def mean_curvature(spectrum: Spectrum, mesh: Mesh, t: float, *, signed: bool = True,
                   method: str = "auto", accuracy: float = ACCURACY) -> KernelResult:
    """Mean curvature H from the MHW transform of the coordinates at scale(s) ``t``.

    H(x, t) = ±‖W_v(x, t)‖ / 2 in physical units (1/length of the mesh's
    coordinates), whatever the normalization of the spectrum; the sign is that of
    W_v · n for libigl's area-weighted vertex normals (positive on a sphere
    with outward normals). As t → 0⁺ this tends to H; at small t what the basis
    leaves out is added eigen-free (``method="auto"``, see :func:`mhw.apply_kernel`),
    so a K = 300 basis gives the curvature of the complete basis, not a smoothed one.
    For a polyline the result is the unsigned curvature κ = ‖W_v‖. An eigen-free spectrum
    (``mhw.spectrum(mesh, 0)``) makes it eigen-free.

    ``t`` (normalized units when the basis is normalized) is a number — ``values``
    (n,) — or a sequence of T scales — ``values`` (T, n). ``bound`` is a bound of the M-norm
    error of |H| per scale, () or (T,), from ‖ ‖W‖ − ‖W*‖ ‖ ≤ ‖W − W*‖ (for the magnitude:
    the sign can flip where W is tangential and small); ``reference`` the M-norm of H.
    """
    check_mesh(spectrum, mesh)
    ts = np.atleast_1d(np.asarray(t, dtype=np.float64))
    res = curvature_of(spectrum, mesh, cwt(spectrum, mesh.vertices, ts, method=method, accuracy=accuracy),
                       signed=signed)
    if np.ndim(t) == 0:
        return KernelResult(res.values[0], res.bound[0], res.reference[0], res.method, res.degree)
    return res


def curvature_of(spectrum: Spectrum, mesh: Mesh, transform: CWTResult, *, signed: bool = True) -> KernelResult:
    """H(x, t) from a CWT of the coordinates already computed on ``spectrum``: ``values`` (T, n),
    ``bound`` and ``reference`` (T,); see :func:`mean_curvature`. H is in the units of the
    coordinates (through ``spectrum.length_unit``)."""
    check_mesh(spectrum, mesh)
    length_unit = spectrum.length_unit
    w = np.asarray(transform.coefficients)  # (T, n, 3)
    if w.ndim != 3 or w.shape[1] != mesh.n_vertices or w.shape[2] != mesh.vertices.shape[1]:
        raise MeshError(f"expected the CWT of this mesh's coordinates, shape (T, {mesh.n_vertices}, "
                        f"{mesh.vertices.shape[1]}), got {w.shape}")
    unit2 = length_unit**2  # normalized λ = λ_phys · L²
    norm = np.linalg.norm(w, axis=2) / unit2
    if mesh.dim == 2:
        h = norm / 2.0
        if signed:
            sign = np.sign(np.einsum("tnc,nc->tn", w, vertex_normals(mesh)))
            sign[sign == 0] = 1.0
            h = h * sign
    else:
        h = norm
    bound = np.sqrt(np.sum(np.asarray(transform.bound) ** 2, axis=-1)) / unit2  # the 3 channels together
    if mesh.dim == 2:
        bound = bound / 2.0
    reference = np.sqrt(np.einsum("tn,n,tn->t", h, spectrum.mass, h))
    return KernelResult(h, bound, reference, tuple(transform.method), np.zeros(h.shape[0], dtype=int))
