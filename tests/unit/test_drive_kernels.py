"""The compiled reference step against numpy's formulas of the same step, to the bit."""

import numpy as np

from ivr_pin.drive import JointReference
from ivr_pin.drive_kernels import _advance_py, advance


def _numpy_step(
    reference: JointReference, target: np.ndarray, target_velocity: np.ndarray, dt: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The step as numpy wrote it before the kernel (the arrays' formulas)."""
    a, v_max = reference.acceleration_limit, reference.velocity_limit
    error = (target - target_velocity * dt) - reference.position
    distance = np.abs(error)
    step = a * dt
    braking = np.sqrt(2 * a * distance + (step / 2) ** 2) - step / 2
    wanted = target_velocity + np.sign(error) * np.minimum(braking, distance / dt)
    wanted = np.clip(wanted, -v_max, v_max)
    if reference.lower is not None and reference.upper is not None:
        up = np.maximum(reference.upper - reference.position, 0.0)
        down = np.maximum(reference.position - reference.lower, 0.0)
        wanted = np.clip(
            wanted,
            -(np.sqrt(2 * a * down + (step / 2) ** 2) - step / 2),
            np.sqrt(2 * a * up + (step / 2) ** 2) - step / 2,
        )
    change = np.clip(wanted - reference.velocity, -step, step)
    velocity = reference.velocity + change
    position = reference.position + velocity * dt
    if reference.lower is not None and reference.upper is not None:
        position = np.clip(position, reference.lower, reference.upper)
    return position, velocity, change / dt


def test_the_kernel_is_numpys_step_to_the_bit() -> None:
    rng = np.random.default_rng(17)
    for bounded in (True, False):
        limits = (-np.full(4, 1.5), np.full(4, 1.5)) if bounded else (None, None)
        reference = JointReference(np.full(4, 5.0), np.array([20.0, 30.0, 40.0, 50.0]), *limits)
        reference.reset(rng.uniform(-1.5, 1.5, 4))
        for _ in range(3000):
            target = rng.uniform(-2.0, 2.0, 4)
            hit = rng.random(4) < 0.1
            target[hit] = reference.position[hit]  # on the target: no error, sign 0
            target_velocity = rng.normal(0.0, 2.0, 4)
            dt = float(rng.choice([0.002, 1 / 30, rng.uniform(1e-4, 0.1)]))
            expected = _numpy_step(reference, target, target_velocity, dt)
            reference.advance(target, target_velocity, dt)
            for got, want in zip(
                (reference.position, reference.velocity, reference.acceleration),
                expected,
                strict=True,
            ):
                assert np.array_equal(got, want)


def test_the_compiled_step_is_its_source() -> None:
    rng = np.random.default_rng(3)
    position, velocity, target, target_velocity = (rng.normal(size=4) for _ in range(4))
    v_max, a_max, lower, upper = np.full(4, 5.0), np.full(4, 30.0), -np.ones(4), np.ones(4)
    compiled = (np.empty(4), np.empty(4), np.empty(4))
    source = (np.empty(4), np.empty(4), np.empty(4))
    for step, out in ((advance, compiled), (_advance_py, source)):
        step(
            position, velocity, target, target_velocity, 0.01, v_max, a_max, lower, upper, True,
            out[0], out[1], out[2],
        )  # fmt: skip
    for a, b in zip(compiled, source, strict=True):
        assert np.array_equal(a, b)


def test_the_step_along_a_line_in_place_is_the_step_to_its_point() -> None:
    rng = np.random.default_rng(5)
    limits = (np.full(4, 5.0), np.full(4, 30.0), -np.full(4, 1.5), np.full(4, 1.5))
    along, to_point = JointReference(*limits), JointReference(*limits)
    start = rng.uniform(-1, 1, 4)
    along.reset(start)
    to_point.reset(start)
    arrays = (along.position, along.velocity, along.acceleration)
    end = rng.uniform(-1.5, 1.5, 4)
    velocity = (end - start) / (17 * 0.002)
    for k in range(1, 18):
        returned = along.advance_along(start, end - start, k / 17, velocity, 0.002)
        to_point.advance(start + (end - start) * (k / 17), velocity, 0.002)
        assert returned is along.position
        for a, b in zip(
            (along.position, along.velocity, along.acceleration),
            (to_point.position, to_point.velocity, to_point.acceleration),
            strict=True,
        ):
            assert np.array_equal(a, b)
    # in place: the same arrays throughout
    assert all(
        x is y
        for x, y in zip(arrays, (along.position, along.velocity, along.acceleration), strict=True)
    )
