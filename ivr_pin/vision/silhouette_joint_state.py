r"""Joint angles of the black arm: its model fitted to its dark outline in every view.

The black-joint robot's spheres and links are all black: no colour tells the joints apart, so
instead of sphere centres (:mod:`~ivr_pin.vision.joint_state`) the fit uses the whole outline.
:class:`SilhouetteJointEstimator` minimises, over q,

.. math::  E(q) = \sum_{\text{views } c}\ \sum_{x \in \text{outline}_c}
    \rho\bigl(\phi_c(x; q)\bigr) + \sum_i \frac{\sigma^2}{P_i}\,(q_i - \hat q_i)^2

with :math:`\phi` the signed pixel distance of an outline point's ray to the model's nearest
moving part (:mod:`~ivr_pin.vision.silhouette_fit`), ρ Huber's loss (quadratic within
:data:`HUBER_PX`, linear beyond: an outline point of something else — an orange target's edge
that the colour test missed, a shadow — pulls with a bounded force), and the joints' filters'
predictions :math:`\hat q_i` (variances :math:`P_i`) as the prior, weighed by σ, one outline
point's effective noise (:data:`POINT_NOISE_PX`). Huber's loss enters Levenberg–Marquardt as
the residual :math:`\tilde r = \operatorname{sign}(r)\sqrt{2\rho(r)}`, whose squares sum to
the cost, and whose Jacobian is :math:`J\,\mathrm{d}\tilde r/\mathrm{d}r`.

Each frame: the joints are predicted (their filters, or the drive's reference at a command, as
for the coloured arm: :class:`~ivr_pin.vision.joint_track.JointTrack`); the dark regions that
the predicted arm's axis falls on are outlined inside the predicted arm's bounding box
(:func:`~ivr_pin.vision.dark_outline.find_dark_outline`); the fit starts at the prediction.
Joint 1 is held at its prediction where the outline hardly shows it (its standard deviation
from the outline alone above ``joint1_max_std``: the arm upright, links in line), as for the
coloured arm.

**Cold start.** With no idea of the pose (the first frame after a reset without one), or once
the fit has lost the arm (fewer than :data:`LOST_INLIER_SHARE` of the outline points within
:data:`INLIER_PX` of the fitted model), the arm is looked for in the whole frame: the dark
regions that touch the still parts (the arm stands on its base), the poses that put its links
over them (:func:`~ivr_pin.vision.silhouette_fit.cold_candidates`), each polished by the fit,
the best kept. The mirror twin (:math:`(q_1 \pm \pi, -q_2, -q_3, -q_4)`, the same silhouette)
is the one with joint 1 nearer the prediction's.
"""

import copy
import dataclasses
import math
from collections.abc import Mapping

import numpy as np
import numpy.typing as npt

from ivr_pin.camera import CameraModel
from ivr_pin.drive import DriveProfile
from ivr_pin.errors import InputError
from ivr_pin.joint_vectors import FloatArray, as_joint_vector
from ivr_pin.model import ArmModel
from ivr_pin.vision.angle_filter import DampedRateFilter
from ivr_pin.vision.arm_shape import ArmShape
from ivr_pin.vision.dark_outline import (
    dark_mask,
    dark_threshold,
    find_dark_outline,
    grey_levels,
)
from ivr_pin.vision.joint_state import JointStateEstimate
from ivr_pin.vision.joint_track import COLD_ANGLE_STD, FRAME_INTERVAL, JointFit, JointTrack
from ivr_pin.vision.levenberg_marquardt import projected_levenberg_marquardt
from ivr_pin.vision.segmentation import checked_image
from ivr_pin.vision.silhouette_fit import (
    SilhouetteModel,
    ViewData,
    cold_candidates,
)

Image = npt.NDArray[np.uint8]

POINT_NOISE_PX = 10.0
"""px: one outline point's effective noise, what weighs the prediction against the outline. A
point's own scatter is about 0.4 px, but the 600–900 points of a frame pair share their errors
along each edge (antialiasing, the mesh's facets, the subpixel reading), so they count as far
fewer, noisier ones. Chosen on the standard 30 s runs (docs/design.md, "The black arm"): at
1 px the outline's weak pull near the gimbal lock dragged joints 1 and 3 together by 0.4 rad
(joint 1 fixed), at 3 px by 0.16, at 10 px by 0.03."""
JOINT_FILTER_TIME_CONSTANT = 5.0
"""s: how long an unseen joint rate persists in the joints' filters (the coloured arm's 2 s
let joint 1, held through 5 s of the original motion's gimbal lock, fall 0.29 rad behind; 5 s,
0.13)."""
HUBER_PX = 1.5
"""px: Huber's loss is quadratic within this residual, linear beyond."""
INLIER_PX = 2.0
"""px: an outline point this close to the fitted model is explained by it."""
LOST_INLIER_SHARE = 0.6
"""Below this share of inliers (:data:`INLIER_PX`) the fit has lost the arm: a cold search."""
HOLD_TOLERANCE_PX2 = 5.0
"""px²: joint 1 is held only while that leaves the outline's cost (its points' squared
residuals) within this of the free fit's. Held 0.2 rad off with the elbow bent by 0.08 rad,
the arm's last link moves 1.4 px and its 80 or so points cost some 40 px² more; where joint 1
truly does not show, freeing it gains the noise's fit alone. Measured on the standard runs
(joint 1 fixed / moving, worst joint error): 2 px² 0.20 / 0.11 rad, 5 px² 0.07 / 0.13,
10 px² 0.03 / 0.18, 20 px² 0.05 / 0.22."""
MIN_POINTS = 12
"""Fewer outline points of the moving parts than this, over every view, fit nothing."""
STEP_TOLERANCE = 1e-5
"""rad: the fit has converged once its largest step is below this (the outline's own noise
leaves the joints uncertain by 1e-3 rad and more)."""
REGION_MARGIN_PX = 40.0
"""px around the predicted arm's image searched for its outline: a frame's motion and the
prediction's error."""


class SilhouetteJointEstimator(JointTrack):
    """Frame-by-frame fit of the joint angles to the dark arm's outline in every view.

    Args:
        arm: the robot model; its URDF's dark visuals are the shape fitted
            (:class:`~ivr_pin.vision.arm_shape.ArmShape`).
        cameras: the calibrated cameras, by name.
        initial: the first warm start, rad; None (default) for no idea of the pose (a cold
            start).
        point_noise_px: σ, one outline point's effective noise, px (:data:`POINT_NOISE_PX`).
        huber_px: where Huber's loss turns linear, px (:data:`HUBER_PX`).
        joint_filter: the joints' filters (default :class:`DampedRateFilter`'s defaults but
            for the rate's time constant, :data:`JOINT_FILTER_TIME_CONSTANT`).
        drive: the arm's drive, when the caller passes commands (as for
            :class:`~ivr_pin.vision.joint_state.JointStateEstimator`).
        max_iterations: Levenberg–Marquardt steps per fit.
        joint1_max_std: rad; joint 1 is held at its prediction where the outline alone leaves
            it less sure than this...
        hold_tolerance_px2: ...unless holding it raises the outline's cost by more than this,
            px² (:data:`HOLD_TOLERANCE_PX2`).

    Raises:
        InputError: no cameras, a bad setting, an ``initial`` outside the limits.
        UrdfError: a model with no URDF file (its shape is read from it).
    """

    def __init__(
        self,
        arm: ArmModel,
        cameras: Mapping[str, CameraModel],
        *,
        initial: npt.ArrayLike | None = None,
        point_noise_px: float = POINT_NOISE_PX,
        huber_px: float = HUBER_PX,
        joint_filter: DampedRateFilter | None = None,
        drive: DriveProfile | None = None,
        max_iterations: int = 100,
        joint1_max_std: float = 0.1,
        hold_tolerance_px2: float = HOLD_TOLERANCE_PX2,
    ) -> None:
        if not cameras:
            raise InputError("SilhouetteJointEstimator needs at least one camera; got none")
        for label, value in (("huber_px", huber_px), ("joint1_max_std", joint1_max_std)):
            if not (math.isfinite(value) and value > 0):
                raise InputError(f"{label} must be a finite number > 0; got {value!r}")
        if not isinstance(max_iterations, int) or max_iterations < 1:
            raise InputError(f"max_iterations must be an int ≥ 1; got {max_iterations!r}")
        super().__init__(
            arm,
            initial=initial,
            pixel_noise_px=point_noise_px,
            joint_filter=(
                DampedRateFilter(rate_time_constant=JOINT_FILTER_TIME_CONSTANT)
                if joint_filter is None
                else joint_filter
            ),
            drive=drive,
        )
        self.cameras = dict(cameras)
        self.model = SilhouetteModel(ArmShape(arm), self.cameras)
        self.huber_px = float(huber_px)
        self.max_iterations = max_iterations
        self.joint1_max_std = float(joint1_max_std)
        self.hold_tolerance_px2 = float(hold_tolerance_px2)
        self._still_axis = self.model.axis_points(np.zeros(arm.nq), moving_only=False)
        self._largest_radius = max(part.radius for part in self.model.shape.parts)

    def update(
        self,
        images: Mapping[str, Image | None],
        t: float | None = None,
        q_command: npt.ArrayLike | None = None,
    ) -> JointStateEstimate:
        """Fit q to one frame's images of the dark arm, warm-started from the prediction.

        Args:
            images: one RGB image per camera, by name; ``None`` (or a camera left out) for a
                camera that saw nothing this frame.
            t: the frame's time, s (without it frames are :data:`FRAME_INTERVAL` apart).
            q_command: in a closed loop, the joint command followed since the last frame, rad
                (the prediction is where it took the joints; see
                :meth:`~ivr_pin.vision.joint_track.JointTrack.expected_pose`).

        Returns:
            The fit (``observations`` counts the outline points used); it becomes the next
            warm start. With fewer than :data:`MIN_POINTS` outline points of the moving parts,
            q is the prediction and ``converged`` is False.

        Raises:
            InputError: a ``t`` that is not finite, a bad ``q_command``, an image that is not
                H × W × 3 uint8 of its camera's size, or from a camera it does not know.
        """
        if t is not None and not math.isfinite(t):
            raise InputError(f"t must be a finite time, s; got {t!r}")
        unknown = [name for name in images if name not in self.cameras]
        if unknown:
            raise InputError(
                f"images from unknown camera(s) {unknown}; the cameras are {list(self.cameras)}"
            )
        command = (
            None if q_command is None else as_joint_vector(q_command, self.arm.nq, "q_command")
        )
        interval = FRAME_INTERVAL if t is None or self._t is None else t - self._t
        towards, spread = (None, None) if command is None else self._at_command(command, t, self._q)
        if t is not None:
            self._t = t
        joints = self.joint_filter
        start = self._project(joints.predict(interval, towards, spread))
        self._prior_cache = None
        seen = {
            name: self._checked(name, image) for name, image in images.items() if image is not None
        }
        cold = self._cold
        views = self._whole_views(seen) if cold else self._views(seen, start)
        count = sum(len(view.points) for view in views)
        fit = None if count < MIN_POINTS else self._fit(start, views)
        iterations = 0 if fit is None else fit.iterations
        if cold or fit is None or self._inlier_share(fit, count) < LOST_INLIER_SHARE:
            # no idea of the pose, or the arm lost: look for it in the whole frames
            whole = views if cold else self._whole_views(seen)
            whole_count = sum(len(view.points) for view in whole)
            if whole_count >= MIN_POINTS:
                found = self._cold_fit(seen, whole, start, cold)
                if found is not None:
                    iterations += found.iterations
                    if fit is None or self._inlier_share(found, whole_count) > (
                        self._inlier_share(fit, count)
                    ):
                        fit, views, count = found, whole, whole_count
        if fit is None:
            self._q = start
            covariance = np.diag(joints.angle_variance)
            return JointStateEstimate(start.copy(), math.nan, 0, count, False, False, covariance)
        covariance = self._accept(fit, self._sensitivities(fit.jacobian[:count]), cold)
        rms = math.sqrt(float(fit.residual[:count] @ fit.residual[:count]) / count)
        return JointStateEstimate(
            q=fit.q.copy(),
            reprojection_rms_px=rms,
            iterations=iterations,
            observations=count,
            joint1_observable=not fit.held,
            converged=fit.converged,
            covariance=covariance,
        )

    def residuals(
        self, q: npt.ArrayLike, images: Mapping[str, Image | None]
    ) -> tuple[FloatArray, FloatArray]:
        """The outline's raw residuals φ (N,) px and Jacobian (N, nq) px/rad at ``q``, for the
        outline found around the arm at ``q`` itself (a check of the model against images).

        Raises:
            InputError: a bad ``q`` or image.
        """
        q_checked = as_joint_vector(q, self.arm.nq, "q")
        views = self._views(
            {name: image for name, image in images.items() if image is not None}, q_checked
        )
        return self.model.residuals(q_checked, views)

    # -- internals ------------------------------------------------------------------------

    def _checked(self, name: str, image: object) -> Image:
        """An RGB image of the camera's size (pixels are read with its intrinsics)."""
        rgb = checked_image(image)
        camera = self.cameras[name]
        if rgb.shape[:2] != (camera.height, camera.width):
            raise InputError(
                f"the image from {name!r} has shape {rgb.shape}; the camera's image is "
                f"({camera.height}, {camera.width}, 3)"
            )
        return rgb

    def _views(self, images: Mapping[str, Image], q: FloatArray) -> list[ViewData]:
        """Each view's outline around the arm predicted at ``q``."""
        axis = np.vstack([self.model.axis_points(q), self._still_axis])
        radius = self._largest_radius
        views = []
        for name, image in images.items():
            camera = self.cameras[name]
            seeds = camera.project(axis)
            finite = seeds[np.isfinite(seeds).all(axis=1)]
            if not len(finite):
                continue
            depth = float(np.min((axis - camera.position) @ camera.R[2]))
            margin = REGION_MARGIN_PX + camera.K[1, 1] * radius / max(depth, 1e-6)
            x0, y0 = np.floor(finite.min(axis=0) - margin).astype(int)
            x1, y1 = np.ceil(finite.max(axis=0) + margin).astype(int)
            outline = find_dark_outline(image, finite, (x0, y0, x1 - x0, y1 - y0))
            views.append(self.model.view_data(name, outline.points))
        return views

    def _whole_views(self, images: Mapping[str, Image]) -> list[ViewData]:
        """Each view's outline of the dark regions the still parts touch, in the whole frame."""
        views = []
        for name, image in images.items():
            seeds = self.cameras[name].project(self._still_axis)
            outline = find_dark_outline(image, seeds[np.isfinite(seeds).all(axis=1)])
            if not outline.blank:
                views.append(self.model.view_data(name, outline.points))
        return views

    def _cold_fit(
        self, images: Mapping[str, Image], views: list[ViewData], start: FloatArray, cold: bool
    ) -> JointFit | None:
        """The best polished fit from the cold search's candidates, each from afresh (the
        filters started at the candidate, wide: a guess, not a belief); None without any.
        The filters keep the best one's start."""
        masks = {}
        for view in views:
            image = images[view.camera]
            masks[view.camera] = dark_mask(grey_levels(image), dark_threshold(image))
        candidates = cold_candidates(self.model, masks, q1_hint=float(start[0]))
        best: JointFit | None = None
        kept = copy.copy(self.joint_filter)
        best_filter = kept
        count = sum(len(view.points) for view in views)
        for guess in candidates[:8]:
            self.joint_filter = copy.copy(kept)
            self.joint_filter.reset(guess, angle_std=COLD_ANGLE_STD)
            self._prior_cache = None
            fit = self._fit(guess, views)
            if best is None or self._data_cost(fit, count) < self._data_cost(best, count):
                best, best_filter = fit, self.joint_filter
        self.joint_filter = best_filter if best is not None else kept
        self._prior_cache = None
        return best

    def _fit(self, start: FloatArray, views: list[ViewData]) -> JointFit:
        """The robust MAP fit from ``start``; joint 1 held there where the outline hardly
        shows it."""
        residual, jacobian = self._evaluate(start, views)
        free = np.ones(self.arm.nq, dtype=bool)
        fit = self._solve(start, views, residual, jacobian, free)
        count = sum(len(view.points) for view in views)
        sensitivity = float(self._sensitivities(fit.jacobian[:count])[0])
        if self.pixel_noise_px / max(sensitivity, 1e-12) <= self.joint1_max_std:
            return fit
        free[0] = False
        held = self._solve(start, views, residual, jacobian, free)
        iterations = fit.iterations + held.iterations
        if self._data_cost(held, count) - self._data_cost(fit, count) > self.hold_tolerance_px2:
            # holding it leaves the outline clearly worse explained: the data did move joint 1
            return dataclasses.replace(fit, iterations=iterations)
        return dataclasses.replace(held, iterations=iterations, held=True)

    def _solve(
        self,
        start: FloatArray,
        views: list[ViewData],
        residual: FloatArray,
        jacobian: FloatArray,
        free: npt.NDArray[np.bool_],
    ) -> JointFit:
        fit = projected_levenberg_marquardt(
            lambda q: self._evaluate(q, views),
            start,
            residual,
            jacobian,
            free,
            self._lower,
            self._upper,
            max_iterations=self.max_iterations,
            step_tolerance=STEP_TOLERANCE,
        )
        return JointFit(fit.x, fit.cost, fit.residual, fit.jacobian, fit.iterations, fit.converged)

    def _evaluate(self, q: FloatArray, views: list[ViewData]) -> tuple[FloatArray, FloatArray]:
        """Huber's residuals r̃ (N,) and Jacobian, then the prior's rows (see the module)."""
        raw, jacobian = self.model.residuals(q, views)
        size = np.abs(raw)
        k = self.huber_px
        large = size > k
        robust = np.where(large, np.sign(raw) * np.sqrt(np.maximum(2 * k * size - k * k, 0)), raw)
        with np.errstate(divide="ignore", invalid="ignore"):
            slope = np.where(large, k / np.abs(robust), 1.0)
        weights, centre, prior_rows = self._prior()
        return (
            np.concatenate([robust, weights * (q - centre)]),
            np.vstack([jacobian * slope[:, None], prior_rows]),
        )

    def _inlier_share(self, fit: JointFit, count: int) -> float:
        """The share of outline points within :data:`INLIER_PX` of the fitted model."""
        if count == 0:
            return 0.0
        return float(np.mean(np.abs(fit.residual[:count]) <= INLIER_PX))

    def _data_cost(self, fit: JointFit, count: int) -> float:
        """The outline's part of a fit's cost."""
        data = fit.residual[:count]
        return float(data @ data)
