"""Property and fuzz tests (hypothesis) of kinematics and control: random q, targets, Jacobians,
time steps and configuration values. Every call either raises an ivr-pin error naming the
argument, or returns finite numbers; a command is always finite and within the joint limits."""

import functools
import math
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from ivr_pin import ArmModel, InputError, IvrPinError, UnknownFrameError, analytic
from ivr_pin.control import (
    ClearanceParameters,
    Damping,
    JointLimits,
    PIDGains,
    ResolvedRate,
    StackProjector,
    StrictStackQP,
    TargetTracker,
    TaskLevel,
    WeightedStackQP,
    damped_least_squares,
)
from ivr_pin.joint_vectors import FloatArray

ARM = ArmModel()
LIMITS = JointLimits.from_arm(ARM)
LOWER = np.asarray(LIMITS.lower)
UPPER = np.asarray(LIMITS.upper)
SPEED = np.asarray(LIMITS.velocity)
TOLERANCE = 1e-9
"""rad and rad/s: how far a command may be outside a bound (rounding)."""

# -- strategies ------------------------------------------------------------------------------

any_float = st.floats(allow_nan=True, allow_infinity=True)
finite = st.floats(allow_nan=False, allow_infinity=False)
moderate = st.floats(-1e3, 1e3, allow_nan=False)
"""Finite, not so large that a product of a few of them overflows."""


def vectors(n: int, elements: st.SearchStrategy[float] = any_float) -> st.SearchStrategy[Any]:
    """float64 arrays of shape (n,), and the same as lists and tuples."""
    arrays = hnp.arrays(np.float64, n, elements=elements)
    return st.one_of(arrays, arrays.map(list), arrays.map(tuple))


def non_finite_arrays(n: int) -> st.SearchStrategy[FloatArray]:
    """float64 arrays of shape (n,) with at least one NaN or infinity, put in at a drawn index
    (filtering any floats for them would discard most draws)."""

    def spoil(values: FloatArray, index: int, bad: float) -> FloatArray:
        spoilt = values.copy()
        spoilt[index] = bad
        return spoilt

    return st.builds(
        spoil,
        hnp.arrays(np.float64, n, elements=any_float),
        st.integers(0, n - 1),
        st.sampled_from([math.nan, math.inf, -math.inf]),
    )


def non_finite_vectors(n: int) -> st.SearchStrategy[Any]:
    """:func:`non_finite_arrays`, and the same as lists and tuples."""
    arrays = non_finite_arrays(n)
    return st.one_of(arrays, arrays.map(list), arrays.map(tuple))


def q_within() -> st.SearchStrategy[FloatArray]:
    """Configurations within the limits, the limits and zero (the singular pose) included."""
    fractions = hnp.arrays(np.float64, 4, elements=st.floats(0.0, 1.0))
    exact = st.sampled_from([LOWER.copy(), UPPER.copy(), np.zeros(4), (LOWER + UPPER) / 2])
    return st.one_of(exact, fractions.map(lambda f: LOWER + f * (UPPER - LOWER)))


def finite_q() -> st.SearchStrategy[FloatArray]:
    """Finite configurations: within the limits, a little beyond, far beyond, huge and tiny."""
    return st.one_of(
        q_within(),
        hnp.arrays(np.float64, 4, elements=st.floats(-4.0, 4.0)),
        hnp.arrays(np.float64, 4, elements=finite),
        hnp.arrays(np.float64, 4, elements=st.sampled_from([0.0, 5e-324, -1e-300, 1e300, -1e308])),
    )


def bad_arrays(n: int) -> st.SearchStrategy[object]:
    """What a caller might pass instead of a finite float array of shape (n,)."""
    wrong_shape = st.integers(0, 6).filter(lambda m: m != n)
    return st.one_of(
        hnp.arrays(np.float64, 4 if n != 4 else 3, elements=finite),
        wrong_shape.flatmap(lambda m: hnp.arrays(np.float64, m, elements=finite)),
        hnp.arrays(np.float64, (2, n), elements=finite),
        non_finite_arrays(n),
        hnp.arrays(hnp.complex_number_dtypes(), n, elements={"allow_nan": False}),
        hnp.arrays(np.dtype("U3"), n),
        hnp.arrays(np.dtype(object), n, elements=st.none()),
        st.lists(st.one_of(st.text(max_size=3), st.none(), finite), min_size=n, max_size=n),
        st.text(max_size=8),
        st.none(),
        finite,
        st.dictionaries(st.text(max_size=2), finite, max_size=3),
    )


def any_q() -> st.SearchStrategy[object]:
    """Anything as q: finite configurations (also as lists and int arrays) and bad input."""
    return st.one_of(
        finite_q(),
        finite_q().map(list),
        hnp.arrays(np.int64, 4, elements=st.integers(-10, 10)),
        hnp.arrays(np.float32, 4, elements=st.floats(-4.0, 4.0, width=32)),
        bad_arrays(4),
    )


def time_steps() -> st.SearchStrategy[object]:
    """Usual, tiny, huge and invalid time steps."""
    return st.one_of(
        st.sampled_from([1.0 / 30.0, 1e-3, 1.0]),
        st.floats(1e-6, 10.0),
        st.floats(min_value=5e-324, max_value=1e300),
        st.integers(-2, 3),
        st.sampled_from([0.0, -1.0, math.nan, math.inf, True, "0.03", None, np.float32(0.01)]),
    )


def jacobians() -> st.SearchStrategy[object]:
    """(3, 4) Jacobians: the arm's at a random q, random finite ones, singular ones, and bad."""
    return st.one_of(
        q_within().map(lambda q: ARM.frame_jacobian(q, "red")),
        hnp.arrays(np.float64, (3, 4), elements=moderate),
        hnp.arrays(np.float64, (3, 4), elements=st.sampled_from([0.0, 1.0, -1.0, 1e-12])),
        hnp.arrays(np.float64, (3, 4), elements=finite),
        hnp.arrays(np.float64, (3, 4), elements=any_float),
        hnp.arrays(np.float64, (4, 3), elements=moderate),
    )


# -- checks ----------------------------------------------------------------------------------


def assert_clear(error: IvrPinError, *names: str) -> None:
    """An ivr-pin error whose message names one of ``names``."""
    message = str(error)
    assert any(name in message for name in names), f"{names} not named in: {message}"


def assert_command(q: FloatArray, dq: FloatArray, q_now: object, dt: object) -> None:
    """A finite command within the position limits, and joint velocities with no NaN: within
    the velocity limits when the joints were within their position limits, and beyond them
    (the position bound wins) finite unless the way back, |q| / dt, overflows."""
    assert np.isfinite(q).all() and not np.isnan(dq).any(), (q, dq)
    assert (q >= LOWER - TOLERANCE).all() and (q <= UPPER + TOLERANCE).all(), q
    now = np.asarray(q_now, dtype=np.float64)
    if ((now >= LOWER) & (now <= UPPER)).all():
        assert (np.abs(dq) <= SPEED + TOLERANCE).all(), dq
    elif np.abs(now).max() + 4.0 < 1e300 * float(dt):  # type: ignore[arg-type]
        assert np.isfinite(dq).all(), dq


def call_or_clear(call: Callable[[], Any], *names: str) -> Any:
    """``call()``, or None if it raised an ivr-pin error naming one of ``names``."""
    try:
        return call()
    except IvrPinError as error:
        assert_clear(error, *names)
        return None


# -- kinematics ------------------------------------------------------------------------------


@settings(max_examples=300, deadline=None)
@given(q=any_q())
@example(q=np.array([1 + 1j, 0, 0, 0]))
def test_arm_model_gives_finite_kinematics_or_names_q(q: object) -> None:
    for method in (
        lambda: ARM.frame_position(q, "red"),  # type: ignore[arg-type]
        lambda: ARM.frame_jacobian(q, "green"),  # type: ignore[arg-type]
        lambda: np.stack(list(ARM.frame_positions(q).values())),  # type: ignore[arg-type]
        lambda: ARM.frame_kinematics(q, ["red", "blue"])[1],  # type: ignore[arg-type]
    ):
        result = call_or_clear(method, "q")
        if result is not None:
            assert np.isfinite(result).all()


@settings(max_examples=200, deadline=None)
@given(q=any_q())
def test_analytic_kinematics_are_finite_or_name_q(q: object) -> None:
    for function in (analytic.fk, analytic.jacobian, analytic.dh_forward):
        result = call_or_clear(lambda f=function: f(q), "q")  # type: ignore[misc]
        if result is not None:
            assert np.isfinite(result).all()


@settings(max_examples=100, deadline=None)
@given(
    frame=st.one_of(
        st.text(max_size=12),
        st.integers(),
        st.none(),
        st.lists(st.text(max_size=3), max_size=2),
        st.sampled_from(["Red", "red ", ""]),
    )
)
@example(frame=["red"])
def test_an_unknown_frame_is_named(frame: Any) -> None:
    q = np.zeros(4)
    if isinstance(frame, str) and frame in ARM.frame_names:
        return
    for method in (ARM.frame_position, ARM.frame_jacobian):
        with pytest.raises(UnknownFrameError, match="unknown frame"):
            method(q, frame)
    with pytest.raises(UnknownFrameError, match="unknown frame"):
        ARM.frame_kinematics(q, ["red", frame])
    with pytest.raises(UnknownFrameError, match="unknown frame"):
        ARM.frame_id(frame)


# -- controllers -----------------------------------------------------------------------------

targets = st.one_of(
    vectors(3, st.floats(-10.0, 10.0)),
    vectors(3, finite),
    vectors(3, any_float),
    bad_arrays(3),
)


obstacles = st.one_of(
    vectors(3, st.floats(-1e6, 1e6)),
    vectors(3, any_float).filter(lambda v: not np.isfinite(np.asarray(v, dtype=float)).all()),
    bad_arrays(3),
)
"""Box centres: finite up to 1e6 m (farther: the test below), non-finite, bad."""


def test_a_box_absurdly_far_away_does_not_stop_the_tracker() -> None:
    tracker = TargetTracker(ARM, null_space=StackProjector(LIMITS))
    command = tracker.step(LOWER.copy(), np.zeros(3), np.zeros(3), 1 / 30, np.full(3, 5.8e99))
    assert np.isfinite(command.q).all()


@settings(
    max_examples=300,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much],
)
@given(
    steps=st.lists(
        st.tuples(any_q(), targets, targets, time_steps(), st.one_of(st.none(), obstacles)),
        min_size=1,
        max_size=4,
    ),
    variant=st.sampled_from(["none", "projector"]),
)
@example(steps=[(np.zeros(4), np.full(3, 1e300), np.zeros(3), 1.0 / 30.0, None)], variant="none")
@example(steps=[(np.full(4, 1e300), np.zeros(3), np.zeros(3), 5e-324, None)], variant="none")
@example(
    steps=[
        (LOWER.copy(), np.zeros(3), np.zeros(3), 1.0 / 30.0, None),
        (LOWER.copy(), np.zeros(3), np.full(3, 4.5e307), 1.0 / 30.0, None),
    ],
    variant="none",
)
def test_the_tracker_commands_finite_joints_within_limits_or_names_the_argument(
    steps: list[tuple[object, object, object, object, object]], variant: str
) -> None:
    null_space = None if variant == "none" else StackProjector(LIMITS)
    tracker = TargetTracker(ARM, null_space=null_space)
    tracker_step: Any = tracker.step  # called with anything
    for q, target, speed, dt, obstacle in steps:
        before = tracker.last_command
        command = call_or_clear(
            functools.partial(tracker_step, q, target, speed, dt, obstacle),
            "q_estimate",
            "target_position",
            "target_velocity",
            "dt",
            "obstacle",
        )
        if command is None:
            continue
        assert_command(command.q, command.dq, q, dt)
        if command.refused:
            # only for a NaN or an infinity, or estimates so large the task velocity overflows
            # or passes 1e150 m/s (|v| ≤ |ṗ*| + Kp |p* − p| per axis: some input beyond 1e148)
            given = np.concatenate([np.asarray(x, dtype=np.float64) for x in (q, target, speed)])
            huge = min(1e10 / float(dt), 1e148)  # type: ignore[arg-type]
            assert not np.isfinite(given).all() or np.abs(given).max() > huge
            if before is not None:
                np.testing.assert_array_equal(command.q, before.q)
            assert (command.dq == 0).all()


@settings(max_examples=100, deadline=None)
@given(
    start=q_within(),
    bad=non_finite_vectors(4),
    target=vectors(3, st.floats(-8.0, 8.0)),
    refusals=st.integers(1, 3),
)
def test_the_tracker_refuses_a_non_finite_estimate_and_holds_its_last_command(
    start: FloatArray, bad: object, target: object, refusals: int
) -> None:
    tracker = TargetTracker(ARM)
    good = tracker.step(start, target, np.zeros(3), 1.0 / 30.0)  # type: ignore[arg-type]
    for count in range(1, refusals + 1):
        held = tracker.step(bad, target, np.zeros(3), 1.0 / 30.0)  # type: ignore[arg-type]
        assert held.refused and not held.saturated
        np.testing.assert_array_equal(held.q, good.q)
        assert (held.dq == 0).all()
        assert tracker.refusals == count
    again = tracker.step(start, target, np.zeros(3), 1.0 / 30.0)  # type: ignore[arg-type]
    assert not again.refused
    assert_command(again.q, again.dq, start, 1.0 / 30.0)


@settings(max_examples=300, deadline=None)
@given(j=jacobians(), v=targets, q=any_q(), dt=time_steps())
@example(j=np.full((3, 4), 16777216.0), v=np.zeros(3), q=LOWER.copy(), dt=1.0 / 30.0)
@example(j=np.full((3, 4), 1e200), v=np.ones(3), q=np.zeros(4), dt=1.0 / 30.0)
@example(j=np.ones((3, 4)), v=np.array([1j, 0, 0]), q=np.zeros(4), dt=1.0 / 30.0)
@example(j=ARM.frame_jacobian(LOWER, "red"), v=np.full(3, 4.5e307), q=LOWER.copy(), dt=1.0 / 30)
def test_resolved_rate_steps_are_finite_and_within_limits_or_name_the_argument(
    j: object, v: object, q: object, dt: object
) -> None:
    rate = ResolvedRate(LIMITS)
    step = call_or_clear(
        lambda: rate.step(j, v, q, dt),  # type: ignore[arg-type]
        "jacobian",
        "task_velocity",
        "q",
        "dt",
    )
    if step is not None:
        assert_command(step.q, step.dq, q, dt)
        assert 0.0 < step.scale <= 1.0 and math.isfinite(step.damping)


@settings(max_examples=100, deadline=None)
@given(j=hnp.arrays(np.float64, st.tuples(st.integers(0, 5), st.integers(0, 5)), elements=finite))
@example(j=np.array([[1.34078079e154]]))
@example(j=np.array([[np.nan]]))
def test_damped_least_squares_is_finite_for_any_finite_jacobian(j: FloatArray) -> None:
    v = np.ones(j.shape[0])
    dq = call_or_clear(lambda: damped_least_squares(j, v), "jacobian")
    if dq is not None:
        assert dq.shape == (j.shape[1],)
        assert np.isfinite(dq).all()


NULL_SPACE: dict[str, Callable[[], Any]] = {
    "projector": lambda: StackProjector(LIMITS),
    "qp-weighted": lambda: WeightedStackQP(LIMITS),
    "qp-strict": lambda: StrictStackQP(LIMITS),
}
NULL_SPACE_STEPS = st.lists(
    st.tuples(jacobians(), targets, st.one_of(vectors(4, moderate), bad_arrays(4)), any_q()),
    min_size=1,
    max_size=3,
)


@settings(max_examples=150, deadline=None)
@given(steps=NULL_SPACE_STEPS, dt=time_steps())
@example(steps=[(np.full((3, 4), -3.7e7), np.ones(3), np.zeros(4), LOWER.copy())], dt=1.0 / 30)
@example(steps=[(np.full((3, 4), 1e154), np.ones(3), np.zeros(4), LOWER.copy())], dt=1.0 / 30)
def test_projector_steps_are_finite_and_within_limits_or_name_the_argument(
    steps: list[tuple[object, object, object, object]], dt: object
) -> None:
    check_null_space_steps("projector", steps, dt)


QP_JACOBIANS = st.one_of(
    q_within().map(lambda q: ARM.frame_jacobian(q, "red")),
    hnp.arrays(np.float64, (3, 4), elements=moderate),
    hnp.arrays(np.float64, (3, 4), elements=st.sampled_from([0.0, 1.0, -1.0, 1e-12])),
    hnp.arrays(np.float64, (3, 4), elements=any_float).map(
        lambda a: np.where(np.abs(a) > 1e150, np.copysign(1e150, a), a)
    ),
    hnp.arrays(np.float64, (4, 3), elements=moderate),
)
"""jacobians() but for finite entries beyond 1e150, whose squares overflow: the test below."""
QP_STEPS = st.lists(
    st.tuples(QP_JACOBIANS, targets, st.one_of(vectors(4, moderate), bad_arrays(4)), any_q()),
    min_size=1,
    max_size=3,
)


@pytest.mark.parametrize("variant", ["qp-weighted", "qp-strict"])
@settings(max_examples=40, deadline=None)
@given(steps=QP_STEPS, dt=time_steps())
def test_qp_steps_are_finite_and_within_limits_or_name_the_argument(
    variant: str, steps: list[tuple[object, object, object, object]], dt: object
) -> None:
    check_null_space_steps(variant, steps, dt)


@pytest.mark.parametrize("variant", ["qp-weighted", "qp-strict"])
def test_qp_steps_with_rows_too_large_to_square_name_the_rows(variant: str) -> None:
    check_null_space_steps(
        variant, [(np.full((3, 4), 1e160), np.zeros(3), np.zeros(4), LOWER.copy())], 1 / 30
    )


def test_a_level_with_infinities_of_both_signs_is_refused_without_a_warning() -> None:
    with pytest.raises(InputError, match="target"):
        TaskLevel(np.ones((3, 4)), np.array([-np.inf, np.inf, 0.0]))


def check_null_space_steps(
    variant: str, steps: list[tuple[object, object, object, object]], dt: object
) -> None:
    controller: Any = NULL_SPACE[variant]()
    for j, v, dq0, q in steps:
        # the old two-level call: the end effector, then a posture level at q̇₀
        levels = call_or_clear(
            lambda j=j, v=v, dq0=dq0: [TaskLevel(j, v), TaskLevel(np.eye(4), dq0, 0.05)],  # type: ignore[misc]
            "matrix",
            "target",
        )
        if levels is None:
            continue
        step = call_or_clear(
            functools.partial(controller.step, levels, q, dt),
            "columns",
            "rows",
            "q",
            "dt",
        )
        if step is not None:
            assert_command(step.q, step.dq, q, dt)


# -- configuration ---------------------------------------------------------------------------

anything = st.one_of(
    finite,
    any_float,
    st.integers(),
    st.booleans(),
    st.none(),
    st.text(max_size=4),
    st.lists(finite, max_size=4),
    st.tuples(finite, finite, finite),
    st.tuples(any_float, any_float, any_float),
    st.just(np.float64(1.0)),
    st.just(np.array([1.0, 2.0, 3.0])),
)


def build_or_clear(make: Callable[[], Any], *names: str) -> Any:
    try:
        return make()
    except IvrPinError as error:
        assert_clear(error, *names)
        return None


@settings(max_examples=300, deadline=None)
@given(kp=anything, ki=anything, kd=anything, feedforward=anything)
@example(kp=(1.0, 1.0, 1.0), ki=(1.0, 1.0, 1.0), kd=(0.0, 0.0, 0.0), feedforward="1")
@example(kp="123", ki=(1.0, 1.0, 1.0), kd=(0.0, 0.0, 0.0), feedforward=1.0)
def test_pid_gains_are_valid_or_refused(kp: Any, ki: Any, kd: Any, feedforward: Any) -> None:
    gains = build_or_clear(lambda: PIDGains(kp, ki, kd, feedforward), "PIDGains")
    if gains is not None:
        for values in (gains.kp, gains.ki, gains.kd):
            assert len(values) == 3
            assert all(type(x) is float and math.isfinite(x) and x >= 0 for x in values)
        assert math.isfinite(gains.feedforward) and not isinstance(gains.feedforward, str)
        hash(gains)


@settings(max_examples=200, deadline=None)
@given(a=anything, b=anything)
@example(a=1.0, b=1.3407807929942597e154)
@example(a=1.0, b=4.3e-169)
def test_damping_clearance_and_qp_weights_are_valid_or_refused(a: Any, b: Any) -> None:
    damping = build_or_clear(lambda: Damping(a, b), "Damping")
    if damping is not None:
        assert damping.threshold > 0 and damping.max_damping > 0
        # at the singular pose, and at a rank-one Jacobian of large entries
        for j in (ARM.frame_jacobian(np.zeros(4), "red"), np.full((3, 4), 2.2e7)):
            step = ResolvedRate(LIMITS, damping).step(j, np.ones(3), np.zeros(4), 1.0 / 30.0)
            assert_command(step.q, step.dq, np.zeros(4), 1.0 / 30.0)
    clearance = build_or_clear(lambda: ClearanceParameters(a, b), "ClearanceParameters")
    if clearance is not None:
        assert clearance.gain > 0 and math.isfinite(clearance.activation_distance)
    weighted = build_or_clear(lambda: WeightedStackQP(LIMITS, weights=(a, b, 1e-9)), "weights")
    if weighted is not None:
        assert all(w > 0 and math.isfinite(w) for w in weighted.weights)


@settings(max_examples=300, deadline=None)
@given(lower=anything, upper=anything, velocity=anything, continuous=anything)
@example(lower=("a",), upper=(1.0,), velocity=(1.0,), continuous=(False,))
@example(lower=1.0, upper=2.0, velocity=1.0, continuous=False)
def test_joint_limits_are_valid_or_refused(
    lower: Any, upper: Any, velocity: Any, continuous: Any
) -> None:
    limits = build_or_clear(
        lambda: JointLimits(lower, upper, velocity, continuous), "JointLimits", "joint"
    )
    if limits is not None:
        n = len(limits.lower)
        assert len(limits.upper) == len(limits.velocity) == len(limits.continuous) == n
        for j in range(n):
            assert limits.lower[j] < limits.upper[j] and limits.velocity[j] > 0
        ResolvedRate(limits)
