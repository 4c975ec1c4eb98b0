r"""Cameras calibrated from the arm itself: intrinsics and poses from the joint spheres.

The arm is the calibration target: at a pose :math:`q` its kinematics put each joint sphere's
centre :math:`X_s(q)` in the base frame to 1e-15 m, and every camera that sees the sphere shows
it as an ellipse. Given sightings (which camera saw which sphere where, at which pose) this
module estimates, for each camera, its focal length :math:`f` (square pixels), principal point
:math:`(c_x, c_y)` (or the image centre), up to two radial distortion coefficients and its pose
:math:`(R, t)`:

1. **Start.** Per camera, the direct linear transform (normalised, Hartley's) of the sightings
   gives a projection matrix; ``cv2.decomposeProjectionMatrix`` splits it into :math:`K_0`
   and a pose, which ``cv2.solvePnP`` refines with :math:`K_0` held.
2. **Bundle adjustment.** One robust least-squares problem over every camera and every pose
   (``scipy.optimize.least_squares``, trust-region reflective, soft-L1 loss at
   :data:`ROBUST_SCALE` standard deviations, its Jacobian by finite differences over the
   known sparsity): the cameras' parameters and a correction :math:`\delta q_k` of each pose's
   read joints, held to the joints' reading by a prior of standard deviation ``joint_std``.
   The residual of a sighting is its pixel minus the model's, whitened by the pixel noise
   (estimated from a first pass); the model's pixel is the centre of the sphere's ellipse
   (:mod:`~ivr_pin.vision.silhouette`: what a circle fitted to a whole outline finds, outward
   of the projected centre by up to a few tenths of a pixel here), distorted.
3. **Model selection** (``"auto"``): each camera keeps 0, 1 or 2 radial coefficients, and a
   principal point of its own or the image's centre, whichever of the six gives the least
   information criterion :math:`n \ln(\mathrm{RSS}/n) + \lambda p \ln n` over its sightings
   (those within :data:`OUTLIER_SIGMAS` of the fit): Bayes's, with :data:`MODEL_PENALTY`
   times its penalty :math:`\lambda`. A camera some metres from the
   arm sees its principal point and its orientation almost alike (a pixel of the one is a 0.1°
   turn of the other); the criterion frees the point only where the sightings tell them
   apart.
4. **Uncertainty.** The covariance of the parameters is :math:`s^2 (J^T J)^{-1}` at the
   solution (:math:`s^2` the residuals' variance factor); each camera's position, orientation
   and focal length standard deviations come from it to first order. The condition number of
   each camera's column-scaled Jacobian block says how well its poses constrain it.

Nothing here knows the simulator: the sightings could come from a real arm's cameras.
"""

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import cv2
import numpy as np
import numpy.typing as npt
from scipy.optimize import least_squares  # type: ignore[import-untyped]
from scipy.sparse import lil_matrix  # type: ignore[import-untyped]

from ivr_pin.camera import CameraModel
from ivr_pin.errors import InputError
from ivr_pin.joint_vectors import FloatArray
from ivr_pin.model import ArmModel

DISTORTION_MODELS = ("auto", "none", "k1", "k1k2")
"""How many radial coefficients to estimate: chosen per camera (``auto``), or 0, 1, 2."""
PRINCIPAL_POINT_MODELS = ("auto", "centre", "free")
"""The principal point: chosen per camera (``auto``), the image's centre, or estimated."""
MIN_SIGHTINGS = 8
"""Sightings a camera needs (the direct linear transform needs six points, the adjustment
more than its parameters)."""
ROBUST_SCALE = 3.0
"""The soft-L1 loss turns linear beyond this many standard deviations of a whitened residual."""
OUTLIER_SIGMAS = 5.0
"""A sighting whose whitened residual exceeds this at the solution counts as rejected."""
MODEL_PENALTY = 10.0
r"""How many times the Bayesian information criterion's penalty per parameter the model choice
charges. The sightings' errors are not all noise: on cameras without distortion, a radial
coefficient lowers :math:`n \ln \mathrm{RSS}` by up to 30 (measured, 20 poses), where BIC
would free it at 5 and a real lens (k1 = −0.05 to −0.08 here) lowers it by 200 and more."""
INITIAL_PIXEL_STD = 0.3
"""px: the pixel noise the first pass of the adjustment assumes."""
_TERMS = {"none": 0, "k1": 1, "k1k2": 2}
_CAMERA_BASE = 7  # f, rotation vector (3), translation (3); then cx, cy if free, then k1, k2


@dataclass(frozen=True)
class _CameraForm:
    """What the adjustment estimates of one camera besides f and its pose."""

    terms: int  # radial coefficients
    free_centre: bool  # a principal point of its own

    @property
    def size(self) -> int:
        return _CAMERA_BASE + 2 * self.free_centre + self.terms


@dataclass(frozen=True)
class SphereSighting:
    """One camera's view of one joint sphere at one pose.

    Attributes:
        pose: index of the pose in :attr:`CalibrationData.poses`.
        camera: the camera's name.
        sphere: the joint sphere (:data:`~ivr_pin.model.JOINT_SPHERES`).
        pixel: (2,) the centre of the circle fitted to its whole outline, px.
    """

    pose: int
    camera: str
    sphere: str
    pixel: FloatArray


@dataclass(frozen=True)
class CalibrationData:
    """Everything a calibration needs to know besides the arm.

    Attributes:
        poses: (P, 4) the joints as read at each pose, rad.
        sightings: every camera's sightings of the joint spheres.
        image_sizes: each camera's image (width, height), px.
        sphere_radii: each joint sphere's radius, m.
        joint_std: rad, the standard deviation of a read joint (the prior on its correction).
    """

    poses: FloatArray
    sightings: tuple[SphereSighting, ...]
    image_sizes: Mapping[str, tuple[int, int]]
    sphere_radii: Mapping[str, float]
    joint_std: float


@dataclass(frozen=True)
class CameraEstimate:
    """One camera as the calibration found it.

    Attributes:
        model: the camera model (square pixels; radial distortion only).
        sightings: how many of its sightings the adjustment used.
        rejected: how many of them ended beyond :data:`OUTLIER_SIGMAS` (kept, down-weighted
            by the robust loss).
        reprojection_rms_px: RMS of the sightings' reprojection errors (their lengths), px.
        inlier_rms_px: the same over the sightings not rejected, px.
        reprojection_median_px: their median, px.
        position_std_m: the camera centre's standard deviation (the root of its covariance's
            trace), m.
        orientation_std_deg: the orientation's standard deviation (the root of the rotation
            vector's covariance's trace), degrees.
        focal_std_percent: the focal length's standard deviation, % of it.
        condition_number: of the camera's column-scaled Jacobian block.
        distortion_terms: the radial coefficients estimated (0, 1 or 2).
        free_principal_point: whether the principal point was estimated (else the image's
            centre).
    """

    model: CameraModel
    sightings: int
    rejected: int
    reprojection_rms_px: float
    inlier_rms_px: float
    reprojection_median_px: float
    position_std_m: float
    orientation_std_deg: float
    focal_std_percent: float
    condition_number: float
    distortion_terms: int
    free_principal_point: bool


@dataclass(frozen=True)
class Calibration:
    """The result of :func:`calibrate_cameras`.

    Attributes:
        cameras: each camera's estimate, by name, in the order of the data's image sizes.
        joint_corrections: (P, 4) the adjustment's corrections of the read joints, rad.
        pixel_std: px, the pixel noise the adjustment estimated.
        iterations: the final adjustment's function evaluations.
    """

    cameras: dict[str, CameraEstimate]
    joint_corrections: FloatArray
    pixel_std: float
    iterations: int

    @property
    def models(self) -> dict[str, CameraModel]:
        """The calibrated camera models, by name."""
        return {name: estimate.model for name, estimate in self.cameras.items()}


def calibrate_cameras(
    arm: ArmModel,
    data: CalibrationData,
    distortion: str = "auto",
    principal_point: str = "auto",
) -> Calibration:
    """Estimate every camera of ``data`` from its sightings of ``arm``'s joint spheres (the
    module's method).

    Args:
        arm: the robot model whose kinematics place the spheres.
        data: the poses, sightings and image sizes.
        distortion: one of :data:`DISTORTION_MODELS`.
        principal_point: one of :data:`PRINCIPAL_POINT_MODELS`.

    Raises:
        InputError: an unknown distortion or principal-point model, a sighting of an unknown
            pose, camera or sphere, a non-finite pixel, or a camera with fewer than
            :data:`MIN_SIGHTINGS` sightings or whose sightings do not determine it (all in one
            plane or line).
    """
    for value, allowed, what in (
        (distortion, DISTORTION_MODELS, "distortion"),
        (principal_point, PRINCIPAL_POINT_MODELS, "principal-point"),
    ):
        if value not in allowed:
            raise InputError(f"unknown {what} model {value!r}; the models are {', '.join(allowed)}")
    problem = _Problem.of(arm, data)
    term_choices = (0, 1, 2) if distortion == "auto" else (_TERMS[distortion],)
    centre_choices = (False, True) if principal_point == "auto" else (principal_point == "free",)
    forms = [_CameraForm(t, c) for c in centre_choices for t in term_choices]
    if len(forms) == 1:
        return problem.solve(dict.fromkeys(problem.names, forms[0]))
    candidates = {form: problem.solve(dict.fromkeys(problem.names, form)) for form in forms}
    chosen = {}
    for name in problem.names:
        scores = {}
        for form, result in candidates.items():
            estimate = result.cameras[name]
            # over the inliers: an outlier's error, whatever the form, would outweigh the rest
            n = 2 * max(estimate.sightings - estimate.rejected, 1)
            rss = n / 2 * estimate.inlier_rms_px**2
            scores[form] = n * math.log(
                max(rss, 1e-300) / n
            ) + MODEL_PENALTY * form.size * math.log(n)
        chosen[name] = min(scores, key=lambda form: scores[form])
    if len(set(chosen.values())) == 1:
        return candidates[next(iter(chosen.values()))]
    return problem.solve(chosen)


@dataclass(frozen=True)
class _Problem:
    """The sightings arranged for the adjustment: one block of rows per camera."""

    arm: ArmModel
    data: CalibrationData
    names: tuple[str, ...]
    rows: dict[str, npt.NDArray[np.int64]]  # each camera's sightings, indices into sightings
    poses: npt.NDArray[np.int64]  # (S,) each sighting's pose
    spheres: tuple[str, ...]  # (S,) each sighting's sphere
    pixels: FloatArray  # (S, 2)
    radii: FloatArray  # (S,)

    @classmethod
    def of(cls, arm: ArmModel, data: CalibrationData) -> "_Problem":
        poses = np.asarray(data.poses, dtype=np.float64)
        if poses.ndim != 2 or poses.shape[1] != arm.nq or not np.all(np.isfinite(poses)):
            raise InputError(f"poses must be a finite (P, {arm.nq}) array; got {poses.shape}")
        if not (math.isfinite(data.joint_std) and data.joint_std > 0):
            raise InputError(f"joint_std must be a finite number > 0; got {data.joint_std!r}")
        names = tuple(data.image_sizes)
        for sighting in data.sightings:
            if sighting.camera not in data.image_sizes:
                raise InputError(f"a sighting from unknown camera {sighting.camera!r}")
            if not 0 <= sighting.pose < len(poses):
                raise InputError(f"a sighting at pose {sighting.pose} of {len(poses)}")
            if sighting.sphere not in data.sphere_radii:
                raise InputError(f"a sighting of unknown sphere {sighting.sphere!r}")
            pixel = np.asarray(sighting.pixel, dtype=np.float64)
            if pixel.shape != (2,) or not np.all(np.isfinite(pixel)):
                raise InputError(f"a sighting's pixel must be 2 finite numbers; got {pixel!r}")
        rows = {
            name: np.array(
                [i for i, s in enumerate(data.sightings) if s.camera == name], dtype=np.int64
            )
            for name in names
        }
        for name, found in rows.items():
            if len(found) < MIN_SIGHTINGS:
                raise InputError(
                    f"camera {name!r} saw {len(found)} joint spheres in all; calibrating it "
                    f"needs at least {MIN_SIGHTINGS}: more poses, or a camera that sees the arm"
                )
        return cls(
            arm,
            data,
            names,
            rows,
            np.array([s.pose for s in data.sightings], dtype=np.int64),
            tuple(s.sphere for s in data.sightings),
            np.array([s.pixel for s in data.sightings], dtype=np.float64).reshape(-1, 2),
            np.array([data.sphere_radii[s.sphere] for s in data.sightings], dtype=np.float64),
        )

    # -- the model ---------------------------------------------------------------------

    def centres(self, corrections: FloatArray) -> FloatArray:
        """(S, 3) each sighting's sphere centre, m, at the corrected poses."""
        poses = self.data.poses + corrections
        placed = [self.arm.frame_positions(q) for q in poses]
        return np.array([placed[p][s] for p, s in zip(self.poses, self.spheres, strict=True)])

    def solve(self, forms: Mapping[str, _CameraForm]) -> Calibration:
        layout = _Layout(self.names, forms, len(self.data.poses), self.arm.nq)
        x0 = np.zeros(layout.size)
        for name in self.names:
            f, cx, cy, rvec, tvec = self._start(name, forms[name].free_centre)
            block = x0[layout.camera(name)]
            block[:_CAMERA_BASE] = [f, *rvec, *tvec]
            if forms[name].free_centre:
                block[_CAMERA_BASE : _CAMERA_BASE + 2] = [cx, cy]
        pixel_std = INITIAL_PIXEL_STD
        result = None
        for _ in range(2):  # the second pass whitens with the first's pixel noise
            result = least_squares(
                self._residuals,
                x0,
                jac_sparsity=self._sparsity(layout),
                method="trf",
                loss="soft_l1",
                f_scale=ROBUST_SCALE,
                x_scale="jac",
                args=(layout, pixel_std),
                max_nfev=200,
            )
            x0 = result.x
            errors = self._pixel_errors(result.x, layout)
            pixel_std = max(float(np.sqrt(np.median(np.sum(errors**2, axis=1)) / 2 / 0.6931)), 1e-3)
        assert result is not None
        return self._calibration(result, layout, pixel_std)

    def _start(
        self, name: str, free_centre: bool
    ) -> tuple[float, float, float, FloatArray, FloatArray]:
        rows = self.rows[name]
        points = self.centres(np.zeros_like(self.data.poses))[rows]
        pixels = self.pixels[rows]
        P = _direct_linear_transform(points, pixels, name)
        K, R, centre = _decompose(P, name)
        f = float((K[0, 0] + K[1, 1]) / 2)
        cx, cy = (K[0, 2], K[1, 2]) if free_centre else self._image_centre(name)
        K0 = np.array([[f, 0.0, cx], [0.0, f, cy], [0.0, 0.0, 1.0]])
        rvec0, _ = cv2.Rodrigues(R)
        tvec0 = -R @ centre
        solved, rvec, tvec = cv2.solvePnP(
            points, pixels, K0, None, rvec0, tvec0.reshape(3, 1), True, cv2.SOLVEPNP_ITERATIVE
        )
        if not solved:
            rvec, tvec = rvec0, tvec0
        return f, float(K0[0, 2]), float(K0[1, 2]), np.ravel(rvec), np.ravel(tvec)

    def _predicted(self, x: FloatArray, layout: "_Layout") -> FloatArray:
        centres = self.centres(layout.corrections(x))
        predicted = np.empty_like(self.pixels)
        for name in self.names:
            rows = self.rows[name]
            predicted[rows] = _ellipse_centres(
                self._unpack(name, x[layout.camera(name)], layout), centres[rows], self.radii[rows]
            )
        return predicted

    def _image_centre(self, name: str) -> tuple[float, float]:
        width, height = self.data.image_sizes[name]
        return (width - 1) / 2, (height - 1) / 2

    def _unpack(self, name: str, block: FloatArray, layout: "_Layout") -> FloatArray:
        """A camera's block as ``[f, cx, cy, rvec, tvec, k1, k2]`` (zeros for the absent
        coefficients, the image's centre for a principal point not estimated)."""
        form = layout.forms[name]
        if form.free_centre:
            cx, cy = block[_CAMERA_BASE : _CAMERA_BASE + 2]
        else:
            cx, cy = self._image_centre(name)
        radial = np.zeros(2)
        start = _CAMERA_BASE + 2 * form.free_centre
        radial[: form.terms] = block[start : start + form.terms]
        return np.concatenate([[block[0], cx, cy], block[1:7], radial])

    def _pixel_errors(self, x: FloatArray, layout: "_Layout") -> FloatArray:
        return self._predicted(x, layout) - self.pixels

    def _residuals(self, x: FloatArray, layout: "_Layout", pixel_std: float) -> FloatArray:
        pixel = (self._pixel_errors(x, layout) / pixel_std).ravel()
        prior = layout.corrections(x).ravel() / self.data.joint_std
        return np.concatenate([pixel, prior])

    def _sparsity(self, layout: "_Layout") -> lil_matrix:
        count = len(self.pixels)
        pattern = lil_matrix((2 * count + layout.pose_size, layout.size), dtype=np.int8)
        for name in self.names:
            columns = np.arange(layout.size)[layout.camera(name)]
            for row in self.rows[name]:
                for column in columns:
                    pattern[2 * row, column] = pattern[2 * row + 1, column] = 1
        for row in range(count):
            for column in np.arange(layout.size)[layout.pose(int(self.poses[row]))]:
                pattern[2 * row, column] = pattern[2 * row + 1, column] = 1
        for i in range(layout.pose_size):
            pattern[2 * count + i, layout.pose_start + i] = 1
        return pattern

    def _calibration(self, result: object, layout: "_Layout", pixel_std: float) -> Calibration:
        x = result.x  # type: ignore[attr-defined]
        jac = result.jac  # type: ignore[attr-defined]
        J = jac.toarray() if hasattr(jac, "toarray") else np.asarray(jac)
        rows = J.shape[0]
        dof = max(rows - layout.size, 1)
        variance = max(2 * float(result.cost) / dof, 1e-12)  # type: ignore[attr-defined]
        covariance = variance * np.linalg.pinv(J.T @ J)
        errors = np.linalg.norm(self._pixel_errors(x, layout), axis=1)
        cameras = {}
        for name in self.names:
            block = layout.camera(name)
            params = self._unpack(name, x[block], layout)
            f, cx, cy = params[:3]
            rvec, tvec = params[3:6], params[6:9]
            radial = params[9:11]
            R, _ = cv2.Rodrigues(rvec)
            width, height = self.data.image_sizes[name]
            k = (*radial, 0.0, 0.0)
            model = CameraModel(
                name,
                width,
                height,
                np.array([[f, 0.0, cx], [0.0, f, cy], [0.0, 0.0, 1.0]]),
                np.asarray(R, dtype=np.float64),
                tvec,
                np.array([k[0], k[1], 0.0, 0.0, 0.0]),
            )
            own = errors[self.rows[name]]
            outlying = own > OUTLIER_SIGMAS * pixel_std * math.sqrt(2)
            inlying = own[~outlying] if np.any(~outlying) else own
            cov = covariance[block, block]  # f, rvec, tvec first
            gradient = _position_gradient(rvec, tvec)
            position_cov = gradient @ cov[1:7, 1:7] @ gradient.T
            columns = J[:, block]
            scaled = columns / np.maximum(np.linalg.norm(columns, axis=0), 1e-300)
            singular = np.linalg.svd(scaled, compute_uv=False)
            cameras[name] = CameraEstimate(
                model=model,
                sightings=len(own),
                rejected=int(np.sum(outlying)),
                reprojection_rms_px=float(np.sqrt(np.mean(own**2))),
                inlier_rms_px=float(np.sqrt(np.mean(inlying**2))),
                reprojection_median_px=float(np.median(own)),
                position_std_m=float(math.sqrt(max(np.trace(position_cov), 0.0))),
                orientation_std_deg=math.degrees(math.sqrt(max(np.trace(cov[1:4, 1:4]), 0.0))),
                focal_std_percent=100 * math.sqrt(max(cov[0, 0], 0.0)) / f,
                condition_number=float(singular[0] / max(singular[-1], 1e-300)),
                distortion_terms=layout.forms[name].terms,
                free_principal_point=layout.forms[name].free_centre,
            )
        return Calibration(
            cameras,
            layout.corrections(x),
            pixel_std,
            int(result.nfev),  # type: ignore[attr-defined]
        )


@dataclass(frozen=True)
class _Layout:
    """Where each camera's and each pose's parameters sit in the adjustment's vector."""

    names: tuple[str, ...]
    forms: Mapping[str, _CameraForm]
    pose_count: int
    nq: int

    @property
    def pose_start(self) -> int:
        return sum(self.forms[name].size for name in self.names)

    @property
    def pose_size(self) -> int:
        return self.pose_count * self.nq

    @property
    def size(self) -> int:
        return self.pose_start + self.pose_size

    def camera(self, name: str) -> slice:
        start = 0
        for other in self.names:
            if other == name:
                return slice(start, start + self.forms[name].size)
            start += self.forms[other].size
        raise KeyError(name)

    def pose(self, index: int) -> slice:
        start = self.pose_start + index * self.nq
        return slice(start, start + self.nq)

    def corrections(self, x: FloatArray) -> FloatArray:
        return x[self.pose_start :].reshape(self.pose_count, self.nq)


def _ellipse_centres(params: FloatArray, centres: FloatArray, radii: FloatArray) -> FloatArray:
    """(n, 2) px: the centres of the spheres' ellipses (:mod:`~ivr_pin.vision.silhouette`)
    through a camera of parameters ``[f, cx, cy, rvec (3), tvec (3), k1, k2]``, distorted."""
    f, cx, cy = params[:3]
    R, _ = cv2.Rodrigues(params[3:6])
    local = centres @ R.T + params[6:9]
    distance = np.linalg.norm(local, axis=1)
    off_axis = np.hypot(local[:, 0], local[:, 1])
    theta = np.arctan2(off_axis, local[:, 2])
    alpha = np.arcsin(np.clip(radii / distance, 0.0, 1.0))
    along = (np.tan(theta + alpha) + np.tan(theta - alpha)) / 2
    with np.errstate(invalid="ignore", divide="ignore"):
        direction = np.where(off_axis[:, None] > 0, local[:, :2] / off_axis[:, None], 0.0)
    normalised = along[:, None] * direction
    k1, k2 = params[9:11]
    if k1 or k2:
        r2 = np.sum(normalised**2, axis=1)
        normalised = normalised * (1.0 + r2 * (k1 + r2 * k2))[:, None]
    pixels: FloatArray = normalised * f + np.array([cx, cy])
    return pixels


def _direct_linear_transform(points: FloatArray, pixels: FloatArray, name: str) -> FloatArray:
    """The (3, 4) projection matrix that best maps ``points`` to ``pixels`` algebraically,
    with Hartley's normalisation of both."""
    mean_x, mean_u = points.mean(axis=0), pixels.mean(axis=0)
    scale_x = math.sqrt(3) / max(float(np.mean(np.linalg.norm(points - mean_x, axis=1))), 1e-12)
    scale_u = math.sqrt(2) / max(float(np.mean(np.linalg.norm(pixels - mean_u, axis=1))), 1e-12)
    T = np.diag([scale_x] * 3 + [1.0])
    T[:3, 3] = -scale_x * mean_x
    S = np.diag([scale_u] * 2 + [1.0])
    S[:2, 2] = -scale_u * mean_u
    X = np.column_stack([points, np.ones(len(points))]) @ T.T
    u = np.column_stack([pixels, np.ones(len(pixels))]) @ S.T
    rows = []
    for Xi, (ui, vi, _) in zip(X, u, strict=True):
        rows.append(np.concatenate([Xi, np.zeros(4), -ui * Xi]))
        rows.append(np.concatenate([np.zeros(4), Xi, -vi * Xi]))
    A = np.array(rows)
    _, singular, vt = np.linalg.svd(A)
    if singular[-2] < 1e-9 * singular[0]:
        raise InputError(
            f"camera {name!r}: its sightings do not determine it (the sphere centres it saw lie "
            "in one plane or line); give poses that spread the spheres in depth"
        )
    Pn = vt[-1].reshape(3, 4)
    P: FloatArray = np.linalg.inv(S) @ Pn @ T
    return P


def _decompose(P: FloatArray, name: str) -> tuple[FloatArray, FloatArray, FloatArray]:
    """K (positive focal lengths, K[2, 2] = 1), R (det 1) and the camera centre of ``P``."""
    # the sign of P is arbitrary: choose the one that puts the points in front of the camera
    if np.linalg.det(P[:, :3]) < 0:
        P = -P
    K, R, centre, *_ = cv2.decomposeProjectionMatrix(P)
    K = K / K[2, 2]
    flip = np.diag(np.sign(np.diag(K)))
    K, R = K @ flip, flip @ R
    if np.linalg.det(R) < 0 or not np.all(np.isfinite(K)):
        raise InputError(f"camera {name!r}: its sightings give no usable starting camera")
    position: FloatArray = (centre[:3] / centre[3]).ravel()
    return K, R, position


def _position_gradient(rvec: FloatArray, tvec: FloatArray) -> FloatArray:
    """(3, 6) the camera centre ``-R(rvec)ᵀ tvec``'s derivative by (rvec, tvec), numerically."""

    def centre(v: FloatArray) -> FloatArray:
        R, _ = cv2.Rodrigues(v[:3])
        value: FloatArray = -R.T @ v[3:]
        return value

    base = np.concatenate([rvec, tvec])
    gradient = np.empty((3, 6))
    for i in range(6):
        step = np.zeros(6)
        step[i] = 1e-7 * max(1.0, abs(base[i]))
        gradient[:, i] = (centre(base + step) - centre(base - step)) / (2 * step[i])
    return gradient


def _camera_vector(camera: CameraModel) -> FloatArray:
    """``camera`` as ``[f, cx, cy, rvec, tvec, k1, k2]`` (f: the mean of fx and fy)."""
    rvec, _ = cv2.Rodrigues(camera.R)
    return np.concatenate(
        [
            [(camera.K[0, 0] + camera.K[1, 1]) / 2, camera.K[0, 2], camera.K[1, 2]],
            np.ravel(rvec),
            camera.t,
            camera.distortion[:2],
        ]
    )


def sighting_jacobian(camera: CameraModel, centres: FloatArray, radii: FloatArray) -> FloatArray:
    """(2n, 7 + k) the derivative of the sightings' pixels (u, v interleaved) of spheres at
    ``centres`` (n, 3) m with ``radii`` (n,) m by ``[f, rvec, tvec]`` and, for a camera with
    radial distortion, its k radial coefficients (k1, and k2 where it is non-zero), by central
    differences: what each sighting would tell the adjustment about ``camera``."""
    base = _camera_vector(camera)
    terms = 2 if base[10] else (1 if base[9] else 0)
    columns = (0, 3, 4, 5, 6, 7, 8, 9, 10)[: 7 + terms]
    jacobian = np.empty((2 * len(centres), len(columns)))
    for k, i in enumerate(columns):
        step = 1e-6 * max(1.0, abs(base[i]))
        ahead, behind = base.copy(), base.copy()
        ahead[i] += step
        behind[i] -= step
        difference = _ellipse_centres(ahead, centres, radii) - _ellipse_centres(
            behind, centres, radii
        )
        jacobian[:, k] = difference.ravel() / (2 * step)
    return jacobian


def position_variance(information: FloatArray, camera: CameraModel) -> float:
    """m²: the trace of the camera centre's covariance, given the information matrix of
    :func:`sighting_jacobian`'s parameters (whitened: one unit per standard deviation of a
    pixel)."""
    covariance = np.linalg.pinv(information)
    rvec, _ = cv2.Rodrigues(camera.R)
    gradient = _position_gradient(np.ravel(rvec), camera.t)
    return float(np.trace(gradient @ covariance[1:7, 1:7] @ gradient.T))


def reprojection_errors(
    arm: ArmModel, data: CalibrationData, cameras: Mapping[str, CameraModel]
) -> dict[str, FloatArray]:
    """Each camera's reprojection errors (px, the lengths) of ``data``'s sightings through
    ``cameras`` at the read poses: the same model as the adjustment's (ellipse centres,
    radial distortion), for scoring cameras from elsewhere (the true ones, say)."""
    return {
        name: np.linalg.norm(error, axis=1)
        for name, (_, error) in reprojection_residuals(arm, data, cameras).items()
    }


def reprojection_residuals(
    arm: ArmModel,
    data: CalibrationData,
    cameras: Mapping[str, CameraModel],
    corrections: FloatArray | None = None,
) -> dict[str, tuple[FloatArray, FloatArray]]:
    """Each camera's sightings (N, 2) px and their reprojection errors, predicted minus seen
    (N, 2) px, through ``cameras`` at the read poses plus ``corrections`` (P, 4) rad."""
    problem = _Problem.of(arm, data)
    centres = problem.centres(np.zeros_like(data.poses) if corrections is None else corrections)
    residuals = {}
    for name in problem.names:
        params = _camera_vector(cameras[name])
        rows = problem.rows[name]
        predicted = _ellipse_centres(params, centres[rows], problem.radii[rows])
        residuals[name] = (problem.pixels[rows], predicted - problem.pixels[rows])
    return residuals


def sightings_by_camera(sightings: Sequence[SphereSighting]) -> dict[str, int]:
    """How many sightings each camera has."""
    counts: dict[str, int] = {}
    for sighting in sightings:
        counts[sighting.camera] = counts.get(sighting.camera, 0) + 1
    return counts
