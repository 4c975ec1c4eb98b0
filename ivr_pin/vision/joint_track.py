"""What every joint-angle estimator of the arm keeps from frame to frame: the joints' filters,
the drive's replica and the joint limits.

:class:`JointTrack` predicts the joints at a frame (from their filters, or where a command has
taken them: the drive's reference when the caller gives a ``drive``) and turns a fit's Jacobian
into the fit's covariance and each joint's sensitivity. The sphere fit of the coloured arm
(:class:`~ivr_pin.vision.joint_state.JointStateEstimator`) and the silhouette fit of the
black arm (:class:`~ivr_pin.vision.silhouette_joint_state.SilhouetteJointEstimator`) are both
built on it. Angles in radians, times in seconds.
"""

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from ivr_pin.drive import DriveProfile, DriveReplica
from ivr_pin.errors import InputError
from ivr_pin.joint_vectors import FloatArray, as_joint_vector
from ivr_pin.model import ArmModel
from ivr_pin.vision.angle_filter import DampedRateFilter

COLD_ANGLE_STD = 10.0
"""The prior's standard deviation (rad) on a cold fit's starts: guesses, not beliefs, so they
hardly pull (0.03 px/rad at σ_px = 0.3 px)."""

COMMAND_STD = 0.003
"""rad: how far a servo can be from a small command a frame later (in the closed loop, 3e-4 to
3e-3 rad RMS by joint, servo lag included): the least spread of the prediction at a command."""

COMMAND_LAG = 0.3
"""How far a servo can be off its prediction a frame later, as a share of the prediction's move
over the frame (rad): with a drive, of its reference's move (measured in the closed loop, the
arm off its reference by 0.06 of that move typically, 0.1–0.8 at the 95th percentile, joint 2
the worst, off most where a joint meets its end stop); without one, of the step from the last
estimate to the command (0.14 typically, 0.3 at the 95th percentile). It widens the
prediction for large moves."""

FRAME_INTERVAL = 1 / 30
"""Seconds between frames that :meth:`JointStateEstimator.update` assumes when given no time
(the World's camera rate)."""


@dataclass(frozen=True, eq=False)
class JointFit:
    """One fit of the joint angles (the estimators' working record).

    Attributes:
        q: (nq,) the fitted angles, rad.
        cost: the squared norm of the residuals there.
        residual: the residuals at q: the observations' rows, then the prior's.
        jacobian: their Jacobian at q.
        iterations: Levenberg–Marquardt steps taken.
        converged: whether the steps became negligible.
        held: joint 1 was held at its prediction.
        sensitivities: σᵢ at q (per joint, the observations' units per rad), once worked out.
    """

    q: FloatArray
    cost: float
    residual: FloatArray  # at q, the pixels' rows then the prior's
    jacobian: FloatArray
    iterations: int
    converged: bool
    held: bool = False  # joint 1 was held at its prediction
    sensitivities: FloatArray | None = None  # σᵢ at q (px/rad), when already worked out

    def reprojection_rms(self, observations: int) -> float:
        """RMS over the observations of the pixel distance to the spheres' images, px."""
        pixels = self.residual[: 2 * observations]
        return math.sqrt(float(pixels @ pixels) / observations)


class JointTrack:
    """The state a joint-angle estimator carries between frames (see the module).

    Args:
        arm: the robot model (its joint limits).
        initial: the first warm start, rad (default zeros); None for no idea of the pose.
        pixel_noise_px: σ of one observation, in the observations' units: what weighs the
            filters' predictions against them.
        joint_filter: the joints' filters (default :class:`DampedRateFilter`'s defaults).
        drive: the arm's drive, when the caller passes commands (see :meth:`expected_pose`).

    Raises:
        InputError: a bad ``pixel_noise_px``, ``joint_filter`` or ``drive``, or an ``initial``
            outside the limits.
    """

    def __init__(
        self,
        arm: ArmModel,
        *,
        initial: npt.ArrayLike | None,
        pixel_noise_px: float,
        joint_filter: DampedRateFilter | None,
        drive: DriveProfile | None,
    ) -> None:
        self.arm = arm
        if not (math.isfinite(pixel_noise_px) and pixel_noise_px > 0):
            raise InputError(f"pixel_noise_px must be a finite number > 0; got {pixel_noise_px!r}")
        self.pixel_noise_px = float(pixel_noise_px)
        if joint_filter is None:
            joint_filter = DampedRateFilter()
        elif not isinstance(joint_filter, DampedRateFilter):
            raise InputError(f"joint_filter must be a DampedRateFilter; got {joint_filter!r}")
        self.joint_filter = joint_filter
        self._t: float | None = None
        self._prior_cache: tuple[FloatArray, FloatArray, FloatArray] | None = None
        self._cold = initial is None  # no idea of the pose: the first fit looks around
        self._lower = np.array(arm.lower, dtype=np.float64)
        self._upper = np.array(arm.upper, dtype=np.float64)
        self._eye = np.eye(arm.nq)
        self._initial = self._checked_q(np.zeros(arm.nq) if initial is None else initial, "initial")
        self._q = self._initial.copy()
        self.joint_filter.reset(self._q, angle_std=COLD_ANGLE_STD if self._cold else None)
        if drive is not None and drive.velocity_limit.shape != (arm.nq,):
            raise InputError(
                f"drive has {drive.velocity_limit.shape[0]} joints; the model has {arm.nq}"
            )
        self._replica = None if drive is None else DriveReplica(drive, self._q)
        # the last expected_pose: its time, command, pose and the drive's move to it
        self._expected: tuple[float | None, FloatArray, FloatArray, FloatArray] | None = None

    @property
    def cold(self) -> bool:
        """Whether the estimator has no idea of the pose yet (reset without one, not updated
        since)."""
        return self._cold

    @property
    def q(self) -> FloatArray:
        """The current estimate (the next warm start), (4,) rad; a copy."""
        return self._q.copy()

    def reset(self, q: npt.ArrayLike | None = None) -> None:
        """Forget the track: the next :meth:`update` starts from ``q`` (default: ``initial``).

        Raises:
            InputError: ``q`` of the wrong shape, not finite, or outside the joint limits.
        """
        self._q = self._initial.copy() if q is None else self._checked_q(q, "q")
        self._cold = q is None
        self._t = None
        self.joint_filter.reset(self._q, angle_std=COLD_ANGLE_STD if self._cold else None)
        self._restart_drive(self._q)

    def expected_pose(self, q_command: npt.ArrayLike, t: float | None = None) -> FloatArray:
        """Where the joints are at ``t`` (s) having followed ``q_command`` (rad) since the last
        frame: the drive's reference (given a ``drive``), else the command; inside the limits.

        The drive's replica moves once per frame: asked again for the same ``t`` and command
        (as :meth:`update` does after the perception's look ahead), it answers the same;
        without a ``t`` every call is a new frame, :data:`FRAME_INTERVAL` on.

        Raises:
            InputError: a ``q_command`` that is not a finite (nq,) array, or a ``t`` that is
                not finite.
        """
        if t is not None and not math.isfinite(t):
            raise InputError(f"t must be a finite time, s; got {t!r}")
        command = self._project(as_joint_vector(q_command, self.arm.nq, "q_command"))
        if self._replica is None:
            return command
        cached = self._expected
        if t is None or cached is None or cached[0] != t or not np.array_equal(cached[1], command):
            interval = FRAME_INTERVAL if t is None or self._t is None else t - self._t
            before = self._replica.position
            pose = self._project(self._replica.follow(command, interval))
            cached = self._expected = (t, command, pose, np.abs(pose - before))
        return cached[2].copy()

    def _at_command(
        self, command: FloatArray, t: float | None, previous: FloatArray
    ) -> tuple[FloatArray, FloatArray]:
        """The prediction at a command and its spread (rad), from the last frame's time."""
        towards = self.expected_pose(command, t)
        # the drive's own move over the frame, else the step from the last estimate
        moved = (
            np.abs(towards - previous)
            if self._replica is None or self._expected is None
            else self._expected[3]
        )
        return towards, np.hypot(COMMAND_STD, COMMAND_LAG * moved)

    def _restart_drive(self, q: FloatArray) -> None:
        """The drive's replica standing still at ``q`` (a reset, a cold start's first fit)."""
        if self._replica is not None:
            self._replica.reset(q)
        self._expected = None

    def _accept(self, fit: JointFit, sensitivities: FloatArray, cold: bool) -> FloatArray:
        """Take ``fit`` as this frame's estimate: the filters corrected with what the
        observations added (variances σ²/σᵢ², joint 1 none where it was held), the fit the
        next warm start, the drive's replica started there after a cold start (its reference
        was never known); returns the fit's covariance (:meth:`_covariance`)."""
        with np.errstate(divide="ignore"):
            variances = (self.pixel_noise_px / sensitivities) ** 2
        if fit.held:
            variances[0] = math.inf  # joint 1 coasts on its prediction
        covariance = self._covariance(fit)
        self.joint_filter.correct_to(fit.q, variances)
        self._q = fit.q
        self._cold = False
        if cold:
            self._restart_drive(fit.q)
        return covariance

    def _covariance(self, fit: JointFit) -> FloatArray:
        """The fit's covariance σ_px² (JᵀJ)⁻¹, rad², over every residual (pixels and prior);
        joint 1 its prediction's variance alone where it was held."""
        normal = fit.jacobian.T @ fit.jacobian
        ridge = 1e-12 * max(float(np.trace(normal)), 1e-12)
        inverse = np.asarray(np.linalg.inv(normal + ridge * self._eye), dtype=np.float64)
        covariance: FloatArray = self.pixel_noise_px**2 * inverse
        if fit.held:
            covariance[0, :] = covariance[:, 0] = 0.0
            covariance[0, 0] = float(self.joint_filter.angle_variance[0])
        return covariance

    def _checked_q(self, q: npt.ArrayLike, name: str) -> FloatArray:
        vector = as_joint_vector(np.array(q, dtype=np.float64), self.arm.nq, name).copy()
        if np.any(vector < self._lower) or np.any(vector > self._upper):
            raise InputError(
                f"{name} must lie within the joint limits [{self._lower.tolist()}, "
                f"{self._upper.tolist()}] rad; got {vector.tolist()}"
            )
        return vector

    def _prior(self) -> tuple[FloatArray, FloatArray, FloatArray]:
        """The prior's weights σ_px/√P (nq,) px/rad, centre (nq,) rad (the predictions) and
        Jacobian rows diag(weights) (nq, nq); made once per prediction (``_prior_cache`` is
        cleared whenever the filters change)."""
        if self._prior_cache is None:
            joints = self.joint_filter
            weights = self.pixel_noise_px / np.sqrt(joints.angle_variance)
            self._prior_cache = (weights, joints.angle.copy(), np.diag(weights))
        return self._prior_cache

    def _project(self, q: FloatArray) -> FloatArray:
        """``q`` clipped into the limits."""
        inside: FloatArray = np.minimum(np.maximum(q, self._lower), self._upper)
        return inside

    def _sensitivities(self, jacobian: FloatArray) -> FloatArray:
        r"""σᵢ, px/rad, per joint: the part of joint i's column the others can't explain.

        :math:`\sigma_i = \lVert (I - J_o J_o^{+})\,j_i \rVert`, the square root of the
        Schur complement of the others in :math:`J^T J`, is :math:`1/\sqrt{[(J^T J)^{-1}]_{ii}}`;
        a tiny ridge keeps the inverse finite where some σᵢ is zero.
        """
        normal = jacobian.T @ jacobian
        ridge = 1e-12 * max(float(np.trace(normal)), 1e-12)
        inverse = np.linalg.inv(normal + ridge * self._eye)
        sensitivities: FloatArray = 1.0 / np.sqrt(np.maximum(inverse.diagonal(), 1e-300))
        return sensitivities
