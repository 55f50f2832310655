"""Sample data: generated shapes shipped in ``data/``, and named real meshes from ``MHW_DATA_DIR``.

>>> import mhw
>>> mhw.mesh.data.load("circle").n_vertices
400
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path

from mhw.errors import InputError, MeshIOError
from mhw.mesh import shapes
from mhw.mesh.io import load_mesh, save_mesh
from mhw.mesh.mesh import Mesh

__all__ = ["SAMPLES", "sample", "load", "data_dir", "available", "write_samples"]

#: The generated shapes: name -> (file name in data/, generator).
SAMPLES: dict[str, tuple[str, Callable[[], Mesh]]] = {
    "box": ("box.obj", lambda: shapes.box(n=21)),            # Fig. 2
    "sphere": ("sphere.obj", lambda: shapes.icosphere(4)),   # unit sphere, 2562 vertices
    "torus": ("torus.obj", lambda: shapes.torus(2.0, 1.0, 96, 48)),
    "circle": ("circle400.vtp", lambda: shapes.circle(400)),  # Figs. 1 and 5
}

_SHIPPED = Path(__file__).resolve().parents[2] / "data"


def data_dir() -> Path | None:
    """The folder of real meshes: ``MHW_DATA_DIR``, else ``../shared/meshes`` beside a checkout."""
    env = os.environ.get("MHW_DATA_DIR")
    if env:
        return Path(env).expanduser()
    beside = _SHIPPED.parent.parent / "shared" / "meshes"
    return beside if beside.is_dir() else None


def sample(name: str) -> Mesh:
    """A generated sample shape: read from ``data/`` when shipped, else generated (same mesh)."""
    if name not in SAMPLES:
        raise InputError(f"no sample {name!r}; samples are {', '.join(SAMPLES)}")
    file, make = SAMPLES[name]
    path = _SHIPPED / file
    return load_mesh(path) if path.is_file() else make()


def available() -> list[str]:
    """Sample names and the real meshes found in :func:`data_dir`."""
    names = list(SAMPLES)
    folder = data_dir()
    if folder is not None and folder.is_dir():
        names += sorted(p.stem for p in folder.glob("*.obj"))
    return names


def load(name: str) -> Mesh:
    """A sample shape by name, or a real mesh (``"rocker-arm"`` or ``"rocker-arm.obj"``)."""
    if name in SAMPLES:
        return sample(name)
    folder = data_dir()
    if folder is None:
        raise MeshIOError(f"{name!r} is not a sample; set MHW_DATA_DIR to the folder of real meshes")
    for candidate in (folder / name, folder / f"{name}.obj"):
        if candidate.is_file():
            return load_mesh(candidate)
    raise MeshIOError(f"no mesh {name!r} in {folder}; available: {', '.join(available())}")


def write_samples(folder: str | os.PathLike = _SHIPPED) -> list[Path]:
    """(Re)generate the sample files into ``folder`` (atomically); returns their paths."""
    out = []
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    for file, make in SAMPLES.values():
        out.append(save_mesh(folder / file, make()))
    return out


if __name__ == "__main__":  # python -m mhw.mesh.data
    for p in write_samples():
        print(p)
