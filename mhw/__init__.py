"""mhw: Mexican hat wavelets on manifolds (Hou & Qin, 2012).

The spectral core: meshes, the Laplace–Beltrami operator, its eigenbasis and
the on-disk spectral cache. See README.md for a tour.
"""

from __future__ import annotations

import logging

from mhw import shapes
from mhw.cache import SpectralCache, default_cache_dir
from mhw.eigen import Eigenbasis, eigenbasis, solve_eigenproblem
from mhw.errors import (
    CacheError,
    CacheWarning,
    MeshError,
    MeshIOError,
    MeshWarning,
    MhwError,
    MhwWarning,
    OperatorError,
    SolverError,
)
from mhw.io import load_mesh, save_mesh
from mhw.mesh import Mesh, from_pyvista, to_pyvista
from mhw.operator import LaplaceBeltrami, laplace_beltrami
from mhw.repair import Diagnosis, clean_mesh, diagnose, to_input_vertices

__version__ = "0.1.0"

logging.getLogger("mhw").addHandler(logging.NullHandler())

__all__ = [
    "CacheError",
    "CacheWarning",
    "Diagnosis",
    "Eigenbasis",
    "LaplaceBeltrami",
    "Mesh",
    "MeshError",
    "MeshIOError",
    "MeshWarning",
    "MhwError",
    "MhwWarning",
    "OperatorError",
    "SolverError",
    "SpectralCache",
    "clean_mesh",
    "default_cache_dir",
    "diagnose",
    "eigenbasis",
    "from_pyvista",
    "laplace_beltrami",
    "load_mesh",
    "save_mesh",
    "shapes",
    "solve_eigenproblem",
    "to_input_vertices",
    "to_pyvista",
    "__version__",
]
