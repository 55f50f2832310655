"""The discrete Laplace–Beltrami operator: stiffness S and lumped mass M (paper Eq. 3).

:class:`LaplaceBeltrami`, built by :func:`laplace_beltrami`. The discretisation is ``laplacian=``:
``"cotan"`` (libigl's cotangent operator, the default), ``"intrinsic_delaunay"``, ``"robust"`` (the
tufted intrinsic Laplacian of robust-laplacian, also for point clouds).

Sign convention: ``stiffness`` is symmetric positive semi-definite (for
``laplacian="cotan"`` it is the *negated* libigl ``cotmatrix``), so the
generalized eigenproblem ``S φ = λ M φ`` has ``λ >= 0``, matching the paper's
``Δφ_k = -λ_k φ_k``. ``M⁻¹ S`` is the discrete ``-Δ``. Eigenvectors are orthonormal in the mass
inner product, ``vectors.T @ diag(mass) @ vectors = I``; boundaries get the free (Neumann)
condition, and each connected component adds one zero eigenvalue.

Units (Section 6.1): with ``units="normalized"`` (the default) the mass is divided by the mean
vertex area, so that a vertex has unit area on average and ``t = 1`` covers
about a one-ring. ``area_unit`` is the mean vertex area in the mesh's own
units (mean vertex length for a polyline); with ``L = area_unit ** (1/dim)``
the physical values are ``λ_phys = λ / L²`` (``Spectrum.physical_values``) and ``t_phys = t · L²``.
``mean_curvature`` returns 1/length in the mesh's own units.

Where the cotangent operator is undefined (unreferenced vertices, zero-area faces, a repeated vertex
in a face), :func:`laplace_beltrami` raises an :class:`~mhw.errors.OperatorError` naming the remedy
(``mhw.clean_mesh``, or ``laplacian="robust"``); non-manifold edges give a correct result with a
:class:`~mhw.errors.MeshWarning`; needles and inconsistent orientation a correct result. A scan's
worst triangles can make λ_max very large, and every eigen-free degree with it (the eigen-free
route warns; ``laplacian="intrinsic_delaunay"`` is the cure).
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np
import scipy.sparse as sp

from mhw.errors import InputError, InputTypeError, MeshWarning, OperatorError, remedy, warn
from mhw.mesh.mesh import Mesh
from mhw.mesh.repair import degenerate_faces, nonmanifold_edges

__all__ = ["LaplaceBeltrami", "laplace_beltrami", "length_unit", "symmetric_form", "one_norm", "LAPLACIANS",
           "MASS_TYPES"]

LAPLACIANS = ("cotan", "intrinsic_delaunay", "robust", "polyline")
MASS_TYPES = ("voronoi", "barycentric")
#: ``units=``: the mean vertex area divided out (the paper's Section 6.1), or the mesh's own.
UNITS = ("normalized", "physical")


@dataclass(frozen=True, eq=False)
class LaplaceBeltrami:
    """A discrete Laplace–Beltrami operator ``(S, M)``.

    Attributes
    ----------
    stiffness : scipy.sparse.csr_matrix, shape (n, n)
        Symmetric positive semi-definite; constants are in its null space.
    mass : ndarray, shape (n,)
        Lumped (diagonal) mass, positive; in normalized units when
        ``units="normalized"`` (then ``mass.mean() == 1``).
    area_unit : float
        The mean vertex area that was divided out of the mass, in the mesh's
        units (mean vertex length for a polyline); 1.0 when ``units="physical"``.
    dim : int
        Intrinsic dimension (2 surfaces, 1 polylines).
    laplacian, mass_type, units
        The parameters it was built with.
    key : str
        Content hash of the mesh and every parameter (the spectral cache key).
    """

    stiffness: sp.csr_matrix
    mass: np.ndarray
    area_unit: float
    dim: int
    laplacian: str
    mass_type: str
    units: str
    key: str

    @property
    def n(self) -> int:
        return int(self.mass.shape[0])

    @property
    def length_unit(self) -> float:
        """See :func:`length_unit`."""
        return length_unit(self.area_unit, self.dim)

    def symmetric(self) -> sp.csc_matrix:
        """The symmetric form M^{-1/2} S M^{-1/2} (see :func:`symmetric_form`; formed once)."""
        return self._symmetric

    @cached_property
    def _symmetric(self) -> sp.csc_matrix:
        return symmetric_form(self.stiffness, self.mass)

    @cached_property
    def lambda_max(self) -> float:
        """An upper bound of every eigenvalue: ‖A‖₁ of the symmetric form (Gershgorin)."""
        return one_norm(self.symmetric())

    @cached_property
    def components(self) -> tuple[int, np.ndarray]:
        """``(count, labels (n,))``: the connected components of the operator's graph, whose
        indicator functions span its null space (one zero eigenvalue each)."""
        from scipy.sparse.csgraph import connected_components

        count, labels = connected_components(self.stiffness, directed=False)
        return int(count), labels

    @cached_property
    def _inverse_diagonals(self) -> dict:
        return {}

    def inverse_diagonal(self, sigma: float) -> tuple[np.ndarray, float]:
        """``(diag (A − σI)⁻¹, its relative error)`` of the symmetric form A, by selected inversion
        (:func:`mhw.spectral.factor.inverse_diagonal`); kept for the last few σ asked."""
        held = self._inverse_diagonals
        if sigma not in held:
            from mhw.spectral.factor import inverse_diagonal

            while len(held) >= 3:
                held.pop(next(iter(held)))
            held[sigma] = inverse_diagonal(self.symmetric(), sigma)
        return held[sigma]

    def inverse_diagonals(self) -> list[float]:
        """The σ whose diag (A − σI)⁻¹ is held (:meth:`inverse_diagonal`)."""
        return list(self._inverse_diagonals)

    def apply(self, f: np.ndarray) -> np.ndarray:
        """``M⁻¹ S f``, the discrete ``-Δ f``; ``f`` is (n,) or (n, c)."""
        f = np.asarray(f, dtype=np.float64)
        out = self.stiffness @ f
        return out / (self.mass if f.ndim == 1 else self.mass[:, None])

    def __repr__(self) -> str:
        return (
            f"LaplaceBeltrami(n={self.n}, laplacian={self.laplacian!r}, mass_type={self.mass_type!r}, "
            f"units={self.units!r}, area_unit={self.area_unit:.6g})"
        )


def length_unit(area_unit: float, dim: int) -> float:
    """L = area_unit^(1/dim), the normalization's unit of length: λ_phys = λ / L², t_phys = t · L²."""
    return float(area_unit ** (1.0 / dim))


def symmetric_form(stiffness: sp.csr_matrix | sp.csc_matrix, mass: np.ndarray) -> sp.csc_matrix:
    """A = M^{-1/2} S M^{-1/2}, exactly symmetric (CSC): the same spectrum as M⁻¹S."""
    d = 1.0 / np.sqrt(mass)
    a = sp.csr_matrix(sp.diags(d) @ stiffness @ sp.diags(d))
    return ((a + a.T) * 0.5).tocsc()


def one_norm(a: sp.csr_matrix | sp.csc_matrix) -> float:
    """‖A‖₁, the largest absolute column sum: an upper bound of every |eigenvalue| (Gershgorin)."""
    return float(abs(a).sum(axis=0, dtype=np.float64).max())


def _cotan(mesh: Mesh, mass_type: str) -> tuple[sp.csr_matrix | sp.csc_matrix, np.ndarray]:
    import igl

    s = -igl.cotmatrix(mesh.vertices, mesh.faces)
    mtype = igl.MASSMATRIX_TYPE_VORONOI if mass_type == "voronoi" else igl.MASSMATRIX_TYPE_BARYCENTRIC
    m = igl.massmatrix(mesh.vertices, mesh.faces, mtype).diagonal()
    return s, m


def _intrinsic_delaunay(mesh: Mesh, mass_type: str) -> tuple[sp.csr_matrix | sp.csc_matrix, np.ndarray]:
    import igl

    lap, lengths, faces = igl.intrinsic_delaunay_cotmatrix(mesh.vertices, mesh.faces)
    mtype = igl.MASSMATRIX_TYPE_VORONOI if mass_type == "voronoi" else igl.MASSMATRIX_TYPE_BARYCENTRIC
    m = igl.massmatrix_intrinsic(lengths, faces, mtype).diagonal()
    return -lap, m


def _robust(mesh: Mesh, mollify_factor: float,
            n_neighbors: int) -> tuple[sp.csr_matrix | sp.csc_matrix, np.ndarray]:
    import robust_laplacian

    try:
        if mesh.dim == 0:
            if mesh.n_vertices < 3:
                raise OperatorError("a point-cloud Laplacian needs at least three points")
            s, m = robust_laplacian.point_cloud_laplacian(
                np.array(mesh.vertices), mollify_factor=mollify_factor,
                n_neighbors=int(min(n_neighbors, mesh.n_vertices - 1)),
            )
        else:
            s, m = robust_laplacian.mesh_laplacian(
                np.array(mesh.vertices), np.array(mesh.faces), mollify_factor=mollify_factor
            )
    except RuntimeError as exc:
        raise OperatorError(f"robust-laplacian could not build the operator ({exc})") from None
    return s, m.diagonal()


def _polyline(mesh: Mesh) -> tuple[sp.csr_matrix | sp.csc_matrix, np.ndarray]:
    """Linear finite elements on the edges: w_e = 1/|e|, lumped mass = half the edge lengths."""
    v, e = mesh.vertices, mesh.faces
    length = np.linalg.norm(v[e[:, 0]] - v[e[:, 1]], axis=1)
    n = mesh.n_vertices
    w = 1.0 / length
    i, j = e[:, 0], e[:, 1]
    rows = np.concatenate([i, j, i, j])
    cols = np.concatenate([j, i, i, j])
    vals = np.concatenate([-w, -w, w, w])
    s = sp.coo_matrix((vals, (rows, cols)), shape=(n, n)).tocsr()
    m = np.bincount(i, length / 2, minlength=n) + np.bincount(j, length / 2, minlength=n)
    return s, m


def _operator_key(mesh: Mesh, params: dict) -> str:
    h = hashlib.sha256()
    h.update(b"mhw-operator-v1")
    h.update(mesh.content_hash().encode())
    h.update(repr(sorted(params.items())).encode())
    return h.hexdigest()


def laplace_beltrami(
    mesh: Mesh,
    laplacian: str = "cotan",
    mass_type: str = "voronoi",
    units: str = "normalized",
    *,
    mollify_factor: float = 1e-5,
    n_neighbors: int = 30,
) -> LaplaceBeltrami:
    """Build the Laplace–Beltrami operator ``(S, M)`` of ``mesh`` (Eq. 3).

    Parameters
    ----------
    mesh : Mesh
        A triangle mesh, a polyline (edges) or, for ``laplacian="robust"``, a
        point cloud.
    laplacian : {"cotan", "intrinsic_delaunay", "robust", "polyline"}
        ``"cotan"``: libigl's cotangent matrix and mass matrix.
        ``"intrinsic_delaunay"``: libigl's cotangent matrix on the intrinsic
        Delaunay triangulation (non-negative weights) with its intrinsic mass.
        ``"robust"``: the tufted intrinsic Laplacian of the ``robust-laplacian``
        package, for non-manifold meshes, degenerate faces and point clouds.
        ``"polyline"``: linear elements on a curve; chosen automatically for a
        polyline mesh.
    mass_type : {"voronoi", "barycentric"}
        The lumped mass for "cotan" and "intrinsic_delaunay".
    units : {"normalized", "physical"}
        ``"normalized"``: the mass divided by the mean vertex area (Section 6.1; see module doc),
        so that eigenvalues and scales t are in units of mean vertex area 1; ``"physical"``: the
        mesh's own.
    mollify_factor, n_neighbors
        Passed to ``robust-laplacian`` for ``laplacian="robust"``.

    Returns
    -------
    LaplaceBeltrami
        ``stiffness`` (n, n) symmetric PSD, ``mass`` (n,), ``area_unit``.

    Raises
    ------
    OperatorError
        When the operator would not be well defined: unreferenced vertices
        (zero mass) or degenerate faces; the message names the remedy
        (``mhw.clean_mesh`` or ``laplacian="robust"``). InputError for an unknown
        ``laplacian`` or ``mass_type``.

    Examples
    --------
    >>> import numpy as np, mhw
    >>> op = mhw.laplace_beltrami(mhw.mesh.shapes.icosphere(2))
    >>> bool(np.allclose(op.stiffness @ np.ones(op.n), 0)), round(float(op.mass.mean()), 12)
    (True, 1.0)
    """
    laplacian = _check_request(mesh, laplacian, mass_type)
    if units not in UNITS:
        raise InputError(f"units must be one of {', '.join(map(repr, UNITS))}, got {units!r}")
    normalize = units == "normalized"
    if laplacian in ("cotan", "intrinsic_delaunay", "polyline"):
        _check_degenerate(mesh, laplacian)
    _check_unreferenced(mesh, laplacian)
    if laplacian == "cotan":
        s, m = _cotan(mesh, mass_type)
    elif laplacian == "intrinsic_delaunay":
        s, m = _intrinsic_delaunay(mesh, mass_type)
    elif laplacian == "robust":
        s, m = _robust(mesh, mollify_factor, n_neighbors)
    else:
        s, m = _polyline(mesh)
    s, m = _checked_matrices(mesh, s, m, laplacian)
    dim = 1 if laplacian == "polyline" else 2
    area_unit = float(m.mean()) if normalize else 1.0
    if normalize:
        m = m / area_unit
        # rescaling lengths by L = area_unit**(1/dim) scales stiffness by L**(dim-2)
        s = s * (area_unit ** ((2.0 - dim) / dim))
    params: dict[str, object] = dict(method=laplacian, mass=mass_type, units=units)
    if laplacian == "robust":
        params.update(mollify_factor=float(mollify_factor), n_neighbors=int(n_neighbors))
    return LaplaceBeltrami(stiffness=s.tocsr(), mass=m, area_unit=area_unit, dim=dim, laplacian=laplacian,
                           mass_type=mass_type, units=units,
                           key=_operator_key(mesh, params))


def _check_request(mesh: object, laplacian: str, mass_type: str) -> str:
    """The laplacian that applies to ``mesh`` (polyline for curves), or an error naming the right one."""
    if not isinstance(mesh, Mesh):
        raise InputTypeError(
            f"laplace_beltrami expects an mhw.Mesh, got {type(mesh).__name__}; "
            "wrap arrays with mhw.Mesh(vertices, faces)"
        )
    if laplacian not in LAPLACIANS:
        raise InputError(f"unknown laplacian {laplacian!r}; choose one of {', '.join(LAPLACIANS)}")
    if mass_type not in MASS_TYPES:
        raise InputError(f"unknown mass_type {mass_type!r}; choose one of {', '.join(MASS_TYPES)}")
    if mesh.is_polyline and laplacian != "robust":
        laplacian = "polyline"
    if laplacian == "polyline" and not mesh.is_polyline:
        raise OperatorError(f"{remedy('method_polyline')} needs a mesh of edges, shape (m, 2) (a polyline); "
                            "for a triangle mesh choose cotan, intrinsic_delaunay or robust")
    if mesh.is_point_cloud and laplacian != "robust":
        raise OperatorError(
            f"a point cloud has no faces; use {remedy('robust')} (robust-laplacian's point-cloud Laplacian)"
        )
    if mesh.is_polyline and laplacian == "robust":
        raise OperatorError(f"{remedy('robust')} works on triangles and point clouds, not polylines")
    if mesh.n_vertices < 2:
        raise OperatorError("the Laplace–Beltrami operator needs at least two vertices")
    return laplacian


def _check_degenerate(mesh: Mesh, laplacian: str) -> None:
    """Refuse degenerate faces (the cotangent weights are undefined there)."""
    degen = degenerate_faces(mesh)
    if degen.size:
        raise OperatorError(
            f"{degen.size} degenerate faces (zero area or a repeated vertex, first: face "
            f"{degen[0]}) make the {laplacian} operator undefined; use "
            f"{remedy('clean')} to remove them, or {remedy('robust')}"
        )


def _check_unreferenced(mesh: Mesh, laplacian: str) -> None:
    """Refuse vertices used by no face, with every laplacian (each would be a component of its own)."""
    if mesh.n_faces:
        used = np.zeros(mesh.n_vertices, dtype=bool)
        used[mesh.faces.ravel()] = True
        if not used.all():
            # each one would be a component of its own with a zero eigenvalue (robust gives
            # them a mollified mass), so a basis of k < their number would be all zeros
            first = int(np.flatnonzero(~used)[0])
            raise OperatorError(
                f"{int((~used).sum())} vertices are used by no face (first: vertex {first}); the "
                f"{laplacian} operator would give each of them a zero eigenvalue of its own. Use "
                f"{remedy('clean_map')}"
            )


def _checked_matrices(mesh: Mesh, s: Any, m: np.ndarray, laplacian: str) -> tuple[sp.csr_matrix, np.ndarray]:
    """``(S, m)`` sized to the mesh, exactly symmetric, positive mass and finite, or an OperatorError."""
    n = mesh.n_vertices
    m = np.asarray(m, dtype=np.float64).ravel()
    if m.shape[0] < n:  # libigl sizes M by the largest face index
        m = np.concatenate([m, np.zeros(n - m.shape[0])])
    if s.shape != (n, n):
        s = sp.csr_matrix(s)
        s.resize((n, n))
    s = sp.csr_matrix(s, dtype=np.float64)
    s = ((s + s.T) * 0.5).tocsr()
    s.sum_duplicates()
    s.eliminate_zeros()
    zero = np.flatnonzero(~(m > 0))
    if zero.size:
        raise OperatorError(
            f"{zero.size} vertices have zero mass (first: vertex {zero[0]}); they are not used "
            f"by any face, so the operator is undefined there. Use {remedy('clean_map')}"
        )
    if not (np.isfinite(s.data).all() and np.isfinite(m).all()):
        raise OperatorError(
            "the operator has NaN or infinite entries (near-degenerate faces); use "
            f"{remedy('clean')} or {remedy('robust')}"
        )
    if laplacian in ("cotan", "intrinsic_delaunay") and mesh.dim == 2:
        bad = nonmanifold_edges(mesh.faces)
        if bad.size:
            warn(
                f"the mesh has {len(bad)} non-manifold edges; the {laplacian} "
                f"operator is defined but {remedy('robust')} is made for such meshes",
                MeshWarning,
            )
    return s, m
