"""Deformed poses with known correspondence: ground truth without a dataset licence.

Kim, Lipman and Funkhouser's protocol (:mod:`mhw.apps.correspondence`) needs pairs of
shapes whose vertex-to-vertex correspondence is known. These are made from any
clean mesh, reproducibly from a seed:

- :func:`arap_pose`: a near-isometric deformation (libigl's as-rigid-as-possible
  solve with a few handle regions moved), same connectivity, so the
  correspondence is the identity;
- :func:`retriangulate`: the same surface with another triangulation (libigl's
  loop upsampling, then edge-collapse decimation back to the face count, every
  vertex projected back onto the surface);
- :func:`transfer`: a pose carried onto another triangulation of the rest shape
  (each vertex follows the barycentric point of the rest surface it lies on);
- :func:`shape_pairs`: the pairs of one mesh, of the :data:`KINDS` "same" (pose,
  same triangulation), "other" (pose, other triangulation; the correspondence is
  the nearest vertex in the rest shape), "noise" (pose with normal noise) and
  "scale" (pose scaled uniformly).

Shapes are in the mesh's own units; nothing here is normalized.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import dijkstra
from scipy.spatial import cKDTree

from mhw.apps.curvature import vertex_normals
from mhw.errors import InputError, MeshError, remedy
from mhw.mesh.mesh import Mesh
from mhw.mesh.repair import vertex_components

__all__ = ["ShapePair", "KINDS", "arap_pose", "retriangulate", "transfer", "add_noise", "shape_pairs",
           "edge_distortion", "mean_edge_length"]

KINDS = ("same", "other", "noise", "scale")


@dataclass(frozen=True)
class ShapePair:
    """Shape A (``source``), shape B (``target``) and the truth between them.

    ``truth`` (n_A,): the vertex of B that corresponds to each vertex of A;
    ``inverse`` (n_B,): the vertex of A for each vertex of B (the nearest, for
    another triangulation). ``distortion`` is :func:`edge_distortion` of the pose
    (before noise or scaling): how far from isometric it is.
    """

    name: str
    kind: str
    pose: int
    source: Mesh
    target: Mesh
    truth: np.ndarray
    inverse: np.ndarray
    distortion: float

    def __repr__(self) -> str:
        return (f"ShapePair({self.name!r}: {self.source.n_vertices} → {self.target.n_vertices} vertices, "
                f"distortion {self.distortion:.3f})")


def _surface(mesh: Mesh) -> tuple[np.ndarray, np.ndarray]:
    if mesh.dim != 2 or mesh.n_faces == 0:
        raise MeshError("poses need a triangle mesh")
    n_comp, _ = vertex_components(mesh)
    if n_comp != 1:
        raise MeshError(f"poses need one connected component without unreferenced vertices, got {n_comp}; "
                        f"use {remedy('largest_component')}")
    return np.array(mesh.vertices, dtype=np.float64), np.array(mesh.faces, dtype=np.int64)


def _edge_lengths(mesh: Mesh, vertices: np.ndarray | None = None) -> np.ndarray:
    """The length of each edge of ``mesh.edges`` (each edge once), with ``vertices`` in place if given."""
    v = mesh.vertices if vertices is None else vertices
    e = mesh.edges
    return np.linalg.norm(v[e[:, 0]] - v[e[:, 1]], axis=1)


def mean_edge_length(mesh: Mesh) -> float:
    """The mean length of the mesh's edges (each edge once), in its units."""
    return float(_edge_lengths(mesh).mean())


def edge_distortion(rest: Mesh, posed: Mesh) -> float:
    """mean over edges of |ℓ_posed / ℓ_rest − 1|: 0 for an isometry of the mesh (same connectivity)."""
    if rest.n_vertices != posed.n_vertices or not np.array_equal(rest.faces, posed.faces):
        raise InputError("edge_distortion compares two meshes of the same connectivity")
    a, b = _edge_lengths(rest), _edge_lengths(rest, posed.vertices)
    keep = a > 0
    return float(np.abs(b[keep] / a[keep] - 1.0).mean())


def _handle_regions(mesh: Mesh, count: int, radius: float, rng: np.random.Generator) -> list[np.ndarray]:
    """``count`` geodesic (edge-graph) balls of ``radius`` around far-apart vertices."""
    v = mesh.vertices
    centres = [int(rng.integers(len(v)))]
    far = np.linalg.norm(v - v[centres[0]], axis=1)
    for _ in range(count):  # farthest-point sampling; the random start is dropped
        centres.append(int(far.argmax()))
        far = np.minimum(far, np.linalg.norm(v - v[centres[-1]], axis=1))
    centres = centres[1:]
    e = mesh.edges  # each edge once: no length counted twice where faces disagree in orientation
    graph = sp.coo_matrix((_edge_lengths(mesh), (e[:, 0], e[:, 1])), shape=(len(v), len(v))).tocsr()
    dist = dijkstra(graph, directed=False, indices=centres, limit=radius)
    taken = np.zeros(len(v), dtype=bool)
    regions = []
    for row in dist:  # disjoint regions, so that no vertex has two targets
        r = np.flatnonzero(np.isfinite(row) & ~taken)
        taken[r] = True
        regions.append(r)
    return regions


def _rotation(rng: np.random.Generator, angle: float) -> np.ndarray:
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(angle) * k + (1 - np.cos(angle)) * (k @ k)


def arap_pose(mesh: Mesh, seed: int = 0, *, handles: int = 3, radius: float = 0.08,
              displacement: float = 0.15, twist: float = 0.6, iterations: int = 30) -> Mesh:
    """A near-isometric pose of ``mesh``, same connectivity (libigl ARAP).

    ``handles`` regions (edge-graph balls of ``radius`` × the bounding-box diagonal
    around far-apart vertices; farthest-point sampling from a seeded start) are
    constrained: the first stays where it is, each other one is moved rigidly by a
    random translation of ``displacement`` × the diagonal and a random rotation of up
    to ``twist`` radians about its centroid. The rest of the surface follows the
    as-rigid-as-possible energy (``iterations`` local–global steps). Reproducible
    from ``seed``; :func:`edge_distortion` says how isometric the result is.
    """
    import igl

    v, f = _surface(mesh)
    if handles < 2:
        raise InputError(f"a pose needs at least 2 handle regions (one fixed), got {handles}")
    rng = np.random.default_rng(seed)
    diag = float(np.linalg.norm(v.max(axis=0) - v.min(axis=0)))
    regions = _handle_regions(mesh, handles, radius * diag, rng)
    targets = []
    for i, r in enumerate(regions):
        if i == 0:
            targets.append(v[r])
            continue
        centre = v[r].mean(axis=0)
        rot = _rotation(rng, rng.uniform(-twist, twist))
        step = rng.normal(size=3)
        step *= displacement * diag / np.linalg.norm(step)
        targets.append((v[r] - centre) @ rot.T + centre + step)
    b = np.concatenate(regions).astype(np.int32)
    data = igl.ARAPData()
    data.max_iter = int(iterations)
    igl.arap_precomputation(v, f, 3, b, data)
    u = igl.arap_solve(np.concatenate(targets), data, v.copy())
    if not np.isfinite(u).all():
        raise MeshError("the ARAP solve failed (non-finite positions); try another seed or smaller handles")
    return Mesh(u, f)


def retriangulate(mesh: Mesh) -> Mesh:
    """The same surface with another triangulation of about as many faces (libigl).

    Loop upsampling without moving vertices, then edge-collapse decimation back to
    the face count; each vertex is then projected onto the original surface. No
    vertex or face of the result is one of the input's (up to coincidence).
    """
    import igl

    v, f = _surface(mesh)
    uv, uf = igl.upsample(v, f)
    out = igl.decimate(np.asfortranarray(uv), np.asfortranarray(uf.astype(np.int32)), len(f))
    dv, df = np.asarray(out[0], dtype=np.float64), np.asarray(out[1], dtype=np.int64)
    used = np.unique(df)
    remap = np.full(len(dv), -1, dtype=np.int64)
    remap[used] = np.arange(used.size)
    _, _, closest = igl.point_mesh_squared_distance(np.ascontiguousarray(dv[used]), v, f)
    return Mesh(np.asarray(closest), remap[df])


def transfer(rest: Mesh, posed: Mesh, points: np.ndarray) -> np.ndarray:
    """Where ``points`` (m, 3) on the rest surface go in the pose: (m, 3).

    Each point is written in barycentric coordinates of its closest rest triangle
    and moved with that triangle's posed vertices (exact for an affine pose).
    ``rest`` and ``posed`` share their faces.
    """
    import igl

    if rest.n_vertices != posed.n_vertices or not np.array_equal(rest.faces, posed.faces):
        raise InputError("transfer needs the rest shape and its pose with the same connectivity")
    v, f = _surface(rest)
    p = np.ascontiguousarray(np.asarray(points, dtype=np.float64))
    _, face, closest = igl.point_mesh_squared_distance(p, v, f)
    tri = f[face]
    bary = igl.barycentric_coordinates(np.ascontiguousarray(closest), v[tri[:, 0]], v[tri[:, 1]],
                                       v[tri[:, 2]])
    u = np.asarray(posed.vertices)
    return np.einsum("mk,mkd->md", bary, u[tri])


def add_noise(mesh: Mesh, sigma: float, seed: int = 0) -> Mesh:
    """Gaussian noise of ``sigma`` × the mean edge length along the vertex normals."""

    rng = np.random.default_rng(seed)
    h = mean_edge_length(mesh)
    offset = rng.normal(scale=sigma * h, size=mesh.n_vertices)
    return mesh.with_vertices(mesh.vertices + offset[:, None] * vertex_normals(mesh))


def shape_pairs(mesh: Mesh, *, poses: int = 3, seed: int = 0, kinds: Iterable[str] = KINDS, name: str = "mesh",
                noise: float = 0.2, scale: float = 2.0, **pose_options: Any) -> list[ShapePair]:
    """The pairs (rest shape A, deformed shape B) of one mesh: ``poses`` × ``kinds``.

    Pose i is :func:`arap_pose` with seed ``seed + i`` (``pose_options`` passed on).
    Kind "same": B is the pose; "other": B is the pose carried onto
    :func:`retriangulate` of the rest shape, and the truth is the nearest vertex of
    that triangulation at rest; "noise": the pose with :func:`add_noise` of ``noise``
    mean edge lengths; "scale": the pose scaled by ``scale`` about its centroid.
    A is always the mesh itself.
    """
    bad = [k for k in kinds if k not in KINDS]
    if bad or not kinds:
        raise InputError(f"unknown pair kinds {bad}; use some of {', '.join(KINDS)}")
    if poses < 1:
        raise InputError(f"poses must be at least 1, got {poses}")
    _surface(mesh)
    identity = np.arange(mesh.n_vertices)
    other: Mesh | None = None
    truth_other = inverse_other = identity
    if "other" in kinds:
        other = retriangulate(mesh)
        truth_other = np.asarray(cKDTree(other.vertices).query(mesh.vertices)[1])
        inverse_other = np.asarray(cKDTree(mesh.vertices).query(other.vertices)[1])
    pairs = []
    for i in range(poses):
        posed = arap_pose(mesh, seed + i, **pose_options)
        distortion = edge_distortion(mesh, posed)
        for kind in kinds:
            truth, inverse = identity, identity
            if kind == "same":
                target = posed
            elif kind == "other" and other is not None:  # made above whenever kinds name it
                target = other.with_vertices(transfer(mesh, posed, other.vertices))
                truth, inverse = truth_other, inverse_other
            elif kind == "noise":
                target = add_noise(posed, noise, seed + i)
            else:
                c = posed.vertices.mean(axis=0)
                target = posed.with_vertices((posed.vertices - c) * scale + c)
            pairs.append(ShapePair(f"{name}/pose{i + 1}/{kind}", kind, i + 1, mesh, target,
                                   np.asarray(truth), np.asarray(inverse), distortion))
    return pairs
