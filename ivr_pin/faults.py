r"""Faults injected into the camera frames of a closed-loop run, to show the loop survives them.

A :class:`FaultInjector` sits between the World's renderer and perception
(``run_tracking(fault=...)``) and spoils the frames of the cameras and times its
:class:`Fault`\ s name. The kinds:

``black``
    the camera delivers an all-black frame (a lens cap, a dead sensor);
``drop``
    it delivers no frame at all (``None``: a lost packet; perception counts it in
    ``Estimate.dropped``);
``delay``
    it delivers the frame it took ``frames`` frames ago (a stalled pipeline: the arm and targets
    in it are where they were), stamped with the time it was taken, as a camera stamps its
    frames (:attr:`Delivery.taken`);
``noise``
    zero-mean Gaussian noise of ``std`` grey levels on every pixel and channel, clipped to
    0–255 (seeded: the same seed gives the same noise);
``light``
    every pixel scaled by ``gain`` and clipped: 3 blows the colours out towards white, 0.15 all
    but darkens the scene;
``occluder``
    a grey rectangle over the part ``region = (u0, v0, u1, v1)`` of the image (fractions of its
    width and height): something in front of the lens.

Each fault is active for ``start ≤ t < stop`` (s) on one camera, or on every camera when
``camera`` is not given. The injector counts, for each kind, the frame pairs it touched.

Fault files are TOML, one ``[[fault]]`` table per fault, keys as :class:`Fault`'s fields::

    [[fault]]
    kind = "drop"
    camera = "camera1"
    start = 10.0
    stop = 11.0
"""

import math
import tomllib
from collections import deque
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np
import numpy.typing as npt

from ivr_pin.errors import InputError

Image = npt.NDArray[np.uint8]
KINDS: tuple[str, ...] = ("black", "drop", "delay", "noise", "light", "occluder")
"""Every kind of fault, in the order the module docstring describes them."""
OCCLUDER_GREY = 90
"""The occluder's grey level (0–255): no colour perception looks for."""


@dataclass(frozen=True)
class Fault:
    """One fault: what, on which camera, when, and how strong.

    Attributes:
        kind: one of :data:`KINDS`.
        start: s, when it begins.
        stop: s, when it ends (> start).
        camera: the camera's name; ``None``: every camera.
        frames: ``delay``: how many frames old the delivered frame is (≥ 1).
        std: ``noise``: standard deviation, grey levels (> 0).
        gain: ``light``: the factor on every pixel (> 0).
        region: ``occluder``: (u0, v0, u1, v1), fractions of the width and height, u0 < u1 and
            v0 < v1, within [0, 1].
    """

    kind: str
    start: float
    stop: float
    camera: str | None = None
    frames: int = 3
    std: float = 20.0
    gain: float = 3.0
    region: tuple[float, float, float, float] = (0.35, 0.3, 0.65, 0.6)

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise InputError(f"unknown fault kind {self.kind!r}; the kinds are {', '.join(KINDS)}")
        for name in ("start", "stop", "std", "gain"):
            value = getattr(self, name)
            if isinstance(value, bool) or not (
                isinstance(value, int | float) and math.isfinite(value)
            ):
                raise InputError(f"fault {name} must be a finite number; got {value!r}")
        if not self.stop > self.start:
            raise InputError(f"a fault must stop after it starts; got [{self.start}, {self.stop})")
        if self.camera is not None and not isinstance(self.camera, str):
            raise InputError(f"fault camera must be a camera's name; got {self.camera!r}")
        if isinstance(self.frames, bool) or not isinstance(self.frames, int) or self.frames < 1:
            raise InputError(f"a delay must be a whole number of frames >= 1; got {self.frames!r}")
        if not self.std > 0 or not self.gain > 0:
            raise InputError(f"noise std and light gain must be > 0; got {self.std}, {self.gain}")
        region = self.region
        if (
            not isinstance(region, tuple | list)
            or len(region) != 4
            or not all(isinstance(x, int | float) and 0.0 <= x <= 1.0 for x in region)
            or not (region[0] < region[2] and region[1] < region[3])
        ):
            raise InputError(
                f"an occluder's region must be (u0, v0, u1, v1) within [0, 1] with u0 < u1 and "
                f"v0 < v1; got {region!r}"
            )

    def active(self, t: float) -> bool:
        """Whether the fault spoils the frames taken at ``t`` (s)."""
        return self.start <= t < self.stop


@dataclass(frozen=True)
class Delivery:
    """A frame pair as the cameras deliver it.

    Attributes:
        images: each camera's image (``None``: dropped), by camera.
        taken: when each delivered image was taken, s, by camera (a delayed frame's own time;
            none for a dropped one).
    """

    images: Mapping[str, Image | None]
    taken: Mapping[str, float]


class FaultInjector:
    """Applies faults to each frame pair and counts the frame pairs each kind touched.

    Args:
        faults: the faults, in any order (several may overlap: they apply in the given order).
        seed: the noise's seed.
    """

    def __init__(self, faults: Sequence[Fault], seed: int = 0) -> None:
        self.faults = tuple(faults)
        self.frames_by_kind: dict[str, int] = {kind: 0 for kind in KINDS}
        """Frame pairs each kind of fault touched, so far."""
        self._rng = np.random.default_rng(seed)
        depth = max((f.frames for f in self.faults if f.kind == "delay"), default=0)
        self._history: dict[str, deque[tuple[float, Image]]] = {}
        self._depth = depth + 1

    def active(self, t: float) -> tuple[str, ...]:
        """The kinds of the faults active at ``t`` (s), each once."""
        return tuple(dict.fromkeys(f.kind for f in self.faults if f.active(t)))

    def __call__(self, t: float, images: Mapping[str, Image | None]) -> Delivery:
        """The frames taken at ``t`` (s) as the faulty cameras deliver them, with the time each
        delivered image was taken.

        Raises:
            InputError: a fault names a camera that is not among ``images``.
        """
        for fault in self.faults:
            if fault.camera is not None and fault.camera not in images:
                raise InputError(
                    f"a {fault.kind} fault names camera {fault.camera!r}; the cameras are "
                    f"{list(images)}"
                )
        for name, image in images.items():
            if image is not None:
                history = self._history.setdefault(name, deque(maxlen=self._depth))
                history.append((t, image))
        delivered = dict(images)
        taken = {name: t for name, image in images.items() if image is not None}
        for kind in self.active(t):
            self.frames_by_kind[kind] += 1
        for fault in self.faults:
            if not fault.active(t):
                continue
            for name in images if fault.camera is None else (fault.camera,):
                if fault.kind == "delay" and delivered[name] is not None:
                    history = self._history[name]
                    taken[name], delivered[name] = history[max(0, len(history) - 1 - fault.frames)]
                    continue
                delivered[name] = self._spoil(fault, delivered[name])
                if delivered[name] is None:
                    taken.pop(name, None)
        return Delivery(delivered, taken)

    def _spoil(self, fault: Fault, image: Image | None) -> Image | None:
        if fault.kind == "drop" or image is None:
            return None
        if fault.kind == "black":
            return np.zeros_like(image)
        if fault.kind == "noise":
            noise = self._rng.normal(0.0, fault.std, size=image.shape)
            noisy: Image = np.clip(image + noise, 0, 255).astype(np.uint8)
            return noisy
        if fault.kind == "light":
            lit: Image = np.clip(image * fault.gain, 0, 255).astype(np.uint8)
            return lit
        height, width = image.shape[:2]
        u0, v0, u1, v1 = fault.region
        spoilt = image.copy()
        spoilt[round(v0 * height) : round(v1 * height), round(u0 * width) : round(u1 * width)] = (
            OCCLUDER_GREY
        )
        return spoilt


def standard_faults() -> tuple[Fault, ...]:
    """One fault of each kind, 1–2 s each, spread over 7–29 s of a 30 s run (after the 5 s
    settle), on alternate cameras and never two at once."""
    return (
        Fault("black", 7.0, 8.0, camera="camera1"),
        Fault("drop", 10.0, 11.0, camera="camera2"),
        Fault("delay", 13.0, 15.0, camera="camera1", frames=3),
        Fault("noise", 17.0, 19.0, std=20.0),
        Fault("light", 21.0, 22.0, camera="camera2", gain=3.0),
        Fault("light", 23.0, 24.0, gain=0.15),
        Fault("occluder", 26.0, 28.0, camera="camera1"),
    )


def load_faults(path: str | Path) -> tuple[Fault, ...]:
    """The faults of a TOML file (one ``[[fault]]`` table each; see the module docstring).

    Raises:
        InputError: the file is missing or not TOML, has no ``[[fault]]`` tables, or a table
            has an unknown key or a bad value (the message names the file and the table).
    """
    file = Path(path)
    try:
        document = tomllib.loads(file.read_text())
    except FileNotFoundError:
        raise InputError(f"no fault file {file}") from None
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as error:
        raise InputError(f"cannot read fault file {file}: {error}") from None
    tables = document.get("fault")
    if not isinstance(tables, list) or not tables or set(document) != {"fault"}:
        raise InputError(
            f"{file}: expected one or more [[fault]] tables and nothing else; got {list(document)}"
        )
    known = {field.name for field in fields(Fault)}
    faults = []
    for index, table in enumerate(tables, start=1):
        if not isinstance(table, dict):
            raise InputError(f"{file}: fault {index} must be a [[fault]] table; got {table!r}")
        unknown = set(table) - known
        if unknown:
            raise InputError(
                f"{file}: fault {index} has unknown key(s) {sorted(unknown)}; the keys are "
                f"{sorted(known)}"
            )
        if "region" in table and isinstance(table["region"], list):
            table = {**table, "region": tuple(table["region"])}
        try:
            faults.append(Fault(**table))
        except TypeError as error:  # a missing kind, start or stop
            raise InputError(f"{file}: fault {index}: {error}") from None
        except InputError as error:
            raise InputError(f"{file}: fault {index}: {error}") from None
    return tuple(faults)
