"""Scenarios and scenario files: the original world's, the TOML format, and every way a file
can be wrong (each a TrajectoryError naming the file, the key path and the value)."""

import math
import textwrap
import tomllib
from pathlib import Path

import numpy as np
import pytest

import ivr_pin.scenario as scenario_module
from ivr_pin import TrajectoryError
from ivr_pin.joint_vectors import FloatArray
from ivr_pin.resources import data_dir
from ivr_pin.scenario import Scenario, load_scenario, parse_scenario
from ivr_pin.trajectories import (
    AxisMotion,
    Sinusoid,
    WaypointTrajectory,
    original_box,
    original_sphere,
)

ORIGINAL_TOML = Path(__file__).resolve().parents[2] / "sim" / "scenarios" / "original.toml"


def random_times(rng: np.random.Generator, n: int = 300) -> FloatArray:
    times = rng.uniform(-200.0, 200.0, size=n)
    # the quarter periods, where a sin/cos swap or a sign slip shows most
    times[:6] = [0.0, 7.5, 15.0, 22.5, 30.0, -7.5]
    return times


def test_original_scenario_holds_the_original_sphere_and_box() -> None:
    scenario = Scenario.original()
    assert scenario.sphere == original_sphere()
    assert scenario.box == original_box()


def test_the_original_file_is_the_original_scenario(rng: np.random.Generator) -> None:
    loaded = load_scenario(ORIGINAL_TOML)
    original = Scenario.original()
    assert loaded == original
    for t in random_times(rng, 500):
        np.testing.assert_allclose(loaded.sphere(t), original.sphere(t), rtol=0, atol=1e-12)
        np.testing.assert_allclose(loaded.box(t), original.box(t), rtol=0, atol=1e-12)


def test_the_original_file_ships_with_the_data() -> None:
    assert data_dir("sim") / "scenarios" / "original.toml" == ORIGINAL_TOML
    assert load_scenario(str(ORIGINAL_TOML)) == Scenario.original()


def test_the_docstring_example_is_a_valid_scenario() -> None:
    doc = scenario_module.__doc__
    assert doc is not None
    example = doc.split("For example::\n", 1)[1].split("\n\n*Cameras*", 1)[0]
    scenario = parse_scenario(tomllib.loads(textwrap.dedent(example)))
    # z = 6 + 0.5 sin(2π · 0.1 · 15 + π/2) = 6 + 0.5 sin(3.5π)
    np.testing.assert_allclose(scenario.sphere(15.0), [0.0, 3.0, 5.5], atol=1e-12)
    np.testing.assert_allclose(scenario.box(2.0), [1.5, 1.5, 6.0], atol=1e-15)
    np.testing.assert_allclose(scenario.box(2.0 + 12 * 7), [1.5, 1.5, 6.0], atol=1e-12)


@pytest.mark.parametrize("kept", ["sphere", "box"])
def test_a_missing_target_keeps_its_original_motion(kept: str, tmp_path: Path) -> None:
    given = "box" if kept == "sphere" else "sphere"
    file = tmp_path / "one.toml"
    file.write_text(f"[{given}]\nwaypoints = [{{ t = 0, position = [1, 2, 3] }}]\n")
    scenario = load_scenario(file)
    assert getattr(scenario, kept) == getattr(Scenario.original(), kept)
    np.testing.assert_array_equal(getattr(scenario, given)(5.0), [1.0, 2.0, 3.0])


def test_an_empty_file_is_the_original_scenario(tmp_path: Path) -> None:
    file = tmp_path / "empty.toml"
    file.write_text("# nothing moves differently\n")
    assert load_scenario(file) == Scenario.original()
    assert parse_scenario({}) == Scenario.original()


def test_period_frequency_phase_and_cos_mean_what_they_say(rng: np.random.Generator) -> None:
    scenario = parse_scenario(
        tomllib.loads(
            """
            [sphere.x]
            offset = -1
            terms = [{ sin = 2, period = 4 }, { cos = 0.5, frequency = 2, phase = 0.3 }]
            [sphere.y]
            terms = [{ sin = 1, frequency = 0.25, phase = 1 }]
            [sphere.z]
            offset = 3
            """
        )
    )
    for t in random_times(rng, 100):
        expected = [
            -1 + 2 * math.sin(2 * math.pi * t / 4) + 0.5 * math.cos(2 * math.pi * 2 * t + 0.3),
            math.sin(2 * math.pi * 0.25 * t + 1),
            3.0,
        ]
        np.testing.assert_allclose(scenario.sphere(t), expected, atol=1e-12)


TIMES = (1.0, 3.0, 4.0, 8.0)


POINTS = ((0.0, 0.0, 5.0), (2.0, 0.0, 5.0), (2.0, 1.0, 6.0), (-1.0, 3.0, 4.0))


def test_waypoints_from_the_file_form(tmp_path: Path) -> None:
    file = tmp_path / "path.toml"
    file.write_text(
        "[box]\nloop = true\nwaypoints = [\n"
        + "".join(
            f"  {{ t = {t}, position = [{x}, {y}, {z}] }},\n"
            for t, (x, y, z) in zip(TIMES, POINTS, strict=True)
        )
        + "]\n"
    )
    assert load_scenario(file).box == WaypointTrajectory(TIMES, POINTS, loop=True)


@pytest.mark.parametrize(
    ("times", "positions", "match"),
    [
        ((), (), "at least one waypoint"),
        ((0.0, 1.0), ((0, 0, 0),), "one position per time"),
        ((0.0,), ((0, 0),), r"\(x, y, z\) triples"),
        ((0.0, 1.0), ((0, 0, 0), (1, 1)), "equal-length"),
        ((0.0, 0.0), ((0, 0, 0), (1, 1, 1)), r"increase strictly; got times\[0\] = 0.0"),
        ((1.0, 0.0), ((0, 0, 0), (1, 1, 1)), r"times\[1\] = 0.0"),
        ((0.0, math.nan), ((0, 0, 0), (1, 1, 1)), "WaypointTrajectory.times must be finite"),
        ((0.0,), ((0, math.inf, 0),), "WaypointTrajectory.positions must be finite"),
        ((True,), ((0, 0, 0),), "WaypointTrajectory.times must be finite numbers"),
        ((0.0,), (("1", 0, 0),), "WaypointTrajectory.positions must be finite numbers"),
    ],
)
def test_bad_waypoints_are_refused(times: object, positions: object, match: str) -> None:
    with pytest.raises(TrajectoryError, match=match):
        WaypointTrajectory(times, positions)  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("make", "match"),
    [
        (lambda: Sinusoid(math.nan, 1.0), "Sinusoid.amplitude must be a finite number; got nan"),
        (lambda: Sinusoid(1.0, math.inf), "Sinusoid.angular_frequency"),
        (lambda: Sinusoid(1.0, 1.0, "0"), "Sinusoid.phase"),  # type: ignore[arg-type]
        (
            lambda: Sinusoid(1.0, 1.0, kind="tan"),  # type: ignore[arg-type]
            "Sinusoid.kind must be 'sin' or 'cos'",
        ),
        (lambda: AxisMotion(True), "AxisMotion.offset"),
        (
            lambda: AxisMotion(0.0, (1.0,)),  # type: ignore[arg-type]
            r"AxisMotion.terms\[0\] must be a Sinusoid",
        ),
    ],
)
def test_bad_terms_are_refused(make: object, match: str) -> None:
    assert callable(make)
    with pytest.raises(TrajectoryError, match=match):
        make()


def sphere_x(body: str) -> str:
    """A scenario whose sphere has ``body`` as its x axis (y and z at rest)."""
    return f"[sphere.x]\n{body}\n[sphere.y]\n[sphere.z]\n"


def box_waypoints(entries: str, extra: str = "") -> str:
    return f"[box]\n{extra}\nwaypoints = [{entries}]\n"


TERM = "{ sin = 1.0, period = 30.0 }"


POINT = "{ t = 0.0, position = [1.0, 2.0, 3.0] }"


MALFORMED = {
    "unknown top-level key": ("[spheres.x]\noffset = 1\n", "spheres", "sphere, box"),
    "unknown top-level value": ('title = "demo"\n', "title", "'demo'"),
    "target not a table": ("sphere = 3\n", "sphere must be a table", "got 3"),
    "unknown target key": ("[sphere]\nwaypoint = []\n", "sphere.waypoint", "waypoints, loop"),
    "empty target": ("[box]\n", "box.x is missing", "{}"),
    "missing axis": ("[sphere.x]\n[sphere.z]\n", "sphere.y is missing", "x, y, z"),
    "mixed forms": (
        f"[sphere]\nwaypoints = [{POINT}]\n[sphere.x]\n[sphere.y]\n[sphere.z]\n",
        "sphere mixes",
        "x, y, z",
    ),
    "loop with axes": (sphere_x("") + "[sphere]\nloop = true\n", "sphere mixes", "loop"),
    "axis not a table": ("[sphere]\nx = 1.0\ny = {}\nz = {}\n", "sphere.x must be", "1.0"),
    "unknown axis key": (sphere_x("ofset = 1.0"), "sphere.x.ofset", "offset, terms"),
    "unknown key before a missing axis": ("[sphere.x]\nofset = 1\n", "sphere.x.ofset", "= 1"),
    "offset is a bool": (sphere_x("offset = true"), "sphere.x.offset", "True (a boolean)"),
    "offset is a string": (sphere_x('offset = "0.5"'), "sphere.x.offset", "'0.5' (a string)"),
    "offset is nan": (sphere_x("offset = nan"), "sphere.x.offset", "nan"),
    "offset is inf": (sphere_x("offset = -inf"), "sphere.x.offset", "-inf"),
    "offset is an array": (sphere_x("offset = [1.0]"), "sphere.x.offset", "[1.0]"),
    "terms not an array": (sphere_x("terms = 1.0"), "sphere.x.terms", "1.0"),
    "term not a table": (sphere_x(f"terms = [{TERM}, 2.0]"), "sphere.x.terms[1]", "2.0"),
    "unknown term key": (
        sphere_x("terms = [{ sin = 1, period = 2, phse = 0 }]"),
        "sphere.x.terms[0].phse",
        "sin, cos, period, frequency, phase",
    ),
    "sin and cos": (
        sphere_x("terms = [{ sin = 1, cos = 1, period = 2 }]"),
        "sphere.x.terms[0] needs exactly one of sin or cos",
        "both",
    ),
    "no amplitude": (
        sphere_x("terms = [{ period = 2 }]"),
        "sphere.x.terms[0] needs exactly one of sin or cos",
        "neither",
    ),
    "period and frequency": (
        sphere_x("terms = [{ sin = 1, period = 2, frequency = 0.5 }]"),
        "sphere.x.terms[0] needs exactly one of period or frequency",
        "both",
    ),
    "no period": (
        sphere_x("terms = [{ cos = 1 }]"),
        "sphere.x.terms[0] needs exactly one of period or frequency",
        "neither",
    ),
    "zero period": (
        sphere_x(f"terms = [{TERM}, {{ sin = 1, period = 0 }}]"),
        "terms[1].period",
        "0",
    ),
    "negative period": (
        sphere_x(f"terms = [{TERM}, {{ sin = 1, period = -3.0 }}]"),
        "sphere.x.terms[1].period must be a finite number > 0",
        "-3.0",
    ),
    "infinite period": (sphere_x("terms = [{ sin = 1, period = inf }]"), "period", "inf"),
    "tiny period": (sphere_x("terms = [{ sin = 1, period = 1e-320 }]"), "period", "1e-320"),
    "period is a string": (sphere_x('terms = [{ sin = 1, period = "30" }]'), "period", "'30'"),
    "zero frequency": (
        sphere_x("terms = [{ sin = 1, frequency = 0 }]"),
        "sphere.x.terms[0].frequency must be a finite number > 0 (Hz)",
        "0",
    ),
    "negative frequency": (sphere_x("terms = [{ sin = 1, frequency = -1 }]"), "frequency", "-1"),
    "huge frequency": (sphere_x("terms = [{ sin = 1, frequency = 1e308 }]"), "frequency", "1e+308"),
    "amplitude is a string": (
        sphere_x('terms = [{ sin = "1", period = 2 }]'),
        "sphere.x.terms[0].sin",
        "'1'",
    ),
    "amplitude is nan": (sphere_x("terms = [{ cos = nan, period = 2 }]"), "terms[0].cos", "nan"),
    "phase is a bool": (
        sphere_x("terms = [{ sin = 1, period = 2, phase = false }]"),
        "sphere.x.terms[0].phase",
        "False",
    ),
    "waypoints not an array": ("[box]\nwaypoints = 3\n", "box.waypoints", "3"),
    "no waypoints": (box_waypoints(""), "box.waypoints must be at least one", "[]"),
    "loop without waypoints": ("[box]\nloop = true\n", "box.waypoints is missing", "'loop'"),
    "loop is an int": (box_waypoints(POINT, "loop = 1"), "box.loop", "1"),
    "loop is a string": (box_waypoints(POINT, 'loop = "yes"'), "box.loop", "'yes'"),
    "waypoint not a table": (box_waypoints(f"{POINT}, 2"), "box.waypoints[1]", "2"),
    "waypoint without t": (
        box_waypoints("{ position = [1, 2, 3] }"),
        "box.waypoints[0].t is missing",
        "position",
    ),
    "waypoint without position": (
        box_waypoints("{ t = 1 }"),
        "box.waypoints[0].position is missing",
        "'t': 1",
    ),
    "unknown waypoint key": (
        box_waypoints("{ t = 1, position = [1, 2, 3], speed = 2 }"),
        "box.waypoints[0].speed",
        "t, position",
    ),
    "t is a string": (box_waypoints('{ t = "0", position = [1, 2, 3] }'), "[0].t", "'0'"),
    "t is nan": (box_waypoints("{ t = nan, position = [1, 2, 3] }"), "box.waypoints[0].t", "nan"),
    "t repeats": (
        box_waypoints(
            f"{POINT}, {{ t = 1.0, position = [0, 0, 0] }}, {{ t = 1.0, position = [1, 1, 1] }}"
        ),
        "box.waypoints[2].t must be greater than the previous waypoint's t = 1.0",
        "1.0",
    ),
    "t decreases": (
        box_waypoints(f"{POINT}, {{ t = -1.0, position = [0, 0, 0] }}"),
        "box.waypoints[1].t",
        "-1.0",
    ),
    "position of 2 numbers": (
        box_waypoints("{ t = 0, position = [1, 2] }"),
        "box.waypoints[0].position must be an array of 3 numbers",
        "[1, 2]",
    ),
    "position of 4 numbers": (
        box_waypoints("{ t = 0, position = [1, 2, 3, 4] }"),
        "box.waypoints[0].position",
        "[1, 2, 3, 4]",
    ),
    "position is a string": (
        box_waypoints('{ t = 0, position = "1, 2, 3" }'),
        "box.waypoints[0].position",
        "'1, 2, 3'",
    ),
    "position is a table": (
        box_waypoints("{ t = 0, position = { x = 1, y = 2, z = 3 } }"),
        "box.waypoints[0].position",
        "{'x': 1",
    ),
    "coordinate is a string": (
        box_waypoints('{ t = 0, position = [1, "2", 3] }'),
        "box.waypoints[0].position[1]",
        "'2'",
    ),
    "coordinate is a bool": (
        box_waypoints("{ t = 0, position = [1, 2, true] }"),
        "box.waypoints[0].position[2]",
        "True",
    ),
    "coordinate is inf": (
        box_waypoints("{ t = 0, position = [inf, 2, 3] }"),
        "box.waypoints[0].position[0]",
        "inf",
    ),
}


@pytest.mark.parametrize(("text", "path", "value"), MALFORMED.values(), ids=MALFORMED.keys())
def test_a_malformed_scenario_names_the_file_key_and_value(
    text: str, path: str, value: str, tmp_path: Path
) -> None:
    file = tmp_path / "bad_scenario.toml"
    file.write_text(text)
    with pytest.raises(TrajectoryError) as raised:
        load_scenario(file)
    message = str(raised.value)
    assert message.startswith(f"{file}: "), message
    assert path in message, message
    assert value in message, message
    # parse_scenario gives the same message, with its own source name
    with pytest.raises(TrajectoryError) as parsed:
        parse_scenario(tomllib.loads(text), source="memory")
    assert str(parsed.value) == message.replace(str(file), "memory", 1)


def test_the_top_level_must_be_a_table() -> None:
    with pytest.raises(TrajectoryError, match=r"^<scenario>: the top level must be a table"):
        parse_scenario([1, 2])  # type: ignore[arg-type]


def places(node: object, trail: tuple[str | int, ...] = ()) -> list[tuple[str | int, ...]]:
    """The key path of every table, array and value below ``node``."""
    found = [trail] if trail else []
    if isinstance(node, dict):
        for key, child in node.items():
            found += places(child, (*trail, key))
    elif isinstance(node, list):
        for index, child in enumerate(node):
            found += places(child, (*trail, index))
    return found


def replaced(node: object, trail: tuple[str | int, ...], value: object) -> object:
    """A copy of ``node`` with the item at ``trail`` replaced by ``value``."""
    if not trail:
        return value
    head, rest = trail[0], trail[1:]
    if isinstance(node, dict):
        return {**node, head: replaced(node[head], rest, value)}
    assert isinstance(node, list) and isinstance(head, int)
    return [replaced(item, rest, value) if i == head else item for i, item in enumerate(node)]


def test_any_bad_value_anywhere_gives_a_trajectory_error_and_nothing_else() -> None:
    # Every table, array and value of a valid scenario (both forms), replaced by every kind of
    # wrong value: the parser may accept the result or refuse it, but only with TrajectoryError.
    text = ORIGINAL_TOML.read_text().split("[box.x]")[0]
    text += f"[box]\nloop = false\nwaypoints = [{POINT}, {{ t = 2, position = [0, 0, 0] }}]\n"
    base = tomllib.loads(text)
    bad_values: list[object] = [None, "x", [], {}, [[]], True, math.nan, -1.0, 0, [1.0] * 4]
    trails = places(base)
    assert len(trails) > 30
    refused = 0
    for trail in trails:
        for value in bad_values:
            try:
                parse_scenario(replaced(base, trail, value))  # type: ignore[arg-type]
            except TrajectoryError:
                refused += 1
    assert refused > len(trails) * len(bad_values) // 2


def test_a_missing_file_is_named(tmp_path: Path) -> None:
    missing = tmp_path / "nowhere.toml"
    with pytest.raises(TrajectoryError, match=r"nowhere\.toml' does not exist"):
        load_scenario(missing)


def test_a_directory_is_not_a_scenario(tmp_path: Path) -> None:
    with pytest.raises(TrajectoryError, match="cannot read scenario file"):
        load_scenario(tmp_path)


def test_invalid_toml_reports_the_line_and_column(tmp_path: Path) -> None:
    file = tmp_path / "broken.toml"
    file.write_text("[sphere.x]\noffset = 1.0\nterms = [{ sin = 1.0, period = }]\n")
    with pytest.raises(TrajectoryError, match=r"broken\.toml: not valid TOML: .*line 3, column"):
        load_scenario(file)


def test_a_file_that_is_not_utf8_is_named(tmp_path: Path) -> None:
    file = tmp_path / "latin1.toml"
    file.write_bytes(b"# caf\xe9\n[sphere.x]\n")
    with pytest.raises(TrajectoryError, match=r"latin1\.toml: not"):
        load_scenario(file)
