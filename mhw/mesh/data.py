"""Sample data: generated shapes shipped with mhw, and named real meshes, downloaded once.

- The generated shapes of :data:`SAMPLES` ship inside the package (``mhw/mesh/samples``, which
  in a checkout is the repository's ``data/``); they need no network.
- The real meshes of :data:`MESHES` are the unmodified OBJ files of the public collection
  "common 3D test models" (:data:`COLLECTION_URL`). :func:`load` reads one from
  :func:`data_dir` (``MHW_DATA_DIR``, else ``../shared/meshes`` beside a checkout) when it is
  there; otherwise it downloads it once with pooch into :func:`download_dir`, the user cache
  folder (platformdirs), checks its SHA-256 and reads it from there afterwards, offline too.
  ``MHW_DATA_URL`` replaces the collection's address (a mirror or a local server).

>>> import mhw
>>> mhw.mesh.data.load("circle").n_vertices
400
"""

from __future__ import annotations

import logging
import os
from collections.abc import Callable
from pathlib import Path

from mhw.errors import InputError, InputTypeError, MeshIOError, remedy
from mhw.mesh import shapes
from mhw.mesh.io import load_mesh, save_mesh
from mhw.mesh.mesh import Mesh

__all__ = ["SAMPLES", "MESHES", "COLLECTION_URL", "sample", "load", "data_dir", "download_dir", "available",
           "write_samples"]

#: The generated shapes: name -> (file name in the package's samples folder, generator).
SAMPLES: dict[str, tuple[str, Callable[[], Mesh]]] = {
    "box": ("box.obj", lambda: shapes.box(n=21)),            # Fig. 2
    "sphere": ("sphere.obj", lambda: shapes.icosphere(4)),   # unit sphere, 2562 vertices
    "torus": ("torus.obj", lambda: shapes.torus(2.0, 1.0, 96, 48)),
    "circle": ("circle400.vtp", lambda: shapes.circle(400)),  # Figs. 1 and 5
}

#: Where the real meshes come from: ``COLLECTION_URL + name + ".obj"`` (``MHW_DATA_URL`` overrides it).
COLLECTION_URL = "https://raw.githubusercontent.com/alecjacobson/common-3d-test-models/master/data/"

#: The real meshes :func:`load` can download: name -> SHA-256 of the collection's OBJ file.
MESHES: dict[str, str] = {
    "alligator": "108a1f4319e4a069b2bfbee3b5f278551501d75c473bb705c62e2bef872ad544",
    "beetle": "46ee9dcbec84b8d1b8f0d743ab1c91b1ed81378672fc0516e7afff5172d7c9b7",
    "cheburashka": "b2ac59bc1112f1b3e086ac0285d9be7fdefef278a32151a79e650414b2244f3f",
    "cow": "69afce548640bc2beb0c44894d1a24d5766cc9cd3fd74f3ec55b4e229104b23f",
    "fandisk": "ea5bab2fbf545b1915f0d9faf6cc61ff8c18e0d8174ad61f8e35de15d8f6e3f8",
    "homer": "b20b1391fd62964f65703d748514d86d747d1202d38e55e0f1addac7a5a10e8b",
    "nefertiti": "19e39748b145092878cc4faafd050505eb5991c5d3e497be2b4575673fa87968",
    "rocker-arm": "590257e6d01e689354821d807854306c3bfbb02d9cca73404d5a4924f105c287",
    "spot": "0738b5e8608fed74e5e8c7aa8dd0af97b4b74f9f6cbf7aac84cd7e40b2e44a75",
    "stanford-bunny": "1eb35d1e21ce99e5ce911353b6be278990713448dd9e8f5c9387f9de39b32205",
    "suzanne": "d8684326f9bd8cfc24d3d302c1042fa16f63d2e66e49ed56b413fa20bed271e6",
    "teapot": "1b5396fedd74b577e32cef41146582c2f2e1a050d5b4915193c0ac1ad4187ed4",
    "woody": "8f9c1657fd4ed2e5d5cc0f65ae35ff49d338cf09ae51f57c496353c0b2c53209",
}

# In a checkout ``samples`` is a link to the repository's data/; in a wheel, a folder of copies.
log = logging.getLogger("mhw")

_SHIPPED = Path(__file__).parent / "samples"
_CHECKOUT = Path(__file__).resolve().parents[2]


def data_dir() -> Path | None:
    """The folder of real meshes: ``MHW_DATA_DIR``, else ``../shared/meshes`` beside a checkout, else None."""
    env = os.environ.get("MHW_DATA_DIR")
    if env:
        return Path(env).expanduser()
    beside = _CHECKOUT.parent / "shared" / "meshes"
    is_checkout = (_CHECKOUT / "pyproject.toml").is_file()
    return beside if is_checkout and beside.is_dir() else None


def download_dir() -> Path:
    """Where downloaded meshes are kept: ``meshes`` in the user cache folder (platformdirs)."""
    import platformdirs

    return Path(platformdirs.user_cache_dir("mhw", appauthor=False)) / "meshes"


def sample(name: str) -> Mesh:
    """A generated sample shape: read from the shipped file, else generated (the same mesh)."""
    if name not in SAMPLES:
        raise InputError(f"no sample {name!r}; samples are {', '.join(SAMPLES)}")
    file, make = SAMPLES[name]
    path = _SHIPPED / file
    return load_mesh(path) if path.is_file() else make()


def available() -> list[str]:
    """The names :func:`load` knows: the samples, then the real meshes (:data:`MESHES` and :func:`data_dir`'s)."""
    folder = data_dir()
    found = {p.stem for p in folder.glob("*.obj")} if folder is not None and folder.is_dir() else set()
    return list(SAMPLES) + sorted(found | set(MESHES))


def load(name: str) -> Mesh:
    """A sample shape, or a real mesh by name (``"rocker-arm"`` or ``"rocker-arm.obj"``).

    A real mesh is read from :func:`data_dir` when it holds it, else downloaded once from the
    collection into :func:`download_dir` and checked against its SHA-256 (:data:`MESHES`).
    Raises InputError for a name that is neither, MeshIOError when the download fails.
    """
    if not isinstance(name, str):
        raise InputTypeError(f"the mesh's name must be a string such as 'spot', got {type(name).__name__}; "
                             f"for a file use {remedy('load_mesh')}")
    if name in SAMPLES:
        return sample(name)
    stem = name[:-4] if name.endswith(".obj") else name
    folder = data_dir()
    if folder is not None:
        for candidate in (folder / name, folder / f"{stem}.obj"):
            if candidate.is_file():
                return load_mesh(candidate)
    if stem in MESHES:
        return load_mesh(_download(stem, folder))
    where = f" (nor a file in {folder})" if folder is not None else ""
    raise InputError(f"no sample or mesh named {name!r}{where}; the names are {', '.join(available())} "
                     f"(for a file of your own, {remedy('load_mesh')})")


def _download(stem: str, searched: Path | None) -> Path:
    """The path of the collection's ``stem.obj`` in :func:`download_dir`, fetched and hash-checked by pooch."""
    import pooch

    mirror = os.environ.get("MHW_DATA_URL")
    url = f"{(mirror or COLLECTION_URL).rstrip('/')}/{stem}.obj"
    folder = download_dir()
    check = f"Check MHW_DATA_URL ({mirror})" if mirror else "The collection may have moved: set MHW_DATA_URL"
    instead = f"set MHW_DATA_DIR to a folder holding {stem}.obj" + (f" ({searched} has none)" if searched else "")
    logger = pooch.get_logger()
    level = logger.level
    logger.setLevel("WARNING")  # pooch announces every download on stderr; mhw logs it instead
    try:
        path = pooch.retrieve(url, known_hash=f"sha256:{MESHES[stem]}", fname=f"{stem}.obj", path=folder,
                              progressbar=False)
    except ValueError as e:  # pooch: the SHA-256 differs (it has deleted the file)
        raise MeshIOError(f"the file downloaded from {url} is not the expected {stem}.obj: {e} Nothing was kept "
                          f"in {folder}. {check}, or {instead}") from e
    except OSError as e:  # no network, server down, HTTP error, an unwritable cache (requests' are OSErrors)
        answered = getattr(e, "response", None) is not None  # the server answered, with an HTTP error
        todo = check if answered else "Connect to the internet and try again"
        raise MeshIOError(f"could not download the mesh {stem!r} from {url} into {folder} ({_reason(e)}). "
                          f"{todo}, or {instead}; the collection is {COLLECTION_URL}") from e
    finally:
        logger.setLevel(level)
    log.info("mesh %r: %s (downloaded once from %s)", stem, path, url)
    return Path(path)


def _reason(error: OSError) -> str:
    """The error's type and its innermost reason (requests wraps urllib3's in its retry error)."""
    cause = error.args[0] if error.args else None
    reason = getattr(cause, "reason", None)
    return f"{type(error).__name__}: {reason if reason is not None else error}"


def write_samples(folder: str | os.PathLike = _SHIPPED) -> list[Path]:
    """(Re)generate the sample files into ``folder`` (atomically); returns their paths."""
    out = []
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    for file, make in SAMPLES.values():
        out.append(save_mesh(folder / file, make(), overwrite=True))  # regenerated on purpose
    return out


if __name__ == "__main__":  # python -m mhw.mesh.data
    for p in write_samples():
        print(p)
