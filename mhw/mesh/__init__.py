"""Meshes: the :class:`Mesh` type, reading and writing files, repair, generated shapes, sample data.

Holds ``mesh`` (the Mesh of vertices and faces or edges), ``io`` (``load_mesh``, ``save_mesh``
through libigl, plyfile, pyvista and meshio), ``fields`` (per-vertex results named for the files
ParaView and MeshLab open), ``cells`` (polygons, strips and VTK's cell types as faces),
``convert`` (``as_mesh``: the pyvista, trimesh and meshio meshes and (V, F) pairs people hold),
``repair`` (``diagnose``, ``clean_mesh``: what makes a mesh unfit for an operator, and the map
back to the file's vertices), ``shapes`` (icosphere, torus, box, circle, ...) and ``data`` (the
samples and the shared meshes).

May import: numpy, scipy, libigl, mhw.errors, mhw._files and mhw._version; nothing else of mhw.
"""

from mhw.mesh import cells, convert, data, fields, io, repair, shapes
from mhw.mesh.convert import as_mesh
from mhw.mesh.fields import fields_to_pyvista
from mhw.mesh.io import load_mesh, save_mesh
from mhw.mesh.mesh import Mesh, from_pyvista, to_pyvista
from mhw.mesh.repair import Diagnosis, clean_mesh, diagnose, largest_component, to_input_vertices

__all__ = ["Mesh", "as_mesh", "from_pyvista", "to_pyvista", "fields_to_pyvista", "load_mesh", "save_mesh",
           "Diagnosis", "diagnose", "clean_mesh", "largest_component", "to_input_vertices", "data", "io", "repair",
           "shapes", "cells", "convert", "fields"]
