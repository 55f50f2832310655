"""Keypoints drawn as balls that never hide the shape (Fig. 8: "green balls whose sizes depend on their scales").

A ball's radius follows its scale: a quarter of the MHW's zero crossing, r = ½ √t mean vertex
spacings (the wavelet ψ_t changes sign about 2 √t from its centre, t in normalized units), kept
between :data:`SMALLEST` and :data:`LARGEST` of the bounding diagonal so that every ball can be
found and none covers a limb. Then, in this order:

- near-duplicates are merged for display: a keypoint whose ball would overlap a stronger one's
  by more than :data:`DUPLICATE` of the smaller radius is not drawn, whatever their scales (the
  same feature found at adjacent scales, or a small ball that a large one would swallow; the
  Features themselves are unchanged);
- each radius is capped by the local feature size, half the distance to the nearest other ball
  drawn, so that no two balls overlap;
- the balls' cross-sections together are at most :data:`COVER` of a quarter of the surface's
  area (a convex body's mean projected area), every radius shrunk alike where they would be more.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from mhw.mesh.mesh import Mesh
from mhw.ui.saliency import points3

if TYPE_CHECKING:
    import pyvista

    from mhw.apps.features import Features

__all__ = ["ball_layout", "feature_glyphs", "SMALLEST", "LARGEST", "DUPLICATE", "COVER"]

#: The smallest and largest ball radius, as fractions of the bounding diagonal.
SMALLEST, LARGEST = 0.012, 0.045
#: Two balls overlapping by more than this fraction of the smaller radius show one place twice:
#: the weaker is not drawn.
DUPLICATE = 1.0 / 3.0
#: The most the balls' cross-sections may cover of a quarter of the surface's area.
COVER = 0.12


def _surface_area(mesh: Mesh) -> float:
    v, f = points3(mesh), np.asarray(mesh.faces)
    if mesh.dim != 2 or not len(f):
        return 0.0
    return float(0.5 * np.linalg.norm(np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]]), axis=1).sum())


def ball_layout(mesh: Mesh, feats: Features) -> tuple[np.ndarray, np.ndarray]:
    """``(drawn, radii)``: the indices into ``feats`` of the keypoints drawn and their ball radii
    (mesh units), by the rules of the module. Empty arrays for no keypoints."""
    if not len(feats):
        return np.zeros(0, np.int64), np.zeros(0)
    v = points3(mesh)
    diag = float(np.linalg.norm(np.ptp(v, axis=0))) or 1.0
    area = _surface_area(mesh)
    spacing = np.sqrt(area / mesh.n_vertices) if area > 0 else diag / np.sqrt(mesh.n_vertices)
    t = np.asarray(feats.t, dtype=np.float64)
    pos = np.asarray(feats.position, dtype=np.float64)
    pos = pos if pos.shape[1] == 3 else np.column_stack([pos, np.zeros(len(pos))])
    base = np.clip(0.5 * np.sqrt(t) * spacing, SMALLEST * diag, LARGEST * diag)
    drawn: list[int] = []
    for i in range(len(t)):  # strongest first
        if drawn:
            j = np.array(drawn)
            gap = np.linalg.norm(pos[j] - pos[i], axis=1)
            overlap = base[j] + base[i] - gap
            if (overlap > DUPLICATE * np.minimum(base[j], base[i])).any():
                continue
        drawn.append(i)
    keep = np.array(drawn, dtype=np.int64)
    radii = base[keep].copy()
    if keep.size > 1:
        from scipy.spatial import cKDTree

        gap = np.asarray(cKDTree(pos[keep]).query(pos[keep], k=2)[0])[:, 1]
        radii = np.minimum(radii, gap / 2)
    if area > 0:
        budget = COVER * area / 4
        cross = float(np.pi * (radii ** 2).sum())
        if cross > budget:
            radii *= np.sqrt(budget / cross)
    return keep, radii


def feature_glyphs(mesh: Mesh, feats: Features) -> pyvista.PolyData | None:
    """The keypoints' balls (:func:`ball_layout`) as one ``pyvista.PolyData``, each point carrying
    its keypoint's ``radius`` and scale ``t``; None when there are no keypoints."""
    import pyvista as pv

    keep, radii = ball_layout(mesh, feats)
    if not keep.size:
        return None
    pos = np.asarray(feats.position, dtype=np.float64)[keep]
    pos = pos if pos.shape[1] == 3 else np.column_stack([pos, np.zeros(len(pos))])
    cloud = pv.PolyData(pos)
    cloud.point_data["radius"] = radii
    cloud.point_data["t"] = np.asarray(feats.t, dtype=np.float64)[keep]
    return cloud.glyph(scale="radius", orient=False,
                       geom=pv.Sphere(radius=1.0, theta_resolution=16, phi_resolution=16))
