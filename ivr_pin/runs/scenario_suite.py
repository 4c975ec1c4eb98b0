"""The scenario suite of ``ivr-pin compare --suite``: scenarios on which the variants differ.

On the original orbits the box never comes near the arm, so the null-space variants cannot be
told apart. The suite's scenarios (TOML files in ``sim/scenarios``, each one's comments say what
it is for and its numbers; tests/unit/test_scenario_suite.py checks each does what it says)
each stress one thing:

============================  ==========================================================  ====
scenario                      what it stresses                                            s
============================  ==========================================================  ====
``box-sweep``                 the box sweeps through the elbow's space; there is a way     12
                              around: the null-space variants must keep the arm clear
``joint-limits``              joint 4 folded against its limit, joint 1 driven to +π        18
``gimbal-lock``               |q2| → π/2, where joints 1 and 3 line up                     12
``out-of-reach``              the sphere leaves the reach (beyond the outstretched arm)     12
``occlusion-camera1``, ``2``  the box between a camera and the arm (another part of         12
                              issue 14; in the suite when the file is there)
============================  ==========================================================  ====

Each :class:`SuiteScenario` says how long it runs and whether the sphere stays within reach
(the goals apply only then: no controller can track a sphere it cannot reach) and whether the
box comes near the arm (the clearance goal applies only then: with the box far away the
clearance task is off and every variant keeps the same distance). ``None`` for either leaves it
to the run: measured on the true sphere and box (see :func:`~ivr_pin.runs.compare.suite_goals`).
"""

import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from ivr_pin.errors import InputError
from ivr_pin.resources import data_dir

DEFAULT_DURATION_S = 30.0
"""A scenario file that is not in the suite runs this long unless told otherwise, s (the
duration ``ivr-pin compare`` has always had)."""


@dataclass(frozen=True)
class SuiteScenario:
    """One scenario of a suite run.

    Attributes:
        name: a short name, unique in the suite (the file's stem): the output folder's name.
        path: the scenario's TOML file.
        duration_s: how long it runs, s (> 0).
        within_reach: whether the sphere stays within the arm's reach throughout, so that the
            goals apply; ``None``: judged from the run (the true sphere's distance from the
            reach, :mod:`ivr_pin.workspace`, under 1 mm on every scored frame).
        box_near: whether the box comes near enough the arm for the clearance goal; ``None``:
            judged from the run (``none``'s arm–box minimum under
            :data:`~ivr_pin.runs.compare.BOX_NEAR_M`).
        purpose: what it is for, in a few words.
        start_q: the arm's start pose, rad (``None``: upright, q = 0, as every run starts by
            default).
    """

    name: str
    path: Path
    duration_s: float
    within_reach: bool | None
    box_near: bool | None
    purpose: str
    start_q: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        if not self.name or not (self.duration_s > 0.0):
            raise InputError(
                f"a suite scenario needs a name and a duration > 0 s; got {self.name!r}, "
                f"{self.duration_s!r}"
            )

    def as_json(self) -> dict[str, object]:
        """The scenario as plain JSON data (the path as a string)."""
        return {
            "name": self.name,
            "path": str(self.path),
            "duration_s": self.duration_s,
            "within_reach": self.within_reach,
            "box_near": self.box_near,
            "purpose": self.purpose,
            "start_q": None if self.start_q is None else list(self.start_q),
        }


@dataclass(frozen=True)
class _Entry:
    """A suite scenario as listed: its file in sim/scenarios, and whether it must be there."""

    file: str
    duration_s: float
    within_reach: bool | None
    box_near: bool | None
    purpose: str
    optional: bool = False
    start_q: tuple[float, ...] | None = None


SUITE_DURATION_S = 12.0
"""Most suite scenarios' duration, s: 7 s scored after the 5 s approach (``SETTLE_S``), which
holds the box's sweep through the elbow (box-sweep, from 4 s on), the gimbal lock (about 6.5–8.5
s), the sphere out of reach (from 10.4 s) and part of the occlusions."""
JOINT_LIMITS_DURATION_S = 18.0
"""joint-limits runs longer: joint 1 reaches +π only when the sphere has gone almost once round
(from about 14 s)."""
BOX_SWEEP_START_Q = (-0.3, 0.25, 0.9, -0.9)
"""box-sweep's start pose, rad: the elbow on the -y side, where the box sweeps, 0.16 m from the
sphere's start. From the upright start (q = 0, singular) which way the elbow folds is decided
by noise, and half the time the arm tracking the sphere alone keeps clear of the box by luck."""

_SUITE: tuple[_Entry, ...] = (
    _Entry(
        "box-sweep.toml",
        SUITE_DURATION_S,
        within_reach=True,
        box_near=True,
        purpose="the box sweeps through the elbow's space, with a way around it",
        start_q=BOX_SWEEP_START_Q,
    ),
    _Entry(
        "joint-limits.toml",
        JOINT_LIMITS_DURATION_S,
        within_reach=True,
        box_near=False,
        purpose="joint 4 folded against its limit, joint 1 driven to +π",
    ),
    _Entry(
        "gimbal-lock.toml",
        SUITE_DURATION_S,
        within_reach=True,
        box_near=False,
        purpose="|q2| → π/2, joints 1 and 3 in line",
    ),
    _Entry(
        "out-of-reach.toml",
        SUITE_DURATION_S,
        within_reach=False,
        box_near=False,
        purpose="the sphere leaves the reach and returns",
    ),
    _Entry(
        "occlusion-camera1.toml",
        SUITE_DURATION_S,
        within_reach=True,
        box_near=False,
        purpose="the box between camera1 and the arm",
        optional=True,
    ),
    _Entry(
        "occlusion-camera2.toml",
        SUITE_DURATION_S,
        within_reach=True,
        box_near=False,
        purpose="the box between camera2 and the arm",
        optional=True,
    ),
)


def suite_scenarios(directory: str | os.PathLike[str] | None = None) -> tuple[SuiteScenario, ...]:
    """The suite: its scenarios whose files are there, in the suite's order.

    Args:
        directory: where the files are (default the package's ``sim/scenarios``).

    Raises:
        InputError: a scenario the suite needs (not an optional one) has no file there.
    """
    folder = _folder(directory)
    missing = [e.file for e in _SUITE if not e.optional and not (folder / e.file).is_file()]
    if missing:
        raise InputError(f"the suite's scenarios {missing} are missing from {folder}")
    return tuple(_scenario(e, folder / e.file) for e in _SUITE if (folder / e.file).is_file())


def scenarios_from_files(
    paths: Sequence[str | os.PathLike[str]], directory: str | os.PathLike[str] | None = None
) -> tuple[SuiteScenario, ...]:
    """Scenario files given by hand, as suite scenarios.

    A file that is one of the suite's (the same file as one in ``directory``) keeps its
    suite entry; any other runs :data:`DEFAULT_DURATION_S`, with reach and the box's nearness
    judged from the run.

    Args:
        paths: the files, at least one.
        directory: the suite's folder (default the package's ``sim/scenarios``).

    Raises:
        InputError: no file, a file that does not exist, or two files with the same stem
            (their outputs would share a folder; the same file twice is one of those).
    """
    if not paths:
        raise InputError("give at least one scenario file")
    folder = _folder(directory)
    known = {(folder / e.file).resolve(): e for e in _SUITE if (folder / e.file).is_file()}
    chosen: list[SuiteScenario] = []
    for given in paths:
        path = Path(given)
        if not path.is_file():
            available = ", ".join(sorted(p.name for p in folder.glob("*.toml")))
            raise InputError(
                f"no scenario file {str(path)!r}; the suite's are in {folder}: {available}"
            )
        entry = known.get(path.resolve())
        if entry is None:
            chosen.append(
                SuiteScenario(path.stem, path, DEFAULT_DURATION_S, None, None, "given by hand")
            )
        else:
            chosen.append(_scenario(entry, path))
    names = [s.name for s in chosen]
    repeated = sorted({n for n in names if names.count(n) > 1})
    if repeated:
        raise InputError(
            "scenario files must have distinct names (each gets a folder of that name); "
            f"{', '.join(repeated)} given more than once"
        )
    return tuple(chosen)


def _folder(directory: str | os.PathLike[str] | None) -> Path:
    return data_dir("sim") / "scenarios" if directory is None else Path(directory)


def _scenario(entry: _Entry, path: Path) -> SuiteScenario:
    return SuiteScenario(
        Path(entry.file).stem,
        path,
        entry.duration_s,
        entry.within_reach,
        entry.box_near,
        entry.purpose,
        entry.start_q,
    )
