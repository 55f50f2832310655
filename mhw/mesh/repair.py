"""What is troublesome about a mesh (:func:`diagnose`) and its repair (:func:`clean_mesh`).

``mhw.diagnose(mesh)`` reports unreferenced vertices, degenerate and duplicate faces, non-manifold
edges and vertices, components, boundary loops and inconsistent orientation. Where the cotangent
operator is undefined, ``laplace_beltrami`` raises an :class:`~mhw.errors.OperatorError` that names
the remedy: ``mhw.clean_mesh(mesh)``, which returns the repaired mesh and the index map back to your
vertices (see :func:`to_input_vertices`), or ``laplacian="robust"`` (the tufted intrinsic Laplacian of
robust-laplacian, also for point clouds). On the command line the same remedies are ``--clean`` and
``--laplacian robust``, and the messages say so. Every mesh in ../shared/meshes gets its eigenpairs
directly or through that remedy (the raw Stanford bunny needs ``--clean`` for its 1,113
unreferenced vertices; tests/ui/test_cli.py runs every command on every raw mesh).

Vertices that no face uses are refused by every discretisation, robust included: each would be a
component of its own with a zero eigenvalue, so k eigenpairs could be all zeros.
:func:`largest_component` keeps the component with the most faces (with its index map, like
``clean_mesh``), which is what :mod:`mhw.apps.poses` asks for.

libigl does the geometry: cotangents, masses, adjacency, components, duplicate faces, the edge
map, unreferenced vertices, subdivision.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import igl
import numpy as np
import numpy.typing as npt
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components

from mhw.errors import MeshError, Message, remedy, render
from mhw.mesh.mesh import Mesh

__all__ = ["Diagnosis", "diagnose", "clean_mesh", "largest_component", "degenerate_faces", "vertex_components"]


def _edge_lengths_sq(mesh: Mesh) -> np.ndarray:
    v, f = mesh.vertices, mesh.faces
    if mesh.dim == 1:
        return np.sum((v[f[:, 0]] - v[f[:, 1]]) ** 2, axis=1)
    return np.stack(
        [np.sum((v[f[:, a]] - v[f[:, b]]) ** 2, axis=1) for a, b in ((1, 2), (2, 0), (0, 1))],
        axis=1,
    )


def degenerate_faces(mesh: Mesh, rtol: float = 1e-12) -> np.ndarray:
    """Indices of faces that have (numerically) zero measure.

    A triangle is degenerate when twice its area is below ``rtol`` times the
    mean squared edge length of the mesh, or when it repeats a vertex; a
    polyline edge when its length is below ``sqrt(rtol)`` times the mean length.
    """
    if mesh.dim == 0 or mesh.n_faces == 0:
        return np.zeros(0, dtype=np.int64)
    f = mesh.faces
    repeated = (f[:, 0] == f[:, 1]) if mesh.dim == 1 else (
        (f[:, 0] == f[:, 1]) | (f[:, 1] == f[:, 2]) | (f[:, 2] == f[:, 0])
    )
    l2 = _edge_lengths_sq(mesh)
    scale = float(np.mean(l2)) if l2.size else 0.0
    if mesh.dim == 1:
        small = l2 <= rtol * scale
    else:
        v = mesh.vertices
        dbl = np.linalg.norm(np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]]), axis=1)
        small = dbl <= rtol * scale
    return np.flatnonzero(repeated | small)


def vertex_adjacency(mesh: Mesh) -> sp.csr_matrix:
    """The symmetric vertex adjacency through the edges, (n, n) CSR with sorted indices (libigl)."""
    n = mesh.n_vertices
    if mesh.n_faces == 0 or mesh.dim == 0:
        return sp.csr_matrix((n, n))
    a = sp.csr_matrix(igl.adjacency_matrix(mesh.faces), dtype=np.float64)
    a.resize((n, n))  # libigl sizes it by the largest index used
    a.sort_indices()
    return a


def vertex_components(mesh: Mesh) -> tuple[int, np.ndarray]:
    """Connected components of the vertices through the faces (libigl's ``vertex_components``).

    Returns ``(count, labels)`` with ``labels`` of shape (n,). A vertex no face
    uses is a component of its own.
    """
    n = mesh.n_vertices
    if mesh.n_faces == 0 or mesh.dim == 0:
        return n, np.arange(n)
    got = np.asarray(igl.vertex_components(mesh.faces), dtype=np.int64)
    labels = np.empty(n, dtype=np.int64)
    labels[: got.size] = got
    labels[got.size:] = got.max() + 1 + np.arange(n - got.size)  # beyond the largest index used
    return int(labels.max()) + 1, labels


def _duplicate_rows(f: np.ndarray) -> np.ndarray:
    """Indices of faces whose vertex set (order ignored) occurs more than once (libigl)."""
    _, _, ic = igl.unique_simplices(f)
    return np.flatnonzero(np.bincount(ic)[ic] > 1)


def _edge_face_counts(faces: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """libigl's unique edge map: ``(unique edges (e, 2), faces per edge (e,), half-edge → edge)``."""
    _, unique, emap, cumulative, _ = igl.unique_edge_map(faces)
    return np.sort(unique, axis=1), np.diff(cumulative), emap


def nonmanifold_edges(faces: np.ndarray) -> np.ndarray:
    """Undirected edges (sorted rows, shape (e, 2)) shared by more than two triangles.

    From libigl's unique edge map. libigl's ``is_edge_manifold`` answers the yes/no
    question right, but its per-edge flags in the Python bindings mark the other edges
    of the faces (tests/test_repair.py shows it), so they are not used.
    """
    if len(faces) == 0:
        return np.zeros((0, 2), dtype=np.int64)
    unique, count, _ = _edge_face_counts(faces)
    return unique[count > 2]


def boundary_loop_count(boundary: np.ndarray, n: int) -> int:
    """Connected pieces of the boundary-edge graph (``boundary``: (b, 2) edges).

    Hand-written because libigl's ``boundary_loop_all`` walks each loop as a
    simple cycle: where a boundary is pinched (two loops through one vertex, as
    on the teapot's and the beetle's patches) it drops edges and splits or merges
    pieces (tests/test_repair.py shows it on a bow tie and the shared meshes).
    """
    if len(boundary) == 0:
        return 0
    a = sp.coo_matrix((np.ones(len(boundary)), (boundary[:, 0], boundary[:, 1])), shape=(n, n))
    _, labels = connected_components(a + a.T, directed=False)
    return int(np.unique(labels[np.unique(boundary)]).size)


@dataclass(frozen=True)
class Diagnosis:
    """What :func:`diagnose` found. Index arrays refer to the input mesh.

    ``problems`` lists what keeps the cotangent operator from being well
    defined (unreferenced vertices, degenerate faces); ``notes`` lists what is
    fine for mhw but worth knowing (boundaries, components, non-manifoldness).
    """

    n_vertices: int
    n_faces: int
    dim: int
    unreferenced_vertices: np.ndarray
    degenerate_faces: np.ndarray
    duplicate_faces: np.ndarray
    nonmanifold_edges: np.ndarray
    nonmanifold_vertices: np.ndarray
    n_components: int
    n_boundary_edges: int
    n_boundary_loops: int  # connected pieces of the boundary-edge graph
    inconsistently_oriented_edges: int
    problems: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        """True when nothing stands in the way of the cotangent operator."""
        return not self.problems

    @property
    def is_manifold(self) -> bool:
        return self.nonmanifold_edges.size == 0 and self.nonmanifold_vertices.size == 0

    @property
    def is_closed(self) -> bool:
        return self.n_boundary_edges == 0

    def __str__(self) -> str:
        kind = {2: "triangles", 1: "polyline edges", 0: "points"}[self.dim]
        lines = [f"{self.n_vertices} vertices, {self.n_faces} {kind}"]
        lines += [f"problem: {render(p)}" for p in self.problems]
        lines += [f"note: {render(n)}" for n in self.notes]
        if self.ok and not self.notes:
            lines.append("no problems found")
        return "\n".join(lines)


def diagnose(mesh: Mesh) -> Diagnosis:
    """Report what is troublesome about ``mesh``.

    Checks unreferenced vertices, degenerate faces (zero area or a repeated
    vertex), duplicate faces, non-manifold edges (more than two faces) and
    vertices, connected components, boundary edges and loops, and
    inconsistent orientation. Nothing is modified.

    Examples
    --------
    >>> import mhw
    >>> d = mhw.diagnose(mhw.Mesh([[0, 0, 0], [1, 0, 0], [0, 1, 0], [5, 5, 5]], [[0, 1, 2]]))
    >>> d.unreferenced_vertices.tolist(), d.n_boundary_loops
    ([3], 1)
    """
    n, f = mesh.n_vertices, mesh.faces
    referenced = np.zeros(n, dtype=bool)
    referenced[f.ravel()] = True
    unref = np.flatnonzero(~referenced) if mesh.dim else np.zeros(0, dtype=np.int64)
    degen = degenerate_faces(mesh)
    if mesh.dim == 2 and mesh.n_faces:
        facts = _surface_facts(f, n, referenced, check_vertices=not degen.size)
    elif mesh.dim == 1 and mesh.n_faces:
        deg = np.bincount(mesh.edges.ravel(), minlength=n)
        ends = int(np.sum(deg == 1))  # open ends of the curve
        facts = dict(duplicate_faces=_duplicate_rows(f), nonmanifold_edges=np.zeros((0, 2), dtype=np.int64),
                     nonmanifold_vertices=np.flatnonzero(deg > 2), n_boundary_edges=ends,
                     n_boundary_loops=ends // 2, inconsistently_oriented_edges=0)
    else:
        empty = np.zeros(0, dtype=np.int64)
        facts = dict(duplicate_faces=empty, nonmanifold_edges=np.zeros((0, 2), dtype=np.int64),
                     nonmanifold_vertices=empty, n_boundary_edges=0, n_boundary_loops=0,
                     inconsistently_oriented_edges=0)
    _, labels = vertex_components(mesh) if mesh.dim else (n, np.arange(n))
    n_comp = len(np.unique(labels[referenced])) if mesh.dim else n
    problems, notes = _findings(mesh.dim, unref, degen, n_comp, facts)
    return Diagnosis(n_vertices=n, n_faces=mesh.n_faces, dim=mesh.dim, unreferenced_vertices=unref,
                     degenerate_faces=degen, n_components=n_comp, problems=problems, notes=notes, **facts)


def _surface_facts(f: np.ndarray, n: int, referenced: np.ndarray, check_vertices: bool) -> dict:
    """Duplicates, non-manifold edges and vertices, boundary and orientation of a triangle mesh."""
    unique, count, emap = _edge_face_counts(f)
    bnd = unique[count == 1]
    # a half-edge's direction against its unique edge's: two in one direction = inconsistent
    half = np.concatenate([f[:, [1, 2]], f[:, [2, 0]], f[:, [0, 1]]])
    _, dcount = np.unique(emap * 2 + (half[:, 0] < half[:, 1]), return_counts=True)
    nm_verts = np.zeros(0, dtype=np.int64)
    if check_vertices:  # libigl's test needs faces without repeated vertices
        vm = np.ones(n, dtype=bool)
        got = np.asarray(igl.is_vertex_manifold(f), dtype=bool)  # sized by max index + 1
        vm[: got.size] = got
        nm_verts = np.flatnonzero(~vm & referenced)
    return dict(duplicate_faces=_duplicate_rows(f), nonmanifold_edges=unique[count > 2],
                nonmanifold_vertices=nm_verts, n_boundary_edges=len(bnd),
                n_boundary_loops=boundary_loop_count(bnd, n),
                inconsistently_oriented_edges=int(np.sum(dcount > 1)))


def _findings(dim: int, unref: np.ndarray, degen: np.ndarray, n_comp: int,
              facts: dict) -> tuple[list[str], list[str]]:
    """The problems (what stops the cotangent operator) and notes (what is worth knowing)."""
    problems: list[str] = []
    notes: list[str] = []
    if unref.size:
        problems.append(Message(
            f"{unref.size} unreferenced vertices (no face uses them; they have no area): "
            f"use {remedy('clean_map')}"
        ))
    if degen.size:
        problems.append(Message(
            f"{degen.size} degenerate faces (zero area or a repeated vertex): "
            f"use {remedy('clean')}, or {remedy('robust')}"
        ))
    if facts["duplicate_faces"].size:
        notes.append(f"{facts['duplicate_faces'].size} faces share their vertex set with another face")
    if facts["nonmanifold_edges"].size:
        notes.append(Message(
            f"{len(facts['nonmanifold_edges'])} non-manifold edges (more than two faces); the cotangent "
            f"operator is still defined there, {remedy('robust')} is made for this case"
        ))
    if facts["nonmanifold_vertices"].size:
        notes.append(f"{facts['nonmanifold_vertices'].size} non-manifold vertices")
    if n_comp > 1:
        notes.append(f"{n_comp} connected components (one zero eigenvalue each)")
    if dim == 2 and facts["n_boundary_edges"]:
        notes.append(
            f"{facts['n_boundary_loops']} boundary loops ({facts['n_boundary_edges']} boundary edges); "
            "the eigenbasis uses the free (Neumann) condition there"
        )
    if dim == 1 and facts["n_boundary_edges"]:
        notes.append(f"{facts['n_boundary_edges']} open curve ends (Neumann condition)")
    if facts["inconsistently_oriented_edges"]:
        notes.append(f"{facts['inconsistently_oriented_edges']} edges are traversed twice in the same "
                     "direction (inconsistent orientation; normals may flip)")
    if dim == 0:
        notes.append(Message(f"point cloud: only {remedy('robust')} builds an operator"))
    return problems, notes


def clean_mesh(mesh: Mesh, *, split_nonmanifold: bool = False) -> tuple[Mesh, np.ndarray]:
    """Repair ``mesh`` for the cotangent operator.

    Removes degenerate faces (zero area, repeated vertex), duplicate faces (one
    copy is kept) and then every vertex no face uses. With
    ``split_nonmanifold=True`` non-manifold edges and vertices are also split
    with libigl's ``split_nonmanifold`` (which duplicates vertices).

    Returns
    -------
    clean : Mesh
        The repaired mesh.
    index_map : ndarray of int, shape (clean.n_vertices,)
        ``index_map[i]`` is the input vertex that clean vertex ``i`` came from,
        so ``values_on_input[index_map] = values_on_clean`` carries a result back
        (see :func:`mhw.mesh.to_input_vertices`).

    Examples
    --------
    >>> import mhw
    >>> m = mhw.Mesh([[9, 9, 9], [0, 0, 0], [1, 0, 0], [0, 1, 0]], [[1, 2, 3], [1, 1, 2]])
    >>> clean, index_map = mhw.clean_mesh(m)
    >>> clean.n_vertices, clean.n_faces, index_map.tolist()
    (3, 1, [1, 2, 3])
    """
    if mesh.dim == 0:
        return mesh, np.arange(mesh.n_vertices)
    f = mesh.faces
    keep = np.ones(len(f), dtype=bool)
    keep[degenerate_faces(mesh)] = False
    f = f[keep]
    if len(f):
        # one copy of each vertex set, the first in the file, whatever its orientation
        # (libigl's resolve_duplicated_faces drops both faces of an oppositely oriented
        # pair, which would punch a hole where a scan has a doubled face)
        _, first, _ = igl.unique_simplices(f)
        f = f[np.sort(first)]
    v = mesh.vertices
    origin = np.arange(mesh.n_vertices)
    if split_nonmanifold and mesh.dim == 2 and len(f):
        v, f, src = igl.split_nonmanifold(np.array(v), f)
        origin = np.asarray(src, dtype=np.int64)
    if len(f) == 0:
        raise MeshError("every face of the mesh is degenerate (zero area or a repeated vertex): "
                        f"nothing is left to clean; check the file, or use {remedy('robust')} on its points")
    v, f, _, kept = igl.remove_unreferenced(np.asarray(v, dtype=np.float64), f)
    return Mesh(v, f), origin[np.asarray(kept, dtype=np.int64)]


def largest_component(mesh: Mesh) -> tuple[Mesh, np.ndarray]:
    """The connected component with the most faces (ties: the one of the lowest vertex).

    Returns ``(component, index_map)`` with ``index_map[i]`` the input vertex of
    component vertex ``i``, as :func:`clean_mesh` does, so that the two compose:
    ``part, keep = largest_component(clean); input_index = clean_map[keep]``.
    """
    if mesh.dim == 0 or mesh.n_faces == 0:
        raise MeshError("a point cloud has no connected components; largest_component needs faces")
    _, labels = vertex_components(mesh)
    per_face = labels[mesh.faces[:, 0]]
    counts = np.bincount(per_face)
    best = int(np.flatnonzero(counts == counts.max()).min())
    f = mesh.faces[per_face == best]
    v, f, _, kept = igl.remove_unreferenced(np.asarray(mesh.vertices, dtype=np.float64), f)
    return Mesh(v, f), np.asarray(kept, dtype=np.int64)


def to_input_vertices(values: npt.ArrayLike, index_map: np.ndarray, n_input: int, fill: float = np.nan, *,
                      axis: int = 0) -> np.ndarray:
    """Carry per-vertex ``values`` of a cleaned mesh back to the input's vertices.

    ``values`` has the clean mesh's n_clean vertices along ``axis`` (e.g. (n_clean, ...),
    or (T, n_clean, c) with ``axis=1``); the result has n_input there, with ``fill`` at
    input vertices that the clean mesh dropped.
    """
    values = np.moveaxis(np.asarray(values), axis, 0)
    out = np.full((n_input,) + values.shape[1:], fill, dtype=np.result_type(values, fill))
    out[index_map] = values
    return np.moveaxis(out, 0, axis)
