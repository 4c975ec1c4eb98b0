"""Where the package's data folders (urdf/, sim/) are, in a source checkout and in a wheel.

In a checkout (and an editable install) they sit at the top of the repository, beside
``ivr_pin/``; a built wheel carries them inside the package as ``ivr_pin/_data/<name>``.
"""

from pathlib import Path

from ivr_pin.errors import InputError, IvrPinError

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


ROBOTS: dict[str, str] = {"coloured": "ivr_arm.urdf", "black": "ivr_arm_black.urdf"}
"""The bundled robots by name, and their URDFs in ``urdf/``: the coloured arm, and the
black-joint variant of the original coursework (the same kinematics; every joint sphere black,
yellow and blue radius 0.5, green and red 0.3)."""


def robot_urdf_path(robot: str) -> Path:
    """The bundled URDF of ``robot`` (a name in :data:`ROBOTS`).

    Raises:
        InputError: an unknown robot (the message lists them).
    """
    if robot not in ROBOTS:
        raise InputError(f"unknown robot {robot!r}; the robots are {', '.join(ROBOTS)}")
    return data_dir("urdf") / ROBOTS[robot]
