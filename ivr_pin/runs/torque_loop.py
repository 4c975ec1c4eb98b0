r"""The closed loop at torque level: encoders at the physics rate, cameras at 30 Hz for the targets.

Each camera frame (:data:`~ivr_pin.runs.loop.CAMERA_RATE`) the World renders both views and
:class:`~ivr_pin.vision.perception.Perception` estimates the targets (and the joints). Then,
every physics step (2 ms) until the next frame, the joints' state is read — from the arm's
encoders (:class:`~ivr_pin.sim.JointEncoders`), or, with ``joint_source="cameras"``, from the
last camera estimate carried forward at the velocity of the last two — the sphere's and the
box's filters predict where the targets are now, the
:class:`~ivr_pin.control.torque_tracker.TorqueTracker` computes the torques, and the World
applies them for the step (:meth:`~ivr_pin.sim.World.apply_torque`).

Perception is told the encoders' angles as the pose the arm is in (``q_command``), so its joint
fit and its occlusion predictions start there. The controller never reads ground truth; ground
truth is read for scoring.
"""

import time
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
import numpy.typing as npt

from ivr_pin.control.operational_space import TorqueCommand
from ivr_pin.errors import InputError
from ivr_pin.ground_truth import GroundTruth
from ivr_pin.joint_vectors import FloatArray
from ivr_pin.runs.loop import CAMERA_RATE, FrameFault
from ivr_pin.sim import JointEncoders, World
from ivr_pin.vision.perception import Estimate, Image, Perception

JOINT_SOURCES: tuple[str, ...] = ("encoders", "cameras")
"""Where the torque loop's controller takes the joints' state from."""


class TorqueController(Protocol):
    """What the torque loop drives the arm with: a
    :class:`~ivr_pin.control.torque_tracker.TorqueTracker`, or the anchor's
    :class:`~ivr_pin.runs.placo_tracker.PlacoTracker`."""

    @property
    def frame(self) -> str:
        """The end-effector frame."""
        ...

    def step(
        self,
        q: npt.ArrayLike,
        v: npt.ArrayLike,
        target: npt.ArrayLike,
        target_velocity: npt.ArrayLike | None = None,
        target_acceleration: npt.ArrayLike | None = None,
        obstacle: npt.ArrayLike | None = None,
        obstacle_velocity: npt.ArrayLike | None = None,
    ) -> TorqueCommand:
        """The torques for the state and the targets (see ``TorqueTracker.step``)."""
        ...


@dataclass(frozen=True, eq=False)
class TorqueFrame:
    """One camera frame of the torque loop and the physics steps that followed it.

    Attributes:
        estimate: perception's estimate of the frame.
        truth: the World's truth when the frame was taken (scoring only).
        command: the controller's last command of the frame's steps.
        q_control: ``(n,)`` rad, the joints as the controller saw them at the frame.
        torque_rms: ``(n,)`` N m, each joint's RMS torque over the frame's steps.
        torque_peak: ``(n,)`` N m, each joint's largest torque applied (after clipping: a
            torque the controller asked beyond the effort limit counts in ``saturated_steps``).
        saturated_steps: steps of the frame with a torque at its effort limit.
        energy: J, :math:`\\sum |\\tau \\cdot \\dot q|\\,h` over the frame's steps.
        secondary_acceleration: m/s², the largest end-effector acceleration the secondary
            torque caused over the frame's steps (NaN for a controller that does not tell).
        steps: physics steps in the frame.
        step_us: the controller's median step over the frame, µs.
        vision_ms: perception of the frame pair, ms.
        seen: the views as perception got them (spoilt by a fault; ``None``: dropped).
    """

    estimate: Estimate
    truth: GroundTruth
    command: TorqueCommand
    q_control: FloatArray
    torque_rms: FloatArray
    torque_peak: FloatArray
    saturated_steps: int
    energy: float
    secondary_acceleration: float
    steps: int
    step_us: float
    vision_ms: float
    seen: Mapping[str, Image | None] = field(default_factory=dict, repr=False)


def torque_closed_loop(
    world: World,
    perception: Perception,
    tracker: TorqueController,
    frames: int,
    encoders: JointEncoders | None = None,
    joint_source: str = "encoders",
    fault: FrameFault | None = None,
) -> Iterator[TorqueFrame]:
    """Run the torque loop for ``frames`` camera frames from the World's present state.

    Args:
        world: a torque-driven World (``actuation="torque"``).
        perception: the vision pipeline (reset to the arm's start).
        tracker: the torque-level controller.
        frames: camera frames to run.
        encoders: the arm's encoders; ``None`` makes noiseless ones.
        joint_source: one of :data:`JOINT_SOURCES`.
        fault: spoils each frame pair on its way to perception.

    Raises:
        InputError: an unknown joint source, a servo-driven World.
    """
    if joint_source not in JOINT_SOURCES:
        raise InputError(
            f"unknown joint source {joint_source!r}; the sources are {', '.join(JOINT_SOURCES)}"
        )
    if world.actuation != "torque":
        raise InputError('the torque loop needs a World with actuation="torque"')
    encoders = JointEncoders(world) if encoders is None else encoders
    h = world.timestep
    frame_dt = 1.0 / CAMERA_RATE
    last_camera: tuple[float, FloatArray] | None = None
    camera_velocity = np.zeros(world.arm.nq)
    end = world.t
    for _ in range(frames):
        images = world.render()
        seen: Mapping[str, Image | None] = images
        taken: Mapping[str, float] | None = None  # all taken now
        if fault is not None:
            delivery = fault(world.t, images)
            seen, taken = delivery.images, delivery.taken
        reading = encoders.read()
        began = time.perf_counter()
        estimate = perception.perceive(seen, world.t, reading.q, taken=taken)
        vision_ms = (time.perf_counter() - began) * 1e3
        truth = world.truth()
        frame_time = world.t
        if joint_source == "cameras":
            if last_camera is not None and frame_time > last_camera[0]:
                camera_velocity = (estimate.q - last_camera[1]) / (frame_time - last_camera[0])
            last_camera = (frame_time, estimate.q.copy())
        end += frame_dt
        steps = max(1, round((end - world.t) / h))
        squares = np.zeros(world.arm.nq)
        peak = np.zeros(world.arm.nq)
        saturated = 0
        energy = 0.0
        leaks = []
        times = []
        q_control = reading.q if joint_source == "encoders" else estimate.q
        command: TorqueCommand | None = None
        box_velocity = estimate.box.velocity
        for step in range(steps):
            now = world.t
            if joint_source == "encoders":
                reading = encoders.read() if step else reading
                q, v = reading.q, reading.v
            else:
                q = estimate.q + camera_velocity * (now - frame_time)
                v = camera_velocity
            if step == 0:
                q_control = q
            sphere, sphere_velocity, sphere_acceleration = perception.sphere_filter.predict_motion(
                now
            )
            box = perception.box_filter.predict(now)
            began_ns = time.perf_counter_ns()
            if np.isfinite(sphere).all():
                command = tracker.step(
                    q, v, sphere, sphere_velocity, sphere_acceleration, box, box_velocity
                )
            else:  # no sphere yet: hold the present position
                command = tracker.step(q, v, world.arm.frame_position(q, tracker.frame))
            times.append(perf_us(began_ns))
            tau = command.tau
            world.apply_torque(tau)
            squares += tau * tau
            peak = np.maximum(peak, np.abs(tau))
            saturated += int(command.saturated)
            energy += abs(float(tau @ world.joint_velocity)) * h
            leaks.append(float(np.linalg.norm(command.secondary_acceleration)))
        assert command is not None
        yield TorqueFrame(
            estimate=estimate,
            truth=truth,
            command=command,
            q_control=np.array(q_control, dtype=np.float64),
            torque_rms=np.sqrt(squares / steps),
            torque_peak=peak,
            saturated_steps=saturated,
            energy=energy,
            secondary_acceleration=float(np.max(leaks)),  # NaN where not measured
            steps=steps,
            step_us=float(np.median(times)),
            vision_ms=vision_ms,
            seen=seen,
        )


def perf_us(began_ns: int) -> float:
    """µs of wall time since ``began_ns`` (``time.perf_counter_ns``)."""
    return (time.perf_counter_ns() - began_ns) / 1e3
