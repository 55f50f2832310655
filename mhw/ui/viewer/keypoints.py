"""The viewer's keypoints mode: :func:`mhw.detect_features`' keypoints at scale t and coarser.

Found once, at the first switch to the mode, with the defaults of ``mhw features``; each set the
slider can show is drawn as ``mhw features --screenshot`` draws it (:mod:`mhw.ui.balls`).
"""

from __future__ import annotations

import dataclasses
import logging
import warnings

import numpy as np

from mhw.apps.features import Features, detect_features
from mhw.errors import AccuracyWarning
from mhw.ui.plot import feature_glyphs, vtk_text
from mhw.ui.viewer.base import ViewerBase

log = logging.getLogger("mhw.ui.viewer")


def _subset(features: Features, keep: np.ndarray) -> Features:
    """The keypoints of ``features`` where ``keep`` (N,) is True, in their order (strongest first)."""
    return dataclasses.replace(features, vertex=features.vertex[keep], t=features.t[keep],
                               scale_index=features.scale_index[keep], response=features.response[keep],
                               strength=features.strength[keep], position=features.position[keep])


class KeypointsMixin(ViewerBase):
    """The :class:`mhw.ui.viewer.Viewer`'s keypoints: their balls and their title."""

    def _keypoints(self) -> Features:
        """:func:`mhw.detect_features`' keypoints of the mesh, found at the first call (saying so on
        screen first: the search holds the window)."""
        if self.features is None:
            self._status.input = vtk_text("finding the keypoints over every scale (once: a few seconds on a "
                                          "large mesh) …")
            self.plotter.render()  # say so before the search holds the window
            log.info("viewer: finding the keypoints")
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", AccuracyWarning)
                self.features = detect_features(self.spectrum, self.mesh, accuracy=self.accuracy)
            self._glyphs_of = {}
        return self.features

    def _show_features(self, visible: bool) -> None:
        """The keypoints found at the searched scale at or below t and coarser (every scale at the
        slider's left end, or when none is that coarse), in place: their balls are
        :func:`mhw.ui.balls.feature_glyphs`' of the keypoints shown (merged, capped and sized as
        ``mhw features --screenshot`` draws them), made once for each set the slider can show."""
        f = self._keypoints() if visible else None
        if f is not None and len(f):
            below = f.scales[f.scales <= self.t * (1 + 1e-9)]  # the searched scale at or below t
            keep = f.t >= (float(below.max()) if below.size else 0.0) * (1 - 1e-9)
            if self.t <= self.t_range[0] * 1.001 or not keep.any():
                keep = np.ones(len(f), bool)
            level = float(f.t[keep].min())
            self._shown_level = level
            if level not in self._glyphs_of:
                self._glyphs_of[level] = feature_glyphs(self.mesh, _subset(f, keep))
            shown = self._glyphs_of[level]
            if shown is None:  # no ball to draw (feature_glyphs of no keypoints)
                visible = False
            elif self._features_poly is None or self._features_actor is None:
                self._features_poly = shown.copy()
                self._features_actor = self.plotter.add_mesh(self._features_poly, color="limegreen",
                                                             name="features", pickable=False)
            else:
                self._features_poly.copy_from(shown)
            self._shown_features = int(keep.sum())
        if self._features_actor is not None:
            self._features_actor.SetVisibility(bool(visible))

    def _keypoints_title(self) -> str:
        f = self._keypoints()
        if not len(f):
            self._shown_features = 0
            return "no keypoints found"
        scales = ", ".join(f"{s:.3g}" for s in f.scales)
        where = ("every scale" if self._shown_features == len(f)
                 else f"scales t ≥ {self._shown_level:.3g} (slide left for the finer)")
        text = f"{self._shown_features} of {len(f)} keypoints: {where}; scales {scales}"
        named: int | None = getattr(self, "_named", None)
        if named is not None:
            near = int(np.argmin(np.linalg.norm(f.position - self.mesh.vertices[named], axis=1)))
            text += (f"\nnearest keypoint to vertex {self.vertex_number(named)}: vertex "
                     f"{self.vertex_number(int(f.vertex[near]))}, t = {f.t[near]:.3g}")
        return text
