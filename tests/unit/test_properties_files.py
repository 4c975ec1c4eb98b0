"""Property and fuzz tests (hypothesis) of the files ivr-pin reads: scenario (trajectory) files,
fault files and URDFs. Random text, random bytes, TOML of random shape and values, truncated
and mutated URDFs: a valid result, or the package's error naming the file; nothing else."""

import json
import math
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from ivr_pin import ArmModel, InputError, TrajectoryError, UrdfError, arm_urdf_path
from ivr_pin.faults import KINDS, Fault, load_faults
from ivr_pin.scenario import Scenario, load_scenario

URDF_TEXT = arm_urdf_path().read_text()


@pytest.fixture(scope="module")
def folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("files")


# -- a small TOML writer for random documents ----------------------------------------------

TomlValue = object


def toml_value(value: TomlValue) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, list):
        return "[" + ", ".join(toml_value(item) for item in value) + "]"
    assert isinstance(value, dict)
    return "{" + ", ".join(f"{json.dumps(k)} = {toml_value(v)}" for k, v in value.items()) + "}"


def toml_document(tables: dict[str, TomlValue]) -> str:
    return "".join(f"{json.dumps(key)} = {toml_value(value)}\n" for key, value in tables.items())


scalars = st.one_of(
    st.integers(-(2**63), 2**63 - 1),
    st.floats(),
    st.booleans(),
    st.text(max_size=6),
)
toml_values = st.recursive(
    scalars,
    lambda children: st.one_of(
        st.lists(children, max_size=4),
        st.dictionaries(st.text(max_size=6), children, max_size=4),
    ),
    max_leaves=12,
)
SCENARIO_KEYS = ["sphere", "box", "x", "y", "z", "terms", "waypoints", "loop", "t", "position"]
SCENARIO_KEYS += ["amplitude", "period", "frequency", "phase", "kind", "offset", "centre"]
scenario_like = st.recursive(
    scalars,
    lambda children: st.one_of(
        st.lists(children, max_size=3),
        st.dictionaries(st.sampled_from(SCENARIO_KEYS), children, max_size=4),
    ),
    max_leaves=16,
)


def write(folder: Path, name: str, content: str | bytes) -> Path:
    path = folder / name
    if isinstance(content, bytes):
        path.write_bytes(content)
    else:
        path.write_text(content, encoding="utf-8")
    return path


# -- scenario files ------------------------------------------------------------------------


def load_scenario_or_named_error(path: Path) -> Scenario | None:
    try:
        scenario = load_scenario(path)
    except TrajectoryError as error:
        assert path.name in str(error), str(error)
        return None
    # a loaded scenario gives finite positions
    for trajectory in (scenario.sphere, scenario.box):
        for t in (0.0, 1.5, 100.0):
            position = trajectory(t)
            assert position.shape == (3,) and all(math.isfinite(x) for x in position)
    return scenario


@settings(max_examples=150, deadline=None)
@given(text=st.text(max_size=200))
@example(text="[sphere\n")
@example(text="sphere = 1\n")
def test_random_text_is_a_scenario_or_a_named_trajectory_error(folder: Path, text: str) -> None:
    load_scenario_or_named_error(write(folder, "random_text.toml", text))


@settings(max_examples=100, deadline=None)
@given(data=st.binary(max_size=200))
@example(data=b"\xff\xfe[sphere]")
def test_random_bytes_are_a_scenario_or_a_named_trajectory_error(folder: Path, data: bytes) -> None:
    load_scenario_or_named_error(write(folder, "random_bytes.toml", data))


@settings(max_examples=300, deadline=None)
@given(
    document=st.dictionaries(
        st.one_of(st.sampled_from(["sphere", "box"]), st.text(max_size=5)),
        st.one_of(scenario_like, toml_values),
        max_size=3,
    )
)
@example(document={"sphere": {"x": {"terms": [{"amplitude": 1.0, "period": 1e-320}]}}})
@example(document={"box": {"waypoints": [{"t": 0, "position": [1e308, -1e308, 0]}]}})
def test_scenario_tables_of_any_shape_are_valid_or_a_named_trajectory_error(
    folder: Path, document: dict[str, TomlValue]
) -> None:
    load_scenario_or_named_error(write(folder, "random_tables.toml", toml_document(document)))


def test_missing_files_and_directories_are_named(folder: Path) -> None:
    with pytest.raises(TrajectoryError, match=r"nowhere\.toml"):
        load_scenario(folder / "nowhere.toml")
    with pytest.raises(TrajectoryError, match=folder.name):
        load_scenario(folder)
    with pytest.raises(InputError, match=r"nowhere\.toml"):
        load_faults(folder / "nowhere.toml")
    with pytest.raises(InputError, match=folder.name):
        load_faults(folder)


# -- fault files and Fault -----------------------------------------------------------------

FAULT_KEYS = ["kind", "start", "stop", "camera", "frames", "std", "gain", "region"]
fault_values = st.one_of(
    st.sampled_from([*KINDS, "camera1", "camera2"]),
    st.floats(-5.0, 40.0),
    st.integers(-3, 10),
    scalars,
    st.lists(st.floats(0.0, 1.0), max_size=5),
    toml_values,
)
fault_tables = st.dictionaries(
    st.one_of(st.sampled_from(FAULT_KEYS), st.text(max_size=4)), fault_values, max_size=8
)


def load_faults_or_named_error(path: Path) -> tuple[Fault, ...] | None:
    try:
        faults = load_faults(path)
    except InputError as error:
        assert path.name in str(error), str(error)
        return None
    assert faults and all(isinstance(fault, Fault) for fault in faults)
    return faults


@settings(max_examples=100, deadline=None)
@given(content=st.one_of(st.text(max_size=200), st.binary(max_size=200)))
def test_random_fault_files_are_faults_or_a_named_input_error(
    folder: Path, content: str | bytes
) -> None:
    load_faults_or_named_error(write(folder, "random_faults.toml", content))


@settings(max_examples=300, deadline=None)
@given(
    document=st.one_of(
        st.fixed_dictionaries({"fault": st.lists(fault_tables, max_size=3)}),
        st.fixed_dictionaries({"fault": st.lists(toml_values, min_size=1, max_size=3)}),
        st.dictionaries(st.sampled_from(["fault", "faults", "x"]), toml_values, max_size=2),
    )
)
@example(document={"fault": [1]})
@example(document={"fault": ["drop"]})
@example(document={"fault": [{"kind": "drop", "start": 0.0, "stop": 1.0, "region": 3}]})
def test_fault_tables_of_any_shape_are_faults_or_a_named_input_error(
    folder: Path, document: dict[str, TomlValue]
) -> None:
    faults = load_faults_or_named_error(write(folder, "tables.toml", toml_document(document)))
    for fault in faults or ():
        assert fault.kind in KINDS and fault.stop > fault.start


@settings(max_examples=300, deadline=None)
@given(table=fault_tables)
@example(table={"region": 0.0})
def test_fault_values_are_a_valid_fault_or_an_input_error(table: dict[str, TomlValue]) -> None:
    known = {k: v for k, v in table.items() if k in FAULT_KEYS}
    known.setdefault("kind", "drop")
    known.setdefault("start", 0.0)
    known.setdefault("stop", 1.0)
    try:
        fault = Fault(**known)  # type: ignore[arg-type]
    except InputError:
        return
    assert fault.kind in KINDS and math.isfinite(fault.start) and fault.stop > fault.start
    assert fault.frames >= 1 and fault.std > 0 and fault.gain > 0
    assert fault.active(fault.start) and not fault.active(fault.stop)


# -- URDF ----------------------------------------------------------------------------------


def model_or_named_urdf_error(path: Path) -> ArmModel | None:
    try:
        arm = ArmModel(path)
    except UrdfError as error:
        assert path.name in str(error), str(error)
        return None
    assert arm.nq >= 1
    return arm


@settings(max_examples=100, deadline=None)
@given(cut=st.integers(0, len(URDF_TEXT) - 1))
@example(cut=0)
@example(cut=len(URDF_TEXT) - 3)
def test_a_truncated_urdf_is_a_named_urdf_error(folder: Path, cut: int) -> None:
    model_or_named_urdf_error(write(folder, "truncated.urdf", URDF_TEXT[:cut]))


@settings(max_examples=100, deadline=None)
@given(text=st.one_of(st.text(max_size=100), st.binary(max_size=100).map(lambda b: b.hex())))
@example(text="<robot/>")
@example(text="<robot name='r'><link name='a'/></robot>")
@example(text="<notarobot/>")
def test_random_text_is_a_named_urdf_error(folder: Path, text: str) -> None:
    model_or_named_urdf_error(write(folder, "random.urdf", text))


def mutated_urdf(change: str, index: int, value: str) -> str:
    root = ET.fromstring(URDF_TEXT)
    joints = root.findall("joint")
    links = root.findall("link")
    joint = joints[index % len(joints)]
    if change == "type":
        joint.set("type", value)
    elif change == "drop link":
        root.remove(links[index % len(links)])
    elif change == "drop joint":
        root.remove(joint)
    elif change == "parent":
        parent = joint.find("parent")
        assert parent is not None
        parent.set("link", value)
    elif change == "limit":
        limit = joint.find("limit")
        if limit is not None:
            limit.set("upper", value)
    elif change == "axis":
        axis = joint.find("axis")
        if axis is not None:
            axis.set("xyz", value)
    return ET.tostring(root, encoding="unicode")


@settings(max_examples=80, deadline=None)
@given(
    change=st.sampled_from(["type", "drop link", "drop joint", "parent", "limit", "axis"]),
    index=st.integers(0, 20),
    value=st.one_of(
        st.sampled_from(["continuous", "floating", "planar", "fixed", "screw", "", "nan"]),
        st.sampled_from(["1 0", "0 0 0", "a b c", "1e400", "-inf"]),
        st.text(alphabet="abcxyz_ 0123456789.-", max_size=8),
    ),
)
@example(change="type", index=0, value="floating")
@example(change="drop link", index=0, value="")
def test_a_mutated_urdf_is_a_model_or_a_named_urdf_error(
    folder: Path, change: str, index: int, value: str
) -> None:
    arm = model_or_named_urdf_error(
        write(folder, "mutated.urdf", mutated_urdf(change, index, value))
    )
    if arm is not None:
        assert arm.nq == len(arm.lower) == len(arm.upper)
