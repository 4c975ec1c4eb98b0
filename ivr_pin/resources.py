"""Where the package's data folders (urdf/, sim/) are, in a source checkout and in a wheel.

In a checkout (and an editable install) they sit at the top of the repository, beside
``ivr_pin/``; a built wheel carries them inside the package as ``ivr_pin/_data/<name>``.
"""

from pathlib import Path

from ivr_pin.errors import IvrPinError

_PACKAGE_DIR = Path(__file__).resolve().parent


def data_dir(name: str) -> Path:
    """The folder ``name`` ("urdf" or "sim") of the installed package or the source checkout."""
    candidates = (_PACKAGE_DIR / "_data" / name, _PACKAGE_DIR.parent / name)
    for candidate in candidates:
        if candidate.is_dir():
            return candidate
    tried = ", ".join(str(c) for c in candidates)
    raise IvrPinError(f"ivr-pin's data folder {name!r} is missing (looked in {tried}); reinstall")


def arm_urdf_path() -> Path:
    """The bundled URDF of the arm, ``urdf/ivr_arm.urdf``."""
    return data_dir("urdf") / "ivr_arm.urdf"
