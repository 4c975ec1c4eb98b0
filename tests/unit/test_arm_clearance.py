"""The whole arm's signed distance from a box (GeometryModel and coal) against hand-computed cases
and an independent numpy reference: the box's exact signed distance field for the spheres, and
support functions maximised over sampled directions for the cylinders."""

import math
import xml.etree.ElementTree as ET

import numpy as np
import pinocchio as pin
import pytest

from conftest import random_configurations
from ivr_pin import ArmModel, InputError, UrdfError
from ivr_pin.arm_clearance import ArmBoxClearance, BoxClearance
from ivr_pin.ground_truth import BOX_HALF_SIZES
from ivr_pin.joint_vectors import FloatArray
from ivr_pin.resources import data_dir

# The URDF's collision geometry, written out here independently of the GeometryModel: each
# cylinder from one sphere centre (frame) to the next, radius; the spheres, radius.
CYLINDERS = {"link1_0": ("yellow", "blue", 0.35), "link3_0": ("blue", "green", 0.2)}
CYLINDERS |= {"link4_0": ("green", "red", 0.1)}
BASE = ("base_0", np.array([0.0, 0.0, -0.5]), np.zeros(3), 1.5)  # fixed below joint 1
SPHERES = {"yellow_0": ("yellow", 0.7), "blue_0": ("blue", 0.6)}
SPHERES |= {"green_0": ("green", 0.4), "red_0": ("red", 0.3)}

SPHERE_TOLERANCE = 1e-9  # coal solves sphere against box in closed form
GJK_SLACK = 1e-7  # coal's GJK (relative tolerance) was seen 3e-8 m below the true distance
CYLINDER_TOLERANCE = 1e-4  # overlapping, how far below the depth the reference's maximum may be


@pytest.fixture(scope="module")
def clearance() -> ArmBoxClearance:
    return ArmBoxClearance(ArmModel())


def box_sdf(
    points: FloatArray, centre: FloatArray, half: FloatArray, rotation: FloatArray
) -> FloatArray:
    """The box's exact signed distance at ``points`` (..., 3): > 0 outside, < 0 inside."""
    local = (points - centre) @ rotation  # Rᵀ (p - c), row by row
    excess = np.abs(local) - half
    outside = np.linalg.norm(np.maximum(excess, 0.0), axis=-1)
    signed: FloatArray = outside + np.minimum(excess.max(axis=-1), 0.0)
    return signed


def fibonacci_directions(n: int) -> FloatArray:
    k = np.arange(n) + 0.5
    z = 1 - 2 * k / n
    phi = np.pi * (1 + 5**0.5) * k
    r = np.sqrt(1 - z * z)
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)


DIRECTIONS = fibonacci_directions(10_000)


def cylinder_box_distance(
    a: FloatArray,
    b: FloatArray,
    radius: float,
    centre: FloatArray,
    half: FloatArray,
    rotation: FloatArray,
    rng: np.random.Generator,
) -> tuple[float, float]:
    r"""Bounds (lower, upper) on the signed distance of a cylinder (axis a to b) and a box.

    Lower: from the support functions h, :math:`d = \max_{|n|=1} -(h_A(n) + h_B(-n))` (the gap
    apart, minus the depth overlapping), and any direction n gives a lower bound; it is
    maximised over 10 000 directions, the separating-axis candidates and the direction between
    the points below, then by shrinking cones of random directions around the best.
    Upper, where they are apart: alternating exact projections onto the cylinder and the box
    give a pair of points, one on each, whose distance falls to d. Overlapping: no upper bound
    (``inf``)."""
    length = float(np.linalg.norm(b - a))
    axis = (b - a) / length
    offset = (a + b) / 2 - centre

    def gap(n: FloatArray) -> FloatArray:
        along = n @ axis
        h_cylinder = n @ offset + length / 2 * np.abs(along)
        h_cylinder = h_cylinder + radius * np.sqrt(np.maximum(1 - along**2, 0.0))
        return -(h_cylinder + np.abs(n @ rotation) @ half)  # the box's support, either sign

    def onto_cylinder(p: FloatArray) -> FloatArray:
        along = (p - a) @ axis
        radial = p - a - along * axis
        norm = np.linalg.norm(radial)
        radial = radial if norm <= radius else radial * (radius / norm)
        return a + np.clip(along, 0.0, length) * axis + radial

    def onto_box(p: FloatArray) -> FloatArray:
        return centre + rotation @ np.clip((p - centre) @ rotation, -half, half)

    on_cylinder = onto_cylinder(centre)
    on_box = onto_box(on_cylinder)
    upper = float(np.linalg.norm(on_box - on_cylinder))
    for _ in range(20_000):
        if upper < 1e-12:
            break
        on_cylinder = onto_cylinder(on_box)
        on_box = onto_box(on_cylinder)
        upper = float(np.linalg.norm(on_box - on_cylinder))
        if upper - float(gap(((on_box - on_cylinder) / upper)[None])[0]) < 1e-10:
            break
    apart = upper > 1e-9

    candidates = [DIRECTIONS, rotation.T, -rotation.T, axis[None], -axis[None]]
    cross = np.cross(rotation.T, axis)
    norms = np.linalg.norm(cross, axis=1)
    cross = cross[norms > 1e-9] / norms[norms > 1e-9, None]
    candidates += [cross, -cross]
    if apart:
        candidates.append(((on_box - on_cylinder) / upper)[None])
    directions = np.vstack(candidates)
    values = gap(directions)
    lower = -np.inf
    for start in np.argsort(values)[-3:]:
        n, value, spread = directions[start], values[start], 0.05
        for _ in range(40):
            trial = n + spread * rng.normal(size=(256, 3))
            trial /= np.linalg.norm(trial, axis=1, keepdims=True)
            trial_values = gap(trial)
            top = int(np.argmax(trial_values))
            if trial_values[top] > value:
                n, value = trial[top], trial_values[top]
            else:
                spread *= 0.5
        lower = max(lower, float(value))
    return lower, (upper if apart else math.inf)


def reference(
    arm: ArmModel,
    q: FloatArray,
    centre: FloatArray,
    half: FloatArray,
    rotation: FloatArray,
    rng: np.random.Generator,
) -> dict[str, tuple[float, float]]:
    """Bounds (lower, upper) on each geometry's signed distance from the box, by the numpy
    reference: exact for the spheres (the box's signed distance at the centre, minus the
    radius), :func:`cylinder_box_distance`'s for the cylinders."""
    frames = arm.frame_positions(q)
    found = {}
    for name, (frame, radius) in SPHERES.items():
        exact = float(box_sdf(frames[frame], centre, half, rotation)) - radius
        found[name] = (exact, exact)
    for name, (start, end, radius) in CYLINDERS.items():
        found[name] = cylinder_box_distance(
            frames[start], frames[end], radius, centre, half, rotation, rng
        )
    found[BASE[0]] = cylinder_box_distance(BASE[1], BASE[2], BASE[3], centre, half, rotation, rng)
    return found


def random_rotation(rng: np.random.Generator) -> FloatArray:
    matrix, upper = np.linalg.qr(rng.normal(size=(3, 3)))
    matrix = matrix * np.sign(np.diag(upper))
    return matrix if np.linalg.det(matrix) > 0 else -matrix


def random_boxes(
    arm: ArmModel, rng: np.random.Generator, n: int
) -> list[tuple[FloatArray, FloatArray, FloatArray, FloatArray]]:
    """``n`` (q, centre, half sizes, rotation): boxes near a random point of the arm, within
    0–1.5 m of it, so that about a third overlap the arm and most are near it."""
    cases: list[tuple[FloatArray, FloatArray, FloatArray, FloatArray]] = []
    for q in random_configurations(arm, rng, n):
        frames = arm.frame_positions(q)
        chain = [np.zeros(3), frames["blue"], frames["green"], frames["red"]]
        link = int(rng.integers(3))
        point = chain[link] + rng.uniform() * (chain[link + 1] - chain[link])
        direction = rng.normal(size=3)
        centre = point + rng.uniform(0.0, 1.5) * direction / np.linalg.norm(direction)
        half = rng.uniform(0.05, 0.5, size=3)
        rotation = np.eye(3) if len(cases) % 4 == 0 else random_rotation(rng)
        cases.append((q, centre, half, rotation))
    return cases


# -- hand-computed cases: the arm upright at q = 0 ---------------------------------------------
# Upright, the arm is the z axis: base cylinder r 1.5 over z in [-0.5, 0], yellow sphere r 0.7
# at 0, link 1 r 0.35 up to the blue sphere r 0.6 at 2.5, link 3 r 0.2 up to the green sphere
# r 0.4 at 6, link 4 r 0.1 up to the red sphere r 0.3 at 9. The box is 0.4 x 0.4 x 0.8 m.


def test_a_box_beside_the_green_sphere(clearance: ArmBoxClearance) -> None:
    # the box spans x 1.3..1.7, z 5.6..6.4: 1.3 - 0.4 from green, 1.3 - 0.2 from link 3
    found = clearance.evaluate(np.zeros(4), [1.5, 0.0, 6.0])
    assert isinstance(found, BoxClearance)
    assert found.geometry == "green_0" and found.link == "green"
    assert found.distance == pytest.approx(0.9, abs=1e-12) and not found.penetrating
    np.testing.assert_allclose(found.arm_point, [0.4, 0.0, 6.0], atol=1e-12)
    np.testing.assert_allclose(found.box_point, [1.3, 0.0, 6.0], atol=1e-12)
    np.testing.assert_allclose(found.normal, [1.0, 0.0, 0.0], atol=1e-12)
    every = {c.geometry: c.distance for c in clearance.evaluate_all(np.zeros(4), [1.5, 0, 6])}
    assert every["link3_0"] == pytest.approx(1.1, abs=1e-8)
    assert every["link4_0"] == pytest.approx(1.2, abs=1e-8)
    assert every["red_0"] == pytest.approx(math.hypot(1.3, 2.6) - 0.3, abs=1e-12)


def test_a_box_beside_the_middle_of_link_3(clearance: ArmBoxClearance) -> None:
    # the box spans x 0.8..1.2, z 3.85..4.65: 0.8 - 0.2 from link 3; the blue sphere's nearest
    # box point is the corner (0.8, 0, 3.85), the green's (0.8, 0, 4.65)
    found = clearance.evaluate(np.zeros(4), [1.0, 0.0, 4.25])
    assert found.geometry == "link3_0" and found.link == "link3"
    assert found.distance == pytest.approx(0.6, abs=1e-8)
    assert found.arm_point[0] == pytest.approx(0.2, abs=1e-8)
    assert found.box_point[0] == pytest.approx(0.8, abs=1e-8)
    for point in (found.arm_point, found.box_point):
        assert abs(point[1]) < 1e-8 and 3.85 - 1e-8 <= point[2] <= 4.65 + 1e-8
    every = {c.geometry: c.distance for c in clearance.evaluate_all(np.zeros(4), [1.0, 0, 4.25])}
    assert every["blue_0"] == pytest.approx(math.hypot(0.8, 1.35) - 0.6, abs=1e-12)
    assert every["green_0"] == pytest.approx(math.hypot(0.8, 1.35) - 0.4, abs=1e-12)


def test_a_box_overlapping_the_green_sphere_gives_minus_the_depth(
    clearance: ArmBoxClearance,
) -> None:
    # x 0.3..0.7: the sphere (to x 0.4) is 0.1 m inside; link 3 (to x 0.2) is 0.1 m clear
    found = clearance.evaluate(np.zeros(4), [0.5, 0.0, 6.0])
    assert found.geometry == "green_0" and found.penetrating
    assert found.distance == pytest.approx(-0.1, abs=1e-12)
    np.testing.assert_allclose(found.arm_point, [0.4, 0.0, 6.0], atol=1e-12)
    np.testing.assert_allclose(found.box_point, [0.3, 0.0, 6.0], atol=1e-12)
    # x 0..0.4: the sphere's centre is on the box's face, 0.4 m deep; link 3 is 0.2 m in
    # (the box moved 0.2 m along +x clears it; 0.4 m down along z would too)
    every = {c.geometry: c.distance for c in clearance.evaluate_all(np.zeros(4), [0.2, 0, 6])}
    assert every["green_0"] == pytest.approx(-0.4, abs=1e-12)
    assert every["link3_0"] == pytest.approx(-0.2, abs=1e-6)
    assert clearance.evaluate(np.zeros(4), [0.2, 0.0, 6.0]).geometry == "green_0"


def test_the_base_cylinder_counts(clearance: ArmBoxClearance) -> None:
    # the box's bottom 0.1 m above the floor (z = -0.5), its side 0.2 m from the base's rim
    found = clearance.evaluate(np.zeros(4), [1.9, 0.0, -0.0])
    assert found.geometry == "base_0" and found.distance == pytest.approx(0.2, abs=1e-8)


# -- against the numpy reference over random configurations and boxes -------------------------


def test_each_distance_is_within_the_references_bounds_and_the_arm_takes_the_least(
    clearance: ArmBoxClearance, rng: np.random.Generator
) -> None:
    arm = clearance.arm
    penetrating = apart = 0
    for q, centre, half, rotation in random_boxes(arm, rng, 30):
        bounds = reference(arm, q, centre, half, rotation, rng)
        every = clearance.evaluate_all(q, centre, half, rotation)
        assert [c.geometry for c in every] == list(clearance.geometry_names)
        for found in every:
            lower, upper = bounds[found.geometry]
            where = (found.geometry, q.tolist(), centre.tolist())
            if found.geometry in SPHERES:  # exact
                assert found.distance == pytest.approx(lower, abs=SPHERE_TOLERANCE), where
                continue
            # coal's answer within the bracket, and the bracket (or the lower bound's
            # maximisation, overlapping) tight
            assert lower - GJK_SLACK <= found.distance <= upper + GJK_SLACK, (*where, lower, upper)
            if upper < math.inf:
                assert upper - lower < 1e-9, (*where, lower, upper)
            assert found.distance - lower <= CYLINDER_TOLERANCE, (*where, lower)
            assert (upper == math.inf) == (found.distance < 1e-9), (*where, upper)
        closest = clearance.evaluate(q, centre, half, rotation)
        assert closest.distance == min(c.distance for c in every)
        assert closest.distance == pytest.approx(
            min(lower for lower, _ in bounds.values()), abs=CYLINDER_TOLERANCE
        )
        ranked = sorted(bounds, key=lambda name: bounds[name][0])
        if bounds[ranked[1]][0] - bounds[ranked[0]][0] > 1e-3:
            assert closest.geometry == ranked[0]
        penetrating += closest.penetrating
        apart += not closest.penetrating
    assert penetrating >= 10 and apart >= 10  # both kinds of case were drawn


def test_witness_points_lie_on_both_surfaces_and_realise_the_distance(
    clearance: ArmBoxClearance, rng: np.random.Generator
) -> None:
    arm = clearance.arm
    for q, centre, half, rotation in random_boxes(arm, rng, 80):
        frames = arm.frame_positions(q)
        for found in clearance.evaluate_all(q, centre, half, rotation):
            on_box = box_sdf(found.box_point, centre, half, rotation)
            assert abs(on_box) < 1e-6, (found.geometry, on_box)
            assert np.linalg.norm(found.box_point - found.arm_point) == pytest.approx(
                abs(found.distance), abs=1e-6
            )
            assert np.linalg.norm(found.normal) == pytest.approx(1.0, abs=1e-9)
            if found.distance > 1e-6:  # apart: the normal is the witness direction
                direction = (found.box_point - found.arm_point) / found.distance
                np.testing.assert_allclose(found.normal, direction, atol=1e-6)
            if found.geometry in SPHERES:
                frame, radius = SPHERES[found.geometry]
                assert np.linalg.norm(found.arm_point - frames[frame]) == pytest.approx(radius)
            else:
                if found.geometry in CYLINDERS:
                    start, end, radius = CYLINDERS[found.geometry]
                    a, b = frames[start], frames[end]
                else:
                    a, b, radius = BASE[1], BASE[2], BASE[3]
                axis = (b - a) / np.linalg.norm(b - a)
                along = (found.arm_point - a) @ axis
                radial = np.linalg.norm(found.arm_point - a - along * axis)
                length = np.linalg.norm(b - a)
                on_side = abs(radial - radius) < 1e-6 and -1e-6 <= along <= length + 1e-6
                on_cap = radial <= radius + 1e-6 and min(abs(along), abs(along - length)) < 1e-6
                assert on_side or on_cap, (found.geometry, radial, along)


def test_moving_the_box_along_the_normal_by_delta_adds_delta(
    clearance: ArmBoxClearance, rng: np.random.Generator
) -> None:
    checked = 0
    for q, centre, half, rotation in random_boxes(clearance.arm, rng, 60):
        closest = clearance.evaluate(q, centre, half, rotation)
        if closest.distance <= 1e-3:
            continue
        delta = rng.uniform(0.01, 1.0)
        moved = centre + delta * closest.normal
        after = clearance.evaluate_all(q, moved, half, rotation)
        pair = next(c for c in after if c.geometry == closest.geometry)
        assert pair.distance == pytest.approx(closest.distance + delta, abs=1e-7)
        # another geometry may now be nearer, never farther than the pair
        assert clearance.evaluate(q, moved, half, rotation).distance <= pair.distance
        checked += 1
    assert checked >= 20


def test_turning_joint_1_and_the_box_together_changes_nothing(
    clearance: ArmBoxClearance, rng: np.random.Generator
) -> None:
    # every geometry is symmetric about the z axis where it meets the base
    for q, centre, half, rotation in random_boxes(clearance.arm, rng, 40):
        angle = rng.uniform(-1.0, 1.0)
        turn = pin.rpy.rpyToMatrix(0.0, 0.0, angle)
        turned_q = q.copy()
        turned_q[0] = (q[0] + angle + np.pi) % (2 * np.pi) - np.pi
        before = clearance.evaluate(q, centre, half, rotation)
        after = clearance.evaluate(turned_q, turn @ centre, half, turn @ rotation)
        assert after.distance == pytest.approx(before.distance, abs=1e-7)
        np.testing.assert_allclose(after.arm_point, turn @ before.arm_point, atol=1e-5)


def test_a_box_turned_a_quarter_is_the_box_with_its_sides_swapped(
    clearance: ArmBoxClearance, rng: np.random.Generator
) -> None:
    quarter = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    for q, centre, half, _ in random_boxes(clearance.arm, rng, 30):
        turned = clearance.evaluate(q, centre, half, quarter).distance
        swapped = clearance.evaluate(q, centre, half[[1, 0, 2]]).distance
        assert turned == pytest.approx(swapped, abs=1e-8)


def test_the_default_box_is_the_worlds(clearance: ArmBoxClearance) -> None:
    q, centre = np.array([0.3, 0.5, -0.4, 0.8]), np.array([2.0, 1.0, 6.0])
    default = clearance.evaluate(q, centre)
    assert default.distance == clearance.evaluate(q, centre, BOX_HALF_SIZES, np.eye(3)).distance
    assert default.distance == clearance.evaluate(q, centre, np.array(BOX_HALF_SIZES)).distance
    # sim/world.xml's box: MuJoCo's size is the half sizes
    world = ET.parse(data_dir("sim") / "world.xml").getroot()
    (box,) = [g for g in world.iter("geom") if g.get("name") == "box"]
    assert box.get("type") == "box"
    assert tuple(float(v) for v in (box.get("size") or "").split()) == BOX_HALF_SIZES
    assert box.get("euler") is None and box.get("quat") is None  # axis-aligned


# -- the geometry, and bad input ----------------------------------------------------------------


def test_the_geometry_is_every_link_and_sphere_of_the_urdf(clearance: ArmBoxClearance) -> None:
    assert set(clearance.geometry_names) == set(CYLINDERS) | set(SPHERES) | {BASE[0]}
    assert dict(zip(clearance.geometry_names, clearance.links, strict=True))["link4_0"] == "link4"


def test_an_arm_without_a_urdf_needs_its_geometry_model(arm: ArmModel) -> None:
    wrapped = ArmModel.from_pinocchio(arm.model)
    with pytest.raises(UrdfError, match="geometry="):
        ArmBoxClearance(wrapped)
    geometry = pin.buildGeomFromUrdf(arm.model, str(arm.urdf_path), pin.GeometryType.COLLISION)
    given = ArmBoxClearance(wrapped, geometry)
    q, centre = np.array([0.3, 0.5, -0.4, 0.8]), [2.0, 1.0, 6.0]
    assert given.evaluate(q, centre).distance == ArmBoxClearance(arm).evaluate(q, centre).distance
    with pytest.raises(InputError, match="GeometryModel"):
        ArmBoxClearance(arm, geometry="urdf/ivr_arm.urdf")
    with pytest.raises(InputError, match="no collision geometry"):
        ArmBoxClearance(arm, pin.GeometryModel())


@pytest.mark.parametrize(
    ("arguments", "message"),
    [
        ({"q": np.zeros(3)}, r"q must have shape \(4,\)"),
        ({"q": [0.0, math.nan, 0.0, 0.0]}, "q must be finite"),
        ({"box_centre": [1.0, 2.0]}, r"box_centre must have shape \(3,\)"),
        ({"box_centre": [1.0, math.inf, 6.0]}, "box_centre must be finite"),
        ({"box_centre": "here"}, "box_centre must be 3 numbers"),
        ({"half_sizes": (0.2, 0.0, 0.4)}, "half_sizes must each be > 0"),
        ({"half_sizes": [0.2, math.nan, 0.4]}, "half_sizes must be finite"),
        ({"half_sizes": np.ones((3, 1))}, r"half_sizes must have shape \(3,\)"),
        ({"rotation": np.eye(2)}, r"rotation must have shape \(3, 3\)"),
        ({"rotation": np.full((3, 3), math.nan)}, "rotation must be finite"),
        ({"rotation": 2 * np.eye(3)}, "rotation must be a rotation matrix"),
        ({"rotation": np.diag([1.0, 1.0, -1.0])}, "rotation must be a rotation matrix"),
    ],
)
def test_bad_input_is_refused_by_name(
    clearance: ArmBoxClearance, arguments: dict[str, object], message: str
) -> None:
    call: dict[str, object] = {"q": np.zeros(4), "box_centre": [2.0, 0.0, 6.0]} | arguments
    with pytest.raises(InputError, match=message):
        clearance.evaluate(**call)  # type: ignore[arg-type]


def test_a_failed_epa_is_measured_again(arm: ArmModel, monkeypatch: pytest.MonkeyPatch) -> None:
    # at an EPA tolerance of 1e-9 coal fails on about one overlap in 4000, answering minus the
    # largest double (and is wrong on others, too deep: hence EPA_TOLERANCE); each failed pair
    # must be measured again, and answer as the default does
    strict, default = ArmBoxClearance(arm), ArmBoxClearance(arm)
    strict._request.epa_tolerance = 1e-9
    again: list[int] = []
    measure = strict._again

    def counted(index: int, *rest: object) -> float:
        again.append(index)
        return measure(index, *rest)

    monkeypatch.setattr(strict, "_again", counted)
    measured = 0
    for q, centre, half, rotation in random_boxes(arm, np.random.default_rng(20201204), 1000):
        again.clear()
        tight = strict.evaluate_all(q, centre, half, rotation)
        if again:
            usual = default.evaluate_all(q, centre, half, rotation)
            for index in again:
                assert tight[index].distance == pytest.approx(usual[index].distance, abs=1e-5)
                measured += 1
    assert measured  # the fallback ran
