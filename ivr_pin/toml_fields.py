"""Reading typed values out of parsed TOML, with errors that say where and what.

Every file format of the package (scenarios with their cameras, camera-model files) is read
through these helpers, so that a mistake is reported the same way everywhere: the file, the key
path (for example ``sphere.x.terms[1].period``), the value given (shortened, with its TOML type
where its repr could mislead) and what was expected.
"""

import math
import numbers
import os
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

from ivr_pin.errors import IvrPinError, TrajectoryError

MAX_SHOWN = 120
"""Characters of a value shown in an error message."""


@dataclass(frozen=True)
class KeyPath:
    """Where a value sits in a file: its source and a key path like ``box.waypoints[2].t``."""

    source: str
    path: str = ""
    error: type[IvrPinError] = TrajectoryError
    """The exception a mistake raises (the file format's own)."""

    def key(self, name: object) -> "KeyPath":
        return KeyPath(self.source, f"{self.path}.{name}" if self.path else str(name), self.error)

    def index(self, i: int) -> "KeyPath":
        return KeyPath(self.source, f"{self.path}[{i}]", self.error)

    def fail(self, problem: str) -> IvrPinError:
        return self.error(f"{self.source}: {self.path or 'the top level'} {problem}")

    def expected(self, what: str, value: object) -> IvrPinError:
        return self.fail(f"must be {what}; got {describe(value)}")


def position(value: object, at: KeyPath) -> tuple[float, float, float]:
    coordinates = array(value, at, "an array of 3 numbers [x, y, z] (m)")
    if len(coordinates) != 3:
        raise at.expected("an array of 3 numbers [x, y, z] (m)", value)
    x, y, z = (number(c, at.index(i), "a finite number (m)") for i, c in coordinates)
    return (x, y, z)


def table(value: object, at: KeyPath, allowed: tuple[str, ...], what: str) -> Mapping[str, object]:
    if not isinstance(value, Mapping):
        raise at.expected(f"a table ({what})", value)
    for key, item in value.items():
        if key not in allowed:
            raise at.key(key).fail(
                f"is not a known key (= {describe(item)}); "
                f"{at.path or 'the top level'} allows {', '.join(allowed)}"
            )
    return value


def array(value: object, at: KeyPath, what: str) -> list[tuple[int, object]]:
    if not isinstance(value, list | tuple):
        raise at.expected(what, value)
    return list(enumerate(value))


def exactly_one(table: Mapping[str, object], at: KeyPath, keys: tuple[str, str], what: str) -> None:
    given = [key for key in keys if key in table]
    if len(given) != 1:
        raise at.fail(
            f"needs exactly one of {' or '.join(keys)} ({what}); got "
            f"{'both' if given else 'neither'} in {describe(table)}"
        )


def number(value: object, at: KeyPath, what: str) -> float:
    # bool is an int subclass, but `offset = true` is a mistake, not 1 m
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise at.expected(what, value)
    try:
        result = float(value)
    except OverflowError:
        raise at.expected(what, value) from None
    if not math.isfinite(result):
        raise at.expected(what, value)
    return result


def positive(value: object, at: KeyPath, what: str) -> float:
    checked = number(value, at, what)
    if not checked > 0.0:
        raise at.expected(what, value)
    return checked


def describe(value: object) -> str:
    """``value``'s repr, shortened, with its TOML type where the repr alone could mislead."""
    text = repr(dict(value)) if isinstance(value, Mapping) else repr(value)
    if len(text) > MAX_SHOWN:
        text = text[: MAX_SHOWN - 3] + "..."
    if isinstance(value, bool):
        return f"{text} (a boolean)"
    if isinstance(value, str):
        return f"{text} (a string)"
    if isinstance(value, Mapping):
        return f"{text} (a table)"
    if isinstance(value, list | tuple):
        return f"{text} (an array)"
    return text


def read_toml(
    path: str | os.PathLike[str], what: str, error: type[IvrPinError]
) -> dict[str, object]:
    """The parsed top-level table of the TOML file at ``path``, a ``what`` (``scenario file``,
    ``camera file``) for the messages.

    Raises:
        error: the file is missing, unreadable, not UTF-8 or not valid TOML (with the line and
            column); the message names the file.
    """
    file = Path(path)
    try:
        with file.open("rb") as stream:
            return tomllib.load(stream)
    except FileNotFoundError:
        raise error(f"{what} {str(file)!r} does not exist") from None
    except OSError as failure:
        raise error(f"cannot read {what} {str(file)!r}: {failure.strerror or failure}") from None
    except tomllib.TOMLDecodeError as failure:
        raise error(f"{file}: not valid TOML: {failure}") from None
    except UnicodeDecodeError as failure:
        raise error(f"{file}: not UTF-8 text ({failure})") from None
