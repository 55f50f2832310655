"""What a person sees and types: figures, the interactive viewer, the command line.

Holds ``plot`` (pyvista figures of every result: scalar fields, wavelets, keypoints, DWT bands,
off-screen or in Jupyter), ``display`` (where they can be drawn: a desktop display that answers,
Jupyter, VTK's EGL window without a display), ``camera`` (which way is up, the default view of the shape's most
telling side and the default centre), ``saliency`` (the measure of that side: a centre–surround of
the curvature, depth-tested per view), ``balls`` (keypoints as balls that never hide the shape),
``viewer`` (``mhw.view``: the interactive viewer on the desktop and in Jupyter, a package of
``state``, ``fields``, ``scene``, ``keypoints``, ``refine``, ``controls`` and ``jupyter``) and ``cli``
(the ``mhw`` command, a package of ``options``, ``tasks``, ``commands`` and ``batch``; imported by the
entry point only).

May import everything below it: mhw.mesh, mhw.spectral, mhw.wavelets, mhw.apps (and, for the
command line alone, mhw.batch).
"""

from mhw.ui import plot, viewer
from mhw.ui.viewer import Viewer, view

__all__ = ["plot", "viewer", "Viewer", "view"]
