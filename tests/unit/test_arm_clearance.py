"""The whole arm's signed distance from a box (GeometryModel and coal) against hand-computed cases,
an independent numpy reference (the box's exact signed distance field for the spheres, support
functions maximised over sampled directions for the cylinders) and the plain way of asking coal,
Pinocchio's ``computeDistances`` over the GeometryModel with the box added: the broad phase
(compiled placements, spheres in closed form, lower bounds that spare coal most shapes) must give
coal's answers."""

import math
import xml.etree.ElementTree as ET

import coal
import numpy as np
import pinocchio as pin
import pytest

from conftest import random_configurations
from ivr_pin import ArmModel, InputError, UrdfError
from ivr_pin.arm_clearance import (
    EPA_ITERATIONS,
    EPA_TOLERANCE,
    GJK_TOLERANCE,
    ArmBoxClearance,
    BoxClearance,
)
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
        ({"half_sizes": (0.2, math.inf, 0.4)}, "half_sizes must be finite"),
        ({"half_sizes": (0.2, 2e100, 0.4)}, "half_sizes must each be at most 1e"),
        ({"box_centre": [1.0, -2e100, 6.0]}, "box_centre must be within 1e"),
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


# -- the broad phase against the plain way: pin.computeDistances over the whole GeometryModel --

SAME = 1e-9  # m: the fast path and the plain one agree to this (seen: 2e-12)
# Touching (|d| < 1e-6 m, about EPA's tolerance), coal's normal for a cylinder is not
# determined: moving the box by 1e-15 m moved the plain way's own normal by up to 7.5e-5, and at
# d = -3e-11 m the two ways' placements, equal to 1e-14 m, gave normals 1.3 apart. There only
# the distance and the witness points are compared.
AT_CONTACT = 1e-6

Answer = tuple[float, FloatArray, FloatArray, FloatArray]


def computed_distances(
    arm: ArmModel,
    geometry: pin.GeometryModel,
    q: FloatArray,
    centre: FloatArray,
    half: FloatArray,
    rotation: FloatArray,
) -> list[Answer]:
    """Each geometry's (distance, arm point, box point, normal) from ``pin.computeDistances``
    over ``geometry`` with the box added, fixed in the base frame, and paired with every
    geometry (coal's requests as :class:`ArmBoxClearance` sets them)."""
    model = geometry.clone()
    box = model.addGeometryObject(
        pin.GeometryObject("box", 0, pin.SE3(rotation, centre), coal.Box(*(2 * half)))
    )
    for index in range(box):
        model.addCollisionPair(pin.CollisionPair(index, box))
    data = model.createData()
    for request in data.distanceRequests:
        request.enable_signed_distance = True
        request.gjk_tolerance = GJK_TOLERANCE
        request.epa_tolerance = EPA_TOLERANCE
        request.epa_max_iterations = EPA_ITERATIONS
    pin.computeDistances(arm.model, arm.model.createData(), model, data, q)
    return [
        (r.min_distance, r.getNearestPoint1(), r.getNearestPoint2(), np.array(r.normal))
        for r in data.distanceResults
    ]


def assert_same(found: BoxClearance, answer: Answer, where: object) -> None:
    distance, arm_point, box_point, normal = answer
    assert found.distance == pytest.approx(distance, abs=SAME), where
    np.testing.assert_allclose(found.arm_point, arm_point, atol=SAME, err_msg=str(where))
    np.testing.assert_allclose(found.box_point, box_point, atol=SAME, err_msg=str(where))
    assert np.linalg.norm(found.normal) == pytest.approx(1.0, abs=1e-9), where
    if abs(distance) >= AT_CONTACT or found.geometry in SPHERES:  # closed form: determined
        np.testing.assert_allclose(found.normal, normal, atol=SAME, err_msg=str(where))


def touching_boxes(
    clearance: ArmBoxClearance, rng: np.random.Generator, n: int
) -> list[tuple[FloatArray, FloatArray, FloatArray, FloatArray]]:
    """``n`` boxes that touch a geometry (to rounding): a face of a turned box tangent to a
    sphere, or to a link cylinder's side, at a random configuration."""
    arm = clearance.arm
    frames_of = {"blue_0": "blue", "green_0": "green", "red_0": "red", "yellow_0": "yellow"}
    radius = {name: r for name, (_, r) in SPHERES.items()}
    cases = []
    for q in random_configurations(arm, rng, n):
        frames = arm.frame_positions(q)
        half = rng.uniform(0.05, 0.5, size=3)
        rotation = random_rotation(rng)
        axis = int(rng.integers(3))
        if rng.uniform() < 0.5:
            name = str(rng.choice(list(frames_of)))
            # the box's face along its axis `axis` tangent to the sphere
            centre = frames[frames_of[name]] + (radius[name] + half[axis]) * rotation[:, axis]
        else:
            name = str(rng.choice(list(CYLINDERS)))
            start, end, r = CYLINDERS[name]
            a, b = frames[start], frames[end]
            along = (b - a) / np.linalg.norm(b - a)
            side = np.cross(along, rng.normal(size=3))
            side /= np.linalg.norm(side)
            # a rotation whose axis `axis` is `side`: the face perpendicular to it is parallel
            # to the cylinder's axis, and tangent to its side at the middle
            other = np.cross(side, along)
            columns = [side, along, other] if axis == 0 else [other, side, along]
            if axis == 2:
                columns = [along, other, side]
            rotation = np.stack(columns, axis=1)
            if np.linalg.det(rotation) < 0:
                rotation[:, (axis + 1) % 3] *= -1
            centre = (a + b) / 2 + (r + half[axis]) * side
        cases.append((q, centre, half, rotation))
    return cases


def test_every_geometry_gets_coals_answer_penetrating_apart_and_touching(
    clearance: ArmBoxClearance, rng: np.random.Generator
) -> None:
    arm, geometry = clearance.arm, clearance.geometry_model
    cases = random_boxes(arm, rng, 300) + touching_boxes(clearance, rng, 100)
    kinds = {"apart": 0, "penetrating": 0, "touching": 0}
    for q, centre, half, rotation in cases:
        answers = computed_distances(arm, geometry, q, centre, half, rotation)
        every = clearance.evaluate_all(q, centre, half, rotation)
        assert [c.geometry for c in every] == list(clearance.geometry_names)
        for found, answer in zip(every, answers, strict=True):
            if not abs(answer[0]) < 1e100:  # the plain way's EPA failed (the fast path's retries)
                continue
            assert_same(found, answer, (found.geometry, q.tolist(), centre.tolist()))
            kind = (
                "touching" if abs(answer[0]) < 1e-9 else "apart" if answer[0] > 0 else "penetrating"
            )
            kinds[kind] += 1
        assert [c.joint for c in every] == [o.parentJoint for o in geometry.geometryObjects]
    assert min(kinds.values()) >= 50, kinds


def test_the_closest_and_those_within_reach_are_coals(
    clearance: ArmBoxClearance, rng: np.random.Generator
) -> None:
    arm, geometry = clearance.arm, clearance.geometry_model
    cylinder_closest = 0
    for q, centre, half, rotation in random_boxes(arm, rng, 300) + touching_boxes(
        clearance, rng, 60
    ):
        answers = computed_distances(arm, geometry, q, centre, half, rotation)
        distances = [a[0] for a in answers]
        least = int(np.argmin(distances))  # the first of a tie, as evaluate's
        closest = clearance.evaluate(q, centre, half, rotation)
        where = (q.tolist(), centre.tolist())
        assert closest.geometry == clearance.geometry_names[least], where
        assert_same(closest, answers[least], where)
        cylinder_closest += closest.geometry not in SPHERES
        # evaluate_all filtered, to the last bit (the bounds at the closest's own distance too)
        own = [c.distance for c in clearance.evaluate_all(q, centre, half, rotation)]
        for within in (closest.distance - 0.01, closest.distance, 0.3, 1.0, 3.0):
            near = clearance.evaluate_within(q, centre, half, rotation, within=within)
            expected = [i for i, d in enumerate(own) if d <= within]
            assert [c.geometry for c in near] == [clearance.geometry_names[i] for i in expected]
            for found, index in zip(near, expected, strict=True):
                assert_same(found, answers[index], (*where, within))
    assert cylinder_closest >= 30  # the pruned path was not the only one taken


def test_the_placements_are_pinocchios(
    clearance: ArmBoxClearance, rng: np.random.Generator
) -> None:
    arm, geometry = clearance.arm, clearance.geometry_model
    data, geometry_data = arm.model.createData(), geometry.createData()
    for q in random_configurations(arm, rng, 50):
        clearance.evaluate_all(q, [1.0, 2.0, 3.0])
        pin.updateGeometryPlacements(arm.model, data, geometry, geometry_data, q)
        for index, placement in enumerate(geometry_data.oMg):
            np.testing.assert_allclose(clearance._rotations[index], placement.rotation, atol=1e-14)
            np.testing.assert_allclose(
                clearance._translations[index], placement.translation, atol=1e-13
            )


def test_joints_the_kernel_does_not_place_are_placed_by_pinocchio(
    arm: ArmModel, rng: np.random.Generator
) -> None:
    fast, slow = ArmBoxClearance(arm), ArmBoxClearance(arm)
    slow._kinematics = False  # as for a joint type other than revolute or prismatic
    for q, centre, half, rotation in random_boxes(arm, rng, 40):
        for a, b in zip(
            fast.evaluate_all(q, centre, half, rotation),
            slow.evaluate_all(q, centre, half, rotation),
            strict=True,
        ):
            assert_same(a, (b.distance, b.arm_point, b.box_point, b.normal), a.geometry)


def other_shapes(arm: ArmModel) -> pin.GeometryModel:
    """A GeometryModel of the arm's joints with other shapes: a capsule, a box, an ellipsoid and
    a sphere off its joint's origin, on unaligned and prismatic joints too."""
    model = pin.Model()
    first = model.addJoint(0, pin.JointModelRZ(), pin.SE3.Identity(), "turn")
    axis = np.array([0.0, 0.6, 0.8])
    second = model.addJoint(
        first,
        pin.JointModelRevoluteUnaligned(axis),
        pin.SE3(np.eye(3), np.array([0, 0, 2.5])),
        "tilt",
    )
    third = model.addJoint(
        second,
        pin.JointModelPrismaticUnaligned(axis),
        pin.SE3(pin.rpy.rpyToMatrix(0.3, 0, 0.2), np.array([0, 0.2, 1.0])),
        "slide",
    )
    fourth = model.addJoint(third, pin.JointModelPY(), pin.SE3.Identity(), "shift")
    geometry = pin.GeometryModel()
    turned = pin.SE3(pin.rpy.rpyToMatrix(0.4, -0.2, 0.9), np.array([0.1, -0.2, 0.5]))
    shapes = [
        (first, coal.Capsule(0.3, 2.0)),
        (second, coal.Box(0.4, 0.6, 1.2)),
        (third, coal.Ellipsoid(0.2, 0.5, 0.3)),
        (fourth, coal.Sphere(0.25)),
        (fourth, coal.Cylinder(0.2, 1.5)),
    ]
    for index, (joint, shape) in enumerate(shapes):
        name = f"shape_{index}"
        if index < 4:  # with a frame of its own (the last without, as the reduced constructor)
            frame = model.addFrame(pin.Frame(name, joint, 0, pin.SE3.Identity(), pin.BODY))
            geometry.addGeometryObject(pin.GeometryObject(name, joint, frame, turned, shape))
        else:
            geometry.addGeometryObject(pin.GeometryObject(name, joint, turned, shape))
    return model, geometry


def test_other_shapes_and_joints_get_coals_answers(rng: np.random.Generator) -> None:
    model, geometry = other_shapes(ArmModel())
    arm = ArmModel.from_pinocchio(model)
    clearance = ArmBoxClearance(arm, geometry)
    assert clearance._kinematics  # every joint placed by the kernel
    assert clearance.links == ("shape_0", "shape_1", "shape_2", "shape_3", "shift")
    for _ in range(150):
        q = rng.uniform(-2.0, 2.0, size=arm.nq)
        centre = rng.uniform(-2.5, 2.5, size=3) + np.array([0.0, 0.0, 2.5])
        half = rng.uniform(0.05, 0.8, size=3)
        rotation = random_rotation(rng)
        answers = computed_distances(arm, geometry, q, centre, half, rotation)
        every = clearance.evaluate_all(q, centre, half, rotation)
        for found, answer in zip(every, answers, strict=True):
            if abs(answer[0]) < 1e100:
                assert_same(found, answer, (found.geometry, q.tolist()))
        distances = [a[0] for a in answers]
        closest = clearance.evaluate(q, centre, half, rotation)
        assert closest.geometry == f"shape_{int(np.argmin(distances))}"
        near = clearance.evaluate_within(q, centre, half, rotation, within=0.5)
        assert [c.geometry for c in near] == [c.geometry for c in every if c.distance <= 0.5]


@pytest.mark.parametrize("within", [math.nan, math.inf, "1", None, True])
def test_within_must_be_a_finite_distance(clearance: ArmBoxClearance, within: object) -> None:
    with pytest.raises(InputError, match="within must be a finite number"):
        clearance.evaluate_within(np.zeros(4), [2.0, 0.0, 6.0], within=within)  # type: ignore[arg-type]


def test_a_new_box_size_is_measured_as_a_new_box(clearance: ArmBoxClearance) -> None:
    # the coal box and its functors are kept between calls: a change of size must show
    q, centre = np.array([0.3, 0.5, -0.4, 0.8]), np.array([1.0, 0.5, 3.0])
    small = clearance.evaluate_all(q, centre, (0.1, 0.1, 0.1))
    large = clearance.evaluate_all(q, centre, np.array([0.3, 0.3, 0.3]))
    again = clearance.evaluate_all(q, centre, [0.1, 0.1, 0.1])
    for a, b, c in zip(small, large, again, strict=True):
        assert b.distance < a.distance and c.distance == a.distance


def test_the_benchmarked_ways_give_the_same_answers(arm: ArmModel) -> None:
    from ivr_pin.runs.benchmarks import arm_box

    ticks = arm_box.world_ticks(90)[::3] + arm_box.near_ticks(arm, 30)
    compared = arm_box.methods(arm, ticks)
    for tick in ticks:
        closest = compared[arm_box.EVALUATE](tick)
        assert isinstance(closest, BoxClearance)
        # Pinocchio's GeometryData keeps its coal functors between calls: 1.5e-9 m seen
        plain = compared[arm_box.COMPUTE_DISTANCES](tick)
        assert isinstance(plain, tuple)
        assert closest.distance == pytest.approx(plain[0], abs=1e-8)
        every = compared[arm_box.ALL](tick)
        within = compared[arm_box.WITHIN](tick)
        assert isinstance(every, tuple) and isinstance(within, tuple)
        assert min(c.distance for c in every) == closest.distance
        assert [c.geometry for c in within] == [
            c.geometry for c in every if c.distance <= arm_box.INFLUENCE
        ]
        link3 = next(c for c in every if c.geometry == "link3_0")
        assert compared[arm_box.ONE_PAIR](tick) == pytest.approx(link3.distance, abs=1e-8)


def test_a_box_absurdly_far_away_is_measured_or_refused(clearance: ArmBoxClearance) -> None:
    # coal answers 1e100 m, not a failed EPA (minus the largest double); farther than 1e100 m
    # its GJK overflows (1e200 m gave 0), so the input is refused by name
    q = np.zeros(4)
    for found in clearance.evaluate_all(
        q, np.full(3, 5.8e99), rotation=random_rotation(np.random.default_rng(1))
    ):
        assert found.distance == pytest.approx(math.sqrt(3) * 5.8e99, rel=1e-9)
        assert np.isfinite(found.normal).all() and np.isfinite(found.arm_point).all()
    with pytest.raises(InputError, match="box_centre must be within"):
        clearance.evaluate(q, [0.0, 0.0, 1e200])
