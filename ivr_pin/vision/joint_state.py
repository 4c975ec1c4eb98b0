r"""Joint angles from the joint spheres: the robot model fitted to every visible sphere's pixel.

:class:`JointStateEstimator` fits all four joint angles to the sphere pixels of every camera at
once. With :math:`p_s(q)` the centre of sphere :math:`s` (``ArmModel.frame_positions``) and
:math:`\pi_c` the pinhole projection of camera :math:`c`, the fit minimises the stacked
reprojection error

.. math::  E(q) = \sum_{(c, s)\ \text{visible}} \lVert \pi_c(p_s(q)) - x_{cs} \rVert^2 \quad (px^2)

by Levenberg–Marquardt, each step projected into the joint limits, with the Jacobian

.. math::  \frac{\partial r_{cs}}{\partial q} = \frac{\partial \pi_c}{\partial X}\,J_s(q),
    \qquad \frac{\partial \pi}{\partial X} = \frac{1}{h_3}\left(P_{1:2,\,1:3}
    - \pi\,P_{3,\,1:3}\right),\quad h = P\,[X; 1],

where :math:`J_s = \partial p_s / \partial q` is the model's analytic frame Jacobian (m/rad).

Two properties of the arm's geometry shape the fit (positions in the base frame, chain
:math:`p = R_z(q_1)[0, 0, 2.5] + R_z(q_1) R_x(q_2) R_y(q_3)[0, 0, 3.5] + \ldots R_x(q_4)[0, 0, 3]`):

* **Mirror twin.** :math:`R_z(\pi) R_x(-a) = R_x(a) R_z(\pi)` (and likewise for :math:`R_y`),
  and :math:`R_z(\pi)` leaves the links' direction :math:`e_z` alone, so
  :math:`(q_1 \pm \pi, -q_2, -q_3, -q_4)` puts every sphere exactly where :math:`q` does. Every
  pose has this twin inside the joint limits (q₁ spans a whole turn, the others are symmetric),
  and no image of the spheres can tell them apart: the fit stays on the warm start's branch.
  Joint 1 spans exactly one turn, [−π, π], with end stops: q₁ = π and −π are one pose, which
  the images cannot tell apart, but the joint cannot pass from one to the other, so the fit
  keeps to the limits like every joint (the track tells the sides apart; wrapping the estimate
  round would send a controller the long way round).
* **Joint 1 weak or unobservable.** Green's direction has two degrees of freedom and joints
  1–3 three: a roll about the blue→green link moves green nowhere, and shows only through red,
  by :math:`3 \sin q_4` m. So whenever links 2 and 3 line up (q₄ ≈ 0; the upright arm
  q₂ = q₃ = q₄ = 0 is the extreme, where joint 1 moves nothing at all) q₁ trades off against
  q₂ and q₃. At q₂ = ±π/2 the chain is in gimbal lock,
  :math:`R_x(\pm\pi/2) R_y(q_3) = R_z(\pm q_3) R_x(\pm\pi/2)`, so only q₁ ± q₃ shows, and with
  red hidden q₁ is lost too. In all of these the part of the Jacobian's q₁ column that the other
  columns cannot explain, σ₁ (px/rad; 1/σ₁ is how far one pixel of error moves q₁), falls
  towards zero. There the estimator leans on its motion model: each joint's Kalman filter
  predicts it from its rate, and below a threshold q₁ is held at that prediction (it keeps
  moving, at a decaying rate) and ``joint1_observable=False`` says so, instead of letting pixel
  noise swing it, unless holding it leaves the pixels clearly worse explained (then the data
  did move joint 1).

The 2020 report's geometric method, kept as the baseline, is
:func:`~ivr_pin.vision.link_angles.joint_angles_arctan2`.
"""

import copy
import dataclasses
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from ivr_pin.camera import CameraModel
from ivr_pin.drive import DriveProfile
from ivr_pin.errors import InputError
from ivr_pin.joint_vectors import FloatArray, as_joint_vector
from ivr_pin.model import JOINT_SPHERES, ArmModel
from ivr_pin.vision.angle_filter import DampedRateFilter
from ivr_pin.vision.joint_track import (
    COLD_ANGLE_STD,
    FRAME_INTERVAL,
    JointFit,
    JointTrack,
)
from ivr_pin.vision.levenberg_marquardt import projected_levenberg_marquardt
from ivr_pin.vision.link_angles import pose_from_links
from ivr_pin.vision.sphere_pixels import Observations, PixelStacker, StackedPixels
from ivr_pin.vision.triangulation import triangulate_dlt

COLD_START_RMS_PX = 0.2
"""After a reset without a pose, a first fit that leaves more than this RMS (px) is tried again
from starts across the range, and the best kept."""
GATE_MODEL_PX = 0.7
"""px: the model's own error in a sphere's predicted pixel beyond the pixel noise (the servos'
lag behind a command, the prediction's linearisation), added to the outlier gate's spread."""
GATE_CHI2 = 20.0
r"""The outlier gate's bound on :math:`r_i^T S_i^{-1} r_i` (χ² with 2 degrees of freedom: a
consistent pixel passes it with probability :math:`1 - e^{-10} pprox 0.99995`)."""
GATE_PRIOR_STD = 0.05
"""rad: the gate runs only where every prediction is this sure; a looser prediction's pixels
are not where its linearisation says (0.2 rad off moves a sphere's image by pixels across its
Jacobian's columns), and the gate would throw out good ones (after a reset, for one)."""
RESIDUAL_GATE_PX = 3.0
"""px: after the fit, a pixel left this far from its sphere's fitted image (10 σ_px) while the
others, refitted without it, all come within this, is an outlier (see
:class:`JointStateEstimator`)."""
MAX_REJECTED = 2
"""The most pixels the residual gate leaves out in one frame."""


@dataclass(frozen=True, eq=False)
class JointStateEstimate:
    r"""One frame's fit of the joint angles to the sphere blobs.

    Attributes:
        q: (4,) joint angles, rad, inside the joint limits.
        reprojection_rms_px: RMS over the observations of the distance between each observed
            sphere pixel and the fitted sphere's projection, px (NaN with no observations).
        iterations: Levenberg–Marquardt steps taken, over every pass (the refit holding joint 1
            and the restart from the closed-form pose count too).
        observations: how many (camera, sphere) pixels the fit used.
        joint1_observable: False when the visible spheres hardly determine joint 1 (the arm
            near upright, links 2 and 3 in line, q₂ near ±π/2, or red hidden): q[0] is then
            its filter's prediction.
        converged: the steps shrank below the tolerance within the iteration budget. False when
            there was nothing to fit (no observation of a moving sphere): q is then the
            previous estimate unchanged.
        covariance: (4, 4) rad², how sure the fit is: :math:`\sigma_{px}^2 (J^T J)^{-1}` with
            J the Jacobian of every residual at q, the pixels' and the prior's (the
            linearised posterior of the MAP fit); where joint 1 was held, its row and column
            are its prediction's variance alone; with nothing fitted, the filters' variances.
        rejected: the (camera, sphere) pairs the outlier gate left out (see
            :class:`JointStateEstimator`).
    """

    q: FloatArray
    reprojection_rms_px: float
    iterations: int
    observations: int
    joint1_observable: bool
    converged: bool
    covariance: FloatArray = dataclasses.field(
        default_factory=lambda: np.full((4, 4), np.nan), repr=False
    )
    rejected: tuple[tuple[str, str], ...] = ()

    @property
    def std(self) -> FloatArray:
        """(4,) rad: each joint's standard deviation, from :attr:`covariance`."""
        std: FloatArray = np.sqrt(np.diagonal(self.covariance))
        return std


class JointStateEstimator(JointTrack):
    r"""Frame-by-frame fit of the joint angles to the sphere pixels of all cameras.

    Each :meth:`update` starts from the predicted pose (the warm start) and runs
    Levenberg–Marquardt (Nielsen's damping schedule) on the stacked reprojection residuals; a
    step that would leave the joint limits is projected back (joints at a limit whose step
    points outwards are held for that step).
    Observations of spheres the joints cannot move (yellow, and blue on the base axis) add
    constant residuals: they count in the RMS but cannot change q.

    Joint 1's observability is the norm of the part of its Jacobian column (px/rad) that the
    other joints' columns cannot reproduce, :math:`\sigma_1 = \lVert (I - J_o J_o^{+})\,j_1
    \rVert`: its inverse is how far one pixel of error could move q₁ (rad/px), and
    :math:`\sigma_{px}^2/\sigma_1^2` is the variance of q₁ that the pixels alone leave
    (likewise σᵢ for every joint: :math:`\sigma_i^{-2} = [(J^T J)^{-1}]_{ii}`). So every joint is
    also tracked over time, by a :class:`~ivr_pin.vision.angle_filter.DampedRateFilter` (a
    Kalman filter of each angle and its rate, the rate decaying with time constant τ): each
    frame's fit adds the residuals :math:`(\sigma_{px}/\sqrt{P_i})\,(q_i - \hat q_i)` for the
    filters' predictions :math:`\hat q_i` (variances :math:`P_i`, rad²), so the fit is the
    maximum a posteriori estimate, and the filters are then corrected with what the pixels
    added (equivalent measurements of variance :math:`\sigma_{px}^2/\sigma_i^2`). Where the
    pixels see a joint well they decide; where σᵢ falls towards zero (joint 1 on the upright
    arm or with links 2 and 3 in line; q₁ and q₃ apart in the gimbal lock at q₂ = ±π/2, where
    only q₁ ± q₃ shows) the prediction does, and the joint coasts on its decaying rate.

    Joint 1 is the one the images lose for seconds at a time in the original motion, and
    there even a weak pull of slightly biased pixels (a sphere cut by the floor) adds up. So
    when σ₁ is below ``joint1_min_sensitivity`` at the prediction or at the fit, the fit is
    redone with q₁ held at its prediction (which still moves, at the decaying rate), that fit
    is kept unless it explains the pixels worse by more than ``hold_tolerance_px`` in residual
    norm (then the data did move joint 1), and the estimate says ``joint1_observable=False``.

    A fit that leaves more than ``restart_rms_px`` RMS (a cold start far from the pose, or a
    track lost) is tried again from the closed-form pose of the triangulated green and red
    spheres (the mirror twin nearer the warm start) with the filters started afresh there, and
    the one that explains the pixels better is kept.

    **Outliers.** Before the fit every pixel is gated against the prior: with :math:`r_i` its
    residual (2,) at the prediction, :math:`J_i` its rows of the Jacobian and
    :math:`P = \mathrm{diag}(P_1 \ldots P_4)` the predictions' variances, a pixel whose
    Mahalanobis distance :math:`r_i^T S_i^{-1} r_i`, :math:`S_i = J_i P J_i^T +
    (\sigma_{px}^2 + \sigma_m^2) I` (:data:`GATE_MODEL_PX` for σ_m), exceeds
    :data:`GATE_CHI2` is left out (a blob cut by something unforeseen, a sliver, a stray blob of
    the sphere's colour) and reported in ``rejected``. Where that would leave out more than half
    the pixels, or every one of a sphere the joints move, the prediction rather than the pixels
    is what is wrong (a lost track, a cold start): nothing is gated, and the restart below does
    its work. Nor is anything gated unless every prediction's standard deviation is within
    :data:`GATE_PRIOR_STD` (after a reset, say): the linearisation would not hold. After the
    fit a second gate looks at the residuals: where the worst pixel is more than
    :data:`RESIDUAL_GATE_PX` from its sphere's fitted image, the fit is redone without it, and
    kept (the pixel reported in ``rejected``) if every other pixel then comes within that bound;
    at most :data:`MAX_REJECTED` pixels a frame. Neither gate runs before the first fit of a
    cold start.

    Hidden spheres leave fewer residuals; the fit uses what remains. A sphere that only one
    camera sees lies on a ray, which meets the sphere its link sweeps at two points: two exact
    poses, of which the fit finds the one nearer the warm start.

    Args:
        arm: the robot model (its marker frames must include the observed spheres).
        cameras: the calibrated cameras, by the names the observations use.
        spheres: the sphere (frame) names an observation may hold; default the four joint
            spheres.
        initial: the first warm start (default zeros, the upright arm).
        max_iterations: Levenberg–Marquardt steps per pass.
        step_tolerance: converged once the largest joint step is below this, rad.
        joint1_min_sensitivity: σ₁ below which joint 1 is held at its prediction and flagged
            unobservable, px/rad (at 2 px/rad, 0.3 px of pixel noise or bias would move q₁ by
            0.15 rad). Holding sooner keeps a joint 1 that stands still from picking up a rate
            from its weak neighbours on the way into a weak pose, and costs a joint 1 that
            moves, which coasts on its rate while held (docs/design.md has both measured).
        hold_tolerance_px: how much worse (residual norm, px) the held fit may explain the
            pixels than the free one and still be kept.
        pixel_noise_px: σ_px, the standard deviation of a sphere centre's pixel, px: what
            weighs the filters' predictions against the pixels.
        joint_filter: the joints' filters (default :class:`DampedRateFilter`'s defaults:
            σₐ = 0.3 rad/s^(3/2), τ = 2 s, 1 rad and 1 rad/s of uncertainty after a reset).
        restart_rms_px: RMS reprojection error above which the fit is retried from the
            closed-form pose, px.
        drive: the arm's drive (its trajectory generator's limits and step), when the caller
            passes commands: the prediction at a command is then where the drive's reference
            has gone (:class:`~ivr_pin.drive.DriveReplica`; spread
            :data:`~ivr_pin.vision.joint_track.COMMAND_STD` plus
            :data:`~ivr_pin.vision.joint_track.COMMAND_LAG` of the reference's move), not the
            command itself. Without it a servo is taken to reach a command within a frame, to
            :data:`~ivr_pin.vision.joint_track.COMMAND_LAG` of the step.

    Raises:
        InputError: no cameras, an object that is not a CameraModel, a sphere the model has no
            frame for, an ``initial`` outside the limits, or a bad numeric setting.
    """

    def __init__(
        self,
        arm: ArmModel,
        cameras: Mapping[str, CameraModel],
        *,
        spheres: Sequence[str] = JOINT_SPHERES,
        initial: npt.ArrayLike | None = None,
        max_iterations: int = 50,
        step_tolerance: float = 1e-8,
        joint1_min_sensitivity: float = 2.0,
        hold_tolerance_px: float = 1.0,
        pixel_noise_px: float = 0.3,
        joint_filter: DampedRateFilter | None = None,
        restart_rms_px: float = 1.0,
        drive: DriveProfile | None = None,
    ) -> None:
        if not cameras:
            raise InputError("JointStateEstimator needs at least one camera; got none")
        for name, camera in cameras.items():
            if not isinstance(camera, CameraModel):
                raise InputError(f"cameras[{name!r}] must be a CameraModel; got {camera!r}")
        missing = [name for name in spheres if name not in arm.marker_frames]
        if missing:
            raise InputError(
                f"spheres {missing} are not marker frames of the model; "
                f"its markers are {list(arm.marker_frames)}"
            )
        if not isinstance(max_iterations, int) or max_iterations < 1:
            raise InputError(f"max_iterations must be an int ≥ 1; got {max_iterations!r}")
        for label, value in (
            ("step_tolerance", step_tolerance),
            ("joint1_min_sensitivity", joint1_min_sensitivity),
            ("restart_rms_px", restart_rms_px),
            ("hold_tolerance_px", hold_tolerance_px),
        ):
            if not (math.isfinite(value) and value >= 0):
                raise InputError(f"{label} must be a finite number ≥ 0; got {value!r}")
        super().__init__(
            arm,
            initial=initial,
            pixel_noise_px=pixel_noise_px,
            joint_filter=joint_filter,
            drive=drive,
        )
        self.cameras: dict[str, CameraModel] = dict(cameras)
        self.spheres: tuple[str, ...] = tuple(spheres)
        self.max_iterations = max_iterations
        self.step_tolerance = float(step_tolerance)
        self.joint1_min_sensitivity = float(joint1_min_sensitivity)
        self.hold_tolerance_px = float(hold_tolerance_px)
        # starts across the range for a cold fit: joint 1 every quarter turn, the elbow both ways
        self._cold_starts = [
            np.array([q1, 0.4, 0.4, q4], dtype=np.float64)[: arm.nq]
            for q1 in (-2.4, -0.8, 0.8, 2.4)
            for q4 in (-0.9, 0.9)
        ]
        self.restart_rms_px = float(restart_rms_px)
        self._stacker = PixelStacker(
            {name: camera.P for name, camera in self.cameras.items()}, self.spheres
        )
        types = [arm.model.joints[i].shortname() for i in range(1, arm.model.njoints)]
        # the closed-form restart knows only this chain: base z, then x, y, x
        self._closed_form_ok = types == [
            "JointModelRZ",
            "JointModelRX",
            "JointModelRY",
            "JointModelRX",
        ]
        # spheres no joint moves (yellow at the base, blue on joint 1's axis) need no Jacobian
        probes = np.random.default_rng(0).uniform(self._lower, self._upper, size=(3, arm.nq))
        self.fixed_spheres: frozenset[str] = frozenset(
            name
            for name in self.spheres
            if all(not np.any(arm.frame_jacobian(probe, name)) for probe in probes)
        )

    def update(
        self,
        observations: Observations,
        t: float | None = None,
        q_command: npt.ArrayLike | None = None,
    ) -> JointStateEstimate:
        r"""Fit q to one frame's sphere pixels, warm-started from the prediction.

        Args:
            observations: ``observations[camera][sphere]`` is the pixel (u, v) of the sphere's
                centre in that camera, or None when it is hidden. Cameras and spheres may be
                left out (hidden as well).
            t: the frame's time, s, for the joints' filters; without it frames are taken to
                come :data:`FRAME_INTERVAL` apart.
            q_command: the joint position command the arm's servos have been following since
                the previous frame (rad), when the caller is the controller: the joints are
                predicted where it took them (:meth:`expected_pose`: the drive's reference
                given a ``drive``, else the command itself) instead of where their rates would
                take them. Without it a commanded jerk, which no smooth-motion model foresees,
                would be half believed and half lagged. The prediction's standard deviation is
                then at most :math:`\sqrt{\sigma_c^2 + (\lambda\,m)^2}` per joint
                (:data:`COMMAND_STD`, :data:`COMMAND_LAG`; m the drive's move over the frame,
                or without a drive the step from the last estimate to the command): a joint
                the images have not seen for seconds is still known to the servo's error,
                which holds it where only two pixels (green in one view, red inside the orange
                sphere) are left for four joints.

        Returns:
            The fit; it also becomes the next warm start. With no observation of a sphere that
            the joints move, q is the prediction at ``q_command`` when there is one, else the
            previous estimate, and ``converged`` is False.

        Raises:
            InputError: an unknown camera or sphere, a pixel that is not a finite (u, v), a
                ``t`` that is not finite, or a ``q_command`` that is not a finite (nq,) array.
        """
        if t is not None and not math.isfinite(t):
            raise InputError(f"t must be a finite time, s; got {t!r}")
        command = (
            None if q_command is None else as_joint_vector(q_command, self.arm.nq, "q_command")
        )
        observed = self._stacker.stack(observations)
        count = len(observed.sphere)
        previous = self._q
        if count == 0 or not self._moves_anything(observed):
            # nothing the joints move is visible. With a command the joints are where the
            # servos took them, to the servo's error: the prediction is the estimate (keeping
            # q instead left the controller steering from a pose the arm had left, 0.37 m off
            # with the arm inside the box). Without one, keep q and let the next frame's
            # prediction span the gap.
            if command is not None:
                interval = FRAME_INTERVAL if t is None or self._t is None else t - self._t
                reached, spread = self._at_command(command, t, previous)
                if t is not None:
                    self._t = t
                self._q = self._project(self.joint_filter.predict(interval, reached, spread))
                self._prior_cache = None
            rms = self._reprojection_rms(self._q, observed) if count else math.nan
            covariance = np.diag(self.joint_filter.angle_variance)
            return JointStateEstimate(self._q.copy(), rms, 0, count, False, False, covariance)
        interval = FRAME_INTERVAL if t is None or self._t is None else t - self._t
        towards, towards_std = (
            (None, None) if command is None else self._at_command(command, t, previous)
        )
        if t is not None:
            self._t = t
        joints = self.joint_filter
        start = self._project(joints.predict(interval, towards, towards_std))
        self._prior_cache = None
        rejected: tuple[tuple[str, str], ...] = ()
        if not self._cold and float(joints.angle_variance.max()) <= GATE_PRIOR_STD**2:
            observed, rejected = self._gate(start, observed)
            count = len(observed.sphere)
        fit = self._fit(start, observed)
        iterations = fit.iterations
        if not self._cold:
            for _ in range(MAX_REJECTED):
                retried = self._without_worst(start, observed, fit)
                if retried is None:
                    break
                observed, fit, pair = retried
                iterations += fit.iterations
                rejected += (pair,)
            count = len(observed.sphere)
        rms = fit.reprojection_rms(count)
        guesses: list[FloatArray] = []
        if rms > self.restart_rms_px:
            # lost (a cold start far off, or a jump): try again from the closed-form pose
            guess = self._closed_form(observed, start)
            guesses += [] if guess is None else [guess]
        cold = self._cold
        if cold and rms > COLD_START_RMS_PX:
            # no idea of the pose yet and the pixels not explained to the noise: a hidden view
            # can leave two exact poses, so look from several starts across the range
            guesses += [self._project(q) for q in self._cold_starts]
        for guess in guesses:
            # each from afresh: the filters started at the guess
            kept = copy.copy(joints)
            joints.reset(guess, angle_std=COLD_ANGLE_STD if cold else None)
            self._prior_cache = None
            retry = self._fit(guess, observed)
            iterations += retry.iterations
            retry_rms = retry.reprojection_rms(count)
            if retry_rms < rms:
                fit, rms = retry, retry_rms
            else:
                self.joint_filter = joints = kept
                self._prior_cache = None
        sensitivities = fit.sensitivities
        if sensitivities is None:
            sensitivities = self._sensitivities(fit.jacobian[: 2 * count])
        covariance = self._accept(fit, sensitivities, cold)
        return JointStateEstimate(
            q=fit.q.copy(),
            reprojection_rms_px=rms,
            iterations=iterations,
            observations=count,
            joint1_observable=not fit.held,
            converged=fit.converged,
            covariance=covariance,
            rejected=rejected,
        )

    def residual_and_jacobian(
        self, q: npt.ArrayLike, observations: Observations
    ) -> tuple[FloatArray, FloatArray]:
        r"""The stacked residuals :math:`r(q)` (2m,) px and their Jacobian (2m, 4) px/rad.

        Rows come in pairs (u, v) per visible observation, in the order of ``observations``
        (camera by camera, sphere by sphere), as the fit uses them.

        Raises:
            InputError: a bad ``q`` or bad observations (as :meth:`update`).
        """
        q_checked = as_joint_vector(q, self.arm.nq)
        return self._evaluate(q_checked, self._stacker.stack(observations), with_prior=False)

    # -- internals ------------------------------------------------------------------------

    def _gate(
        self, start: FloatArray, observed: StackedPixels
    ) -> tuple[StackedPixels, tuple[tuple[str, str], ...]]:
        """The pixels that pass the outlier gate against the prediction ``start`` (see the
        class), and the (camera, sphere) pairs left out."""
        residual, jacobian = self._evaluate(start, observed, with_prior=False)
        count = len(observed.sphere)
        if not np.isfinite(residual).all():
            return observed, ()  # a sphere behind a camera: the fit says so
        r = residual.reshape(count, 2)
        rows = jacobian.reshape(count, 2, -1)
        variance = self.joint_filter.angle_variance
        spread = self.pixel_noise_px**2 + GATE_MODEL_PX**2
        s = np.einsum("mij,j,mkj->mik", rows, variance, rows)
        a, b, d = s[:, 0, 0] + spread, s[:, 0, 1], s[:, 1, 1] + spread
        # rᵀ S⁻¹ r for the 2 × 2 S = [[a, b], [b, d]]
        distance = (d * r[:, 0] ** 2 - 2 * b * r[:, 0] * r[:, 1] + a * r[:, 1] ** 2) / (
            a * d - b * b
        )
        outliers = distance > GATE_CHI2
        if not outliers.any() or 2 * int(outliers.sum()) > count:
            return observed, ()
        gated = self._kept(observed, ~outliers)
        if gated is None:
            return observed, ()  # every pixel of a moving sphere: the prediction is off
        rejected = tuple(
            (observed.cameras[i], observed.spheres[observed.sphere[i]])
            for i in np.flatnonzero(outliers)
        )
        return gated, rejected

    def _kept(self, observed: StackedPixels, keep: npt.NDArray[np.bool_]) -> StackedPixels | None:
        """The observations where ``keep``, or None if that leaves out every pixel of some
        sphere the joints move."""
        kept_spheres = {observed.spheres[i] for i in observed.sphere[keep]}
        moving = {name for name in observed.spheres if name not in self.fixed_spheres}
        if not moving <= kept_spheres:
            return None
        names = tuple(name for name in observed.spheres if name in kept_spheres)
        index = np.array([names.index(name) if name in names else -1 for name in observed.spheres])
        return StackedPixels(
            names,
            index[observed.sphere[keep]],
            tuple(c for c, k in zip(observed.cameras, keep.tolist(), strict=True) if k),
            observed.rotation[keep],
            observed.translation[keep],
            observed.pixels[keep],
        )

    def _without_worst(
        self, start: FloatArray, observed: StackedPixels, fit: JointFit
    ) -> tuple[StackedPixels, JointFit, tuple[str, str]] | None:
        """The fit redone without the pixel farthest from its sphere's fitted image, when that
        one is beyond :data:`RESIDUAL_GATE_PX` and every other then comes within it (with the
        observations kept and the pixel left out); otherwise None."""
        count = len(observed.sphere)
        errors = np.hypot(*fit.residual[: 2 * count].reshape(count, 2).T)
        worst = int(np.argmax(errors))
        if not errors[worst] > RESIDUAL_GATE_PX or count <= 2:
            return None
        keep = np.ones(count, dtype=bool)
        keep[worst] = False
        kept = self._kept(observed, keep)
        if kept is None:
            return None
        retry = self._fit(start, kept)
        rest = len(kept.sphere)
        if not np.all(np.hypot(*retry.residual[: 2 * rest].reshape(rest, 2).T) <= RESIDUAL_GATE_PX):
            return None
        return kept, retry, (observed.cameras[worst], observed.spheres[observed.sphere[worst]])

    def _fit(self, start: FloatArray, observed: StackedPixels) -> JointFit:
        """The MAP fit from ``start`` (the predictions); joint 1 held there where it is weak.

        Weak means σ₁ below ``joint1_min_sensitivity`` at either end of the free fit: a free
        fit can slide far along a flat valley from a weak start to where joint 1 looks fine,
        and that slide is the jump that holding prevents. The held fit is kept unless it
        explains the pixels clearly worse, by more than ``hold_tolerance_px`` in residual norm.
        """
        residual, jacobian = self._evaluate(start, observed)
        if not np.isfinite(residual).all():
            return JointFit(start.copy(), math.inf, residual, jacobian, 0, False, True)  # behind
        free = np.ones(self.arm.nq, dtype=bool)
        fit = self._solve(start, observed, residual, jacobian, free)
        rows = 2 * len(observed.sphere)  # the pixels' rows, without the prior's
        at_fit = self._sensitivities(fit.jacobian[:rows])
        sensitivity = min(float(self._sensitivities(jacobian[:rows])[0]), float(at_fit[0]))
        if sensitivity >= self.joint1_min_sensitivity:
            return dataclasses.replace(fit, sensitivities=at_fit)
        free[0] = False
        held = self._solve(start, observed, residual, jacobian, free)
        iterations = fit.iterations + held.iterations
        if math.sqrt(max(held.cost - fit.cost, 0.0)) > self.hold_tolerance_px:
            # holding it leaves the pixels clearly worse explained: the data did move joint 1
            return dataclasses.replace(fit, iterations=iterations)
        return dataclasses.replace(held, iterations=iterations, held=True)

    def _reprojection_rms(self, q: FloatArray, observed: StackedPixels) -> float:
        """RMS over the observations of the pixel distance to the spheres' images at q, px."""
        pixels = self._evaluate(q, observed, with_prior=False)[0]
        return math.sqrt(float(pixels @ pixels) / len(observed.sphere))

    def _moves_anything(self, observed: StackedPixels) -> bool:
        """Whether some observed sphere moves with the joints (not only yellow or blue)."""
        return any(name not in self.fixed_spheres for name in observed.spheres)

    def _closed_form(self, observed: StackedPixels, start: FloatArray) -> FloatArray | None:
        """The pose of the triangulated green and red spheres (the twin nearer ``start``).

        None unless this is the bundled arm's chain (joint axes z, x, y, x) and green and red
        are each seen by two or more cameras.
        """
        if not self._closed_form_ok:
            return None
        points = {}
        for name in ("green", "red"):
            if name not in observed.spheres:
                return None
            rows = np.flatnonzero(observed.sphere == observed.spheres.index(name))
            if rows.size < 2:
                return None
            cameras = [self.cameras[observed.cameras[i]] for i in rows]
            try:
                points[name] = triangulate_dlt(cameras, list(observed.pixels[rows]))
            except InputError:
                return None  # the views do not meet in front of the cameras
        blue = self.arm.frame_positions(start)["blue"]
        q = pose_from_links(points["green"] - blue, points["red"] - points["green"], start[0])
        return None if q is None else self._project(q)

    def _evaluate(
        self, q: FloatArray, observed: StackedPixels, with_prior: bool = True
    ) -> tuple[FloatArray, FloatArray]:
        """Residuals (2m,) px (inf where a sphere is behind a camera) and Jacobian (2m, nq),
        followed by the prior's nq rows (:meth:`_prior`) when ``with_prior``."""
        arm = self.arm
        # one kinematics pass for every sphere
        positions, jacobians = arm.frame_kinematics(q, observed.spheres)
        points = positions[observed.sphere]
        rotation = observed.rotation
        # h = P [X; 1] = P[:, :3] X + P[:, 3], every observation at once
        h = (rotation @ points[:, :, None])[:, :, 0] + observed.translation
        depth = h[:, 2:]
        if not (depth > 0).all():
            rows = 2 * len(points)
            return np.full(rows, math.inf), np.zeros((rows, arm.nq))
        image = h[:, :2] / depth
        # ∂π/∂X = (P[:2, :3] − π P[2, :3]) / h₃, then chained with J_s = ∂p_s/∂q
        d_image = (rotation[:, :2] - image[:, :, None] * rotation[:, 2:]) / depth[:, :, None]
        jacobian = (d_image @ jacobians[observed.sphere]).reshape(-1, arm.nq)
        residual: FloatArray = (image - observed.pixels).ravel()
        if with_prior:
            weights, centre, prior_rows = self._prior()
            residual = np.concatenate([residual, weights * (q - centre)])
            jacobian = np.vstack([jacobian, prior_rows])
        return residual, jacobian

    def _solve(
        self,
        start: FloatArray,
        observed: StackedPixels,
        residual: FloatArray,
        jacobian: FloatArray,
        free: npt.NDArray[np.bool_],
    ) -> JointFit:
        """Projected Levenberg–Marquardt over the ``free`` joints from ``start``, within the
        joint limits (:func:`~ivr_pin.vision.levenberg_marquardt.projected_levenberg_marquardt`
        on :meth:`_evaluate`'s residuals)."""
        fit = projected_levenberg_marquardt(
            lambda q: self._evaluate(q, observed),
            start,
            residual,
            jacobian,
            free,
            self._lower,
            self._upper,
            max_iterations=self.max_iterations,
            step_tolerance=self.step_tolerance,
        )
        return JointFit(fit.x, fit.cost, fit.residual, fit.jacobian, fit.iterations, fit.converged)
