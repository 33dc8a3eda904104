"""Where the package's data files live, for installed and in-place (editable) use alike."""

from pathlib import Path

from rthm_mj.errors import RthmError

_HERE = Path(__file__).resolve().parent


def models_dir() -> Path:
    """The folder holding the MJCF files (installed as ``rthm_mj/models``, in the source tree ``models/``)."""
    for cand in (_HERE / "models", _HERE.parent / "models"):
        if cand.is_dir() and any(cand.glob("*.xml")):
            return cand
    raise RthmError(f"model folder not found: looked in {_HERE / 'models'} and {_HERE.parent / 'models'}")


def model_file(name: str) -> Path:
    """Path of one MJCF file by name; a clear error if it is missing."""
    path = models_dir() / name
    if not path.is_file():
        raise RthmError(f"model file not found: {path}")
    return path
