r"""The closed loop: the end effector tracks the orange sphere from the two camera images alone.

Each camera frame (:data:`CAMERA_RATE`): the World renders both views → :class:`Perception`
estimates the joints and the targets → :class:`~ivr_pin.control.TargetTracker` turns the
estimated joints and the filtered sphere (position and velocity) into a joint position command →
the World's servos follow it over the next frame, the physics stepping at 500 Hz. Perception is
told the command the arm was following: its joint filters predict the arm there rather than on a
smooth path (a controller's 30 Hz velocity steps are jerks that no smooth-motion model foresees).
Perception replays the servos' reference from the commands (:class:`~ivr_pin.drive.DriveReplica`),
and the controller builds each command on that reference rather than on the estimate of an arm
that lags it (:meth:`~ivr_pin.control.TargetTracker.step`).
The controller never reads ground truth; ``state_feedback=True`` swaps in the true joint angles
(the targets still come from the cameras), only to compare. Ground truth is read for scoring.

Null space. With ``variant`` one of :data:`~ivr_pin.control.variants.VARIANTS` other than
``none``, the controller also keeps the green joint away from the box's estimate in the spare
degree of freedom.

:func:`start_loop` puts the arm at its start and makes perception and the controller;
:func:`closed_loop` then runs the loop a frame at a time, yielding a :class:`LoopFrame` each.
:func:`~ivr_pin.runs.track.run_tracking` logs a run of it (:mod:`ivr_pin.runs.tracking_log`),
:func:`~ivr_pin.runs.soak.run_soak` streams through a long one.
"""

import dataclasses
import time
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from ivr_pin.camera import CameraModel
from ivr_pin.camera_file import matching_cameras
from ivr_pin.control import JointCommand, JointLimits, PIDGains, TargetTracker
from ivr_pin.control.variants import null_space_controller
from ivr_pin.faults import Delivery, FaultInjector
from ivr_pin.ground_truth import GroundTruth
from ivr_pin.joint_vectors import FloatArray
from ivr_pin.sim import World
from ivr_pin.vision.perception import Estimate, Image, Perception

CAMERA_RATE = 30.0
"""Camera frames (and control steps) per second, Hz."""

GIMBAL_STOP_MARGIN_RAD = 0.02
"""rad: how far from its stops at ±π/2 the stack controllers keep joint 2 (:func:`stack_limits`).
Those stops are the gimbal lock, where joints 1 and 3 turn about one line: an arm on one there
can have its end effector's wanted direction reachable only by joint 2 going on past the stop,
while the lock's one null direction (joint 1 against joint 3) leaves joint 2 where it is, a
stall no lower level can leave (a soak's strict QP stopped that way 0.24 m from a target it
reaches with |q2| ≤ 1.1 rad). 0.02 rad off the lock joints 1 and 3 are apart enough to move the
end effector there; 0.1 rad cost joint-limits, whose sphere needs |q2| near π/2, 5 cm."""

FrameFault = Callable[[float, dict[str, Image]], Delivery]
"""Spoils a frame pair: (time s, the rendered images by camera) → what perception gets, the
images (``None`` for a dropped view) and when each was taken. A
:class:`~ivr_pin.faults.FaultInjector` is one."""


@dataclass(frozen=True, eq=False)
class LoopFrame:
    """One camera frame of the closed loop: what was seen, made of it, and commanded.

    Attributes:
        images: the rendered views, by camera.
        seen: the views as perception got them (spoilt by a fault; ``None``: dropped).
        faults: the kinds of a :class:`~ivr_pin.faults.FaultInjector`'s faults active.
        estimate: perception's estimate.
        truth: the World's truth when the frame was taken (for scoring only).
        command: the controller's command, which the servos then follow for a frame.
        step_us: the controller's step, µs of wall time.
        vision_ms: perception of the frame pair, ms of wall time.
    """

    images: dict[str, Image]
    seen: Mapping[str, Image | None]
    faults: tuple[str, ...]
    estimate: Estimate
    truth: GroundTruth
    command: JointCommand
    step_us: float
    vision_ms: float


def closed_loop(
    world: World,
    perception: Perception,
    tracker: TargetTracker,
    frames: int,
    state_feedback: bool = False,
    fault: FrameFault | None = None,
) -> Iterator[LoopFrame]:
    """The loop of :func:`~ivr_pin.runs.track.run_tracking`, a frame at a time, from the
    World's present state.

    Each frame: render, spoil (``fault``), perceive (told the last command), step the
    controller (on the estimated joints, or the true ones with ``state_feedback``), yield, and
    then let the servos follow the command for a frame (``1 / CAMERA_RATE`` s). Nothing is
    kept: a long run (``ivr-pin soak``) streams through it in constant memory.

    ``step_us`` times the controller's step as the loop runs it (once a frame, between
    rendering and vision), not in a tight loop as ``ivr-pin bench`` does.
    """
    dt = 1.0 / CAMERA_RATE
    q_command: FloatArray | None = None  # none before the first step
    for _ in range(frames):
        images = world.render()
        seen: Mapping[str, Image | None] = images
        taken: Mapping[str, float] | None = None  # all taken now
        if fault is not None:
            delivery = fault(world.t, images)
            seen, taken = delivery.images, delivery.taken
        faults = fault.active(world.t) if isinstance(fault, FaultInjector) else ()
        began = time.perf_counter()
        estimate = perception.perceive(seen, world.t, q_command, taken=taken)
        vision_ms = (time.perf_counter() - began) * 1e3
        truth = world.truth()
        q_control = truth.q if state_feedback else estimate.q
        # where the servos' reference stands (replayed from the commands): the command's base
        reference = (
            None if q_command is None else perception.joint_state.expected_pose(q_command, world.t)
        )
        began = time.perf_counter_ns()
        command = tracker.step(
            q_control,
            estimate.sphere.position,
            estimate.sphere.velocity,
            dt,
            obstacle=estimate.box.position,
            obstacle_velocity=estimate.box.velocity,
            q_reference=reference,
            target_acceleration=estimate.sphere.acceleration,
        )
        step_us = (time.perf_counter_ns() - began) / 1e3
        yield LoopFrame(images, seen, faults, estimate, truth, command, step_us, vision_ms)
        world.step(command.q, dt)
        q_command = command.q


def stack_limits(urdf: JointLimits, acceleration: npt.ArrayLike) -> JointLimits:
    """The limits the loop's stack controllers run on: the URDF's, with joint 2 kept
    :data:`GIMBAL_STOP_MARGIN_RAD` from its stops, and the drive's ``acceleration`` (rad/s², one
    per joint), to which the QPs keep each step (:mod:`ivr_pin.control.limits`). ``none``'s
    damped least squares keeps the URDF's.

    Raises:
        InputError: an acceleration that is not one finite number > 0 per joint.
    """
    lower, upper = list(urdf.lower), list(urdf.upper)
    lower[1] += GIMBAL_STOP_MARGIN_RAD
    upper[1] -= GIMBAL_STOP_MARGIN_RAD
    return dataclasses.replace(
        urdf,
        lower=tuple(lower),
        upper=tuple(upper),
        acceleration=tuple(float(a) for a in np.asarray(acceleration, dtype=np.float64)),
    )


def start_loop(
    world: World,
    q0: FloatArray | None = None,
    gains: PIDGains | None = None,
    variant: str = "none",
    cameras: Mapping[str, CameraModel] | None = None,
) -> tuple[Perception, TargetTracker]:
    """Put the arm at ``q0`` (rad; default q = 0) and make the loop's perception and
    controller, both told that pose, ready for :func:`closed_loop`. Perception is given
    ``cameras`` (calibrated models, checked by :func:`~ivr_pin.camera_file.matching_cameras`)
    or, by default, the world's true ones.

    Raises:
        InputError: an unknown ``variant``.
    """
    limits = stack_limits(JointLimits.from_arm(world.arm), world.drive.acceleration_limit)
    null_space = null_space_controller(variant, limits)
    start = np.zeros(world.arm.nq) if q0 is None else np.asarray(q0, dtype=np.float64)
    world.reset(start)
    models = (
        world.camera_models() if cameras is None else matching_cameras(cameras, world.resolutions)
    )
    perception = Perception(models, world.arm, drive=world.drive)
    perception.reset(start)
    tracker = TargetTracker(world.arm, gains, null_space=null_space)
    tracker.reset(start)
    return perception, tracker
