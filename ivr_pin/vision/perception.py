"""Perception: two camera images in, the arm's joint angles and both targets out.

One frame pair goes through: colour blobs per view (:mod:`~ivr_pin.vision.segmentation`) → the
four joint spheres' centres (:mod:`~ivr_pin.vision.sphere_observation`) and the two orange
targets told apart (:mod:`~ivr_pin.vision.targets`) → the joint angles fitted to every visible
sphere with the robot model (:class:`~ivr_pin.vision.joint_state.JointStateEstimator`) → the
targets triangulated
(:mod:`~ivr_pin.vision.triangulation`) and filtered over time
(:class:`~ivr_pin.vision.target_filter.TargetFilter`). Beside it runs the 2020 report's
pipeline as the baseline: orthographic fusion of the two views and arctan2 joint angles.

Positions are in the base frame (joint 1), metres; angles in radians; pixels in OpenCV's
convention. Nothing here reads ground truth or imports mujoco.
"""

import dataclasses
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from ivr_pin.camera import CameraModel
from ivr_pin.drive import DriveProfile
from ivr_pin.errors import InputError
from ivr_pin.ground_truth import BOX_HALF_SIZES
from ivr_pin.joint_vectors import FloatArray
from ivr_pin.model import JOINT_SPHERES, ArmModel
from ivr_pin.vision.arm_shape import ArmShape, arm_is_dark
from ivr_pin.vision.blob import blob_edges
from ivr_pin.vision.blob_memory import BlobMemory
from ivr_pin.vision.circle_fit import fit_arc
from ivr_pin.vision.interacting_target_filter import (
    AGILE_JERK_PROCESS_NOISE,
    InteractingTargetFilter,
)
from ivr_pin.vision.joint_state import JointStateEstimator
from ivr_pin.vision.link_angles import joint_angles_arctan2
from ivr_pin.vision.segmentation import checked_image, find_blobs, shows_colour
from ivr_pin.vision.silhouette import SphereSilhouette, sphere_silhouettes
from ivr_pin.vision.silhouette_joint_state import SilhouetteJointEstimator
from ivr_pin.vision.sphere_observation import SphereObservation, observe_spheres
from ivr_pin.vision.target_filter import (
    ConstantVelocityFilter,
    FilteredTarget,
    TargetFilter,
    TargetView,
)
from ivr_pin.vision.targets import TargetObservation, classify_targets
from ivr_pin.vision.triangulation import orthographic_fusion, triangulate
from ivr_pin.vision.undistortion import Undistortion
from ivr_pin.vision.visibility import (
    Body,
    BoxBody,
    LinkBody,
    SphereBody,
    SphereVisibility,
    predict_views,
)

SPHERE_RADII = {"yellow": 0.7, "blue": 0.6, "green": 0.4, "red": 0.3}
"""Radii of the arm's joint spheres, m (urdf/ivr_arm.urdf)."""
TARGET_RADIUS = 0.4
"""Radius of the orange target sphere, m."""
BOX_HALF_DIAGONAL = float(np.linalg.norm(BOX_HALF_SIZES))
"""Half the diagonal of the orange box, m: the radius of the sphere that encloses it."""

Image = npt.NDArray[np.uint8]

STALE_AFTER_S = 0.5 / 30
"""s: an image taken more than this before the estimate's time is stale (half a frame at the
World's 30 Hz): fused with a fresh view, a three-frame-old one put the sphere 0.19 m off."""
REACQUIRE_EVERY = 10
"""While something expected is missing, search a camera's whole frame every this many frames
(the other frames search only the regions of interest around the predictions)."""
STATIC_EVERY = 10
"""The joint spheres no joint moves (yellow on the base, blue on joint 1's axis) tell the joint
fit nothing; only the report's baseline uses them. Outside full-frame searches they are looked
for every this many frames and keep their last observation in between, as long as their colour
still shows at their centres (a blank frame or the arm passing in front makes them looked for
at once): that takes them out of the searched area of most frames."""
ROI_MARGIN_PX = 12.0
"""Margin around a predicted blob's circle, px: a frame's motion and the prediction's error."""
OVERLAP_MARGIN_PX = 1.0
"""How close (px, beyond touching) a joint sphere's image may come to the orange sphere's seen
image (or, before the box's filter has a position, to the box's enclosing circle) and still be
used in the joint fit."""
RADIUS_MIN_ARC = 0.85
"""The least share of the circle the orange sphere's outline must follow for its radius to be
read (:func:`_outline_radius`): a whole one follows 0.9–0.97 of it; cut by a link, 0.7."""
RADIUS_EVERY = 5
"""While two views see the orange sphere its outline's radius is read every this many frames
(for its filter to learn each camera's radius bias); seen by one, every frame."""
CONFIDENT_STD = 0.02
"""rad: :attr:`Estimate.confident` holds where every joint's standard deviation is within this
(the joint fit's target error)."""
LINK_RADII = {("yellow", "blue"): 0.35, ("blue", "green"): 0.2, ("green", "red"): 0.1}
"""The links between the joint spheres and their radii, m (urdf/ivr_arm.urdf): what, besides
the spheres and the targets, can stand in front of a joint sphere."""
MIN_VISIBLE_FRACTION = 0.4
"""A joint sphere is used in the joint fit only where at least this share of its image is
predicted to show (:mod:`~ivr_pin.vision.visibility`): a smaller part has too short an outline
to place the centre to a fraction of a pixel."""
CONTAMINATING = frozenset({"sphere", "box"})
"""The bodies that, standing in front of a joint sphere and touching its image, take it out of
the joint fit however much of it shows: the orange targets, which are not part of the arm
model (a joint sphere behind another joint sphere or a link keeps its cut outline, which the
trimmed circle fit handles)."""
BOX_TOUCHED_MIN_VISIBLE = 0.5
"""The least share of the orange sphere that must show in a view the box's image touches for
that view's pixel to be fused at all (at :data:`BOX_TOUCHED_PIXEL_STD`, not triangulated)."""
BOX_TOUCHED_PIXEL_STD = 1.0
"""px: the standard deviation the sphere's filter gives the pixel of a view the box's image
touches (its centre from the sphere's arc in the merged outline). On the soak's hop at 394 s
(seed 0, strict QP), with 56–97 % of the sphere showing beside the box in camera2, that pixel
was within 0.37 px of the true centre's image over 1.7 s; left out, camera1 alone had no depth
(its outline cut by the end effector) and the estimate ran 0.9 m along its ray."""
TARGET_CONTAMINATING = frozenset({"box"})
"""The bodies that, standing in front of the orange sphere and touching its image in a view,
take that view's pixel of it out of the sphere's filter: the box's outline, of the same colour,
cuts the sphere's, and the circle found in what is left drifts with the part hidden (a depth
error, and a velocity, that the other view alone could not correct). A joint sphere or a link
in front cuts it with another colour, which the trimmed circle fit handles as long as at least
:data:`MIN_VISIBLE_FRACTION` of it shows (else the view is left out as well)."""


@dataclass(frozen=True, eq=False)
class Estimate:
    """What perception makes of one frame pair at time ``t`` (s).

    The report's baseline (:attr:`q_baseline`, :attr:`sphere_baseline`) is worked out when it
    is first read: a closed loop never needs it. It assumes the original world's two cameras
    (the first two, looking along −x and +y, see
    :func:`~ivr_pin.vision.triangulation.orthographic_fusion`) and is NaN with any others.

    Attributes:
        t: the frames' time, s.
        q: joint angles fitted with the robot model, rad.
        joint1_observable: False where the images hardly show joint 1 (the arm upright, links
            2 and 3 in line, joint 2 near ±π/2): q[0] is then its filter's prediction.
        reprojection_rms_px: how well the fitted arm explains the sphere blobs, px.
        sphere: the orange sphere's filtered position and velocity.
        box: the orange box's filtered position and velocity.
        hidden: (camera, object) pairs not seen in this frame pair, or left out of the joint
            fit: a joint sphere predicted hidden or touched by a target in front of it
            (:attr:`occluded`), one gated out as an outlier (:attr:`rejected`), or whose blob
            was not found.
        views: each camera's target observation (which blob is the sphere, which the box).
        dropped: the cameras whose frame was dropped (given as ``None``).
        q_covariance: (4, 4) rad², the joint fit's covariance (see
            :attr:`JointStateEstimate.covariance`): how sure the estimate is. Its diagonal's
            square roots are :attr:`q_std`; :attr:`confident` sums it up.
        visibility: what each camera was predicted to show of each joint sphere, by camera
            and sphere, before the images were looked at (from the last joint estimate or the
            command, and the targets' filters; :mod:`~ivr_pin.vision.visibility`).
        occluded: the (camera, sphere) pairs the prediction left out of the joint fit (less
            than :data:`MIN_VISIBLE_FRACTION` showing, or a target in front touching it), and
            ``(camera, "sphere")`` where the orange sphere's pixel in that view was left out of
            its filter (the box in front touching it, or less than
            :data:`MIN_VISIBLE_FRACTION` of it predicted to show; see
            :data:`TARGET_CONTAMINATING`).
        rejected: the (camera, sphere) pairs the joint fit's outlier gate left out
            (:attr:`JointStateEstimate.rejected`).
        stale: the cameras whose image was taken too long before the estimate's time to be
            used (see :meth:`Perception.perceive`); left out like dropped ones.
    """

    t: float
    q: FloatArray
    joint1_observable: bool
    reprojection_rms_px: float
    sphere: FilteredTarget
    box: FilteredTarget
    hidden: tuple[tuple[str, str], ...]
    views: Mapping[str, TargetObservation] = field(repr=False)
    report: Callable[[], tuple[FloatArray, FloatArray]] = field(repr=False)
    """Works out the report's baseline figures (what :attr:`q_baseline` and
    :attr:`sphere_baseline` return)."""
    dropped: tuple[str, ...] = ()
    q_covariance: FloatArray = field(default_factory=lambda: np.full((4, 4), np.nan), repr=False)
    visibility: Mapping[str, Mapping[str, SphereVisibility]] = field(
        default_factory=dict, repr=False
    )
    occluded: tuple[tuple[str, str], ...] = ()
    rejected: tuple[tuple[str, str], ...] = ()
    stale: tuple[str, ...] = ()
    _report: list[tuple[FloatArray, FloatArray]] = field(
        repr=False, init=False, default_factory=list
    )

    @property
    def q_std(self) -> FloatArray:
        """(4,) rad: each joint angle's standard deviation, from :attr:`q_covariance`."""
        std: FloatArray = np.sqrt(np.diagonal(self.q_covariance))
        return std

    @property
    def confident(self) -> bool:
        """Whether every joint's standard deviation is within :data:`CONFIDENT_STD` rad (False
        where it is unknown)."""
        return bool(np.all(self.q_std <= CONFIDENT_STD))

    @property
    def q_baseline(self) -> FloatArray:
        """The report's arctan2 joint angles from orthographic fusion (joint1 = 0), rad; NaN
        where a sphere they need was not seen, or with cameras other than the original's."""
        return self._report_figures()[0]

    @property
    def sphere_baseline(self) -> FloatArray:
        """The report's orthographic-fusion position of the sphere, m (NaN if unseen, or with
        cameras other than the original's)."""
        return self._report_figures()[1]

    def _report_figures(self) -> tuple[FloatArray, FloatArray]:
        if not self._report:
            self._report.append(self.report())
        return self._report[0]


@dataclass(frozen=True, eq=False)
class _FrameGeometry:
    """What one camera should see in a frame, from the last estimates (see
    :meth:`Perception._frame_geometry`).

    Attributes:
        sphere_radii: each joint sphere's image radius, px (NaN where unknown).
        sphere_expected: what each joint sphere's blob should be: its perspective silhouette
            (an ellipse, see :mod:`~ivr_pin.vision.silhouette`), or NaN where unknown.
        sphere_pixels: (4, 2) the joint spheres' centres, px, in :data:`JOINT_SPHERES` order.
        target_radii: the image radius of the target sphere and of the box's enclosing circle
            for each target with a filter, px, or None for neither.
        target_pixels: each filtered target's predicted centre, px.
    """

    sphere_radii: dict[str, float]
    sphere_expected: dict[str, SphereSilhouette | float]
    sphere_pixels: FloatArray
    target_radii: dict[str, float] | None
    target_pixels: dict[str, FloatArray]


class Perception:
    """The vision pipeline, with the state it carries from frame to frame.

    That state: the last joint estimate and the targets' filters (for the predictions, the
    regions of interest and the expected radii), and, per camera, the last frame's coloured
    regions (:class:`~ivr_pin.vision.blob_memory.BlobMemory`) and joint-sphere observations, so
    that what repeats (the still yellow sphere, most of the time) is not segmented or fitted
    again; they change no estimate, only its cost (but for the still spheres, which keep their
    last observation between searches; see :data:`STATIC_EVERY`).

    A camera with lens distortion has its images resampled to its pinhole's first
    (:class:`~ivr_pin.vision.undistortion.Undistortion`); :attr:`cameras` holds the pinholes,
    in which every pixel this class reports is.

    Args:
        cameras: the calibrated cameras by name (two or more), as the world exports them or
            as ``ivr-pin calibrate`` estimates them.
        arm: the robot model; ``None`` loads the bundled arm.
        regions_of_interest: search each frame only in rectangles around the blobs predicted
            from the last estimates (and the whole frame now and then while something expected
            is missing, see :data:`REACQUIRE_EVERY`). False searches every frame whole.
        reuse_last_frame: keep each camera's coloured regions and joint-sphere observations of
            the last frame, so that a region or a sphere's blob that repeats keeps its blobs
            or its centre, and the still spheres are looked for only every
            :data:`STATIC_EVERY` frames. False looks at every frame afresh.
        drive: the arm's drive, in a closed loop that passes its commands: the joint fit then
            predicts the arm where the drive's reference has taken it (see
            :class:`~ivr_pin.vision.joint_state.JointStateEstimator`), as the World exports it
            (``World.drive``).
        stale_after_s: an image taken more than this before the estimate's time is stale and
            left out (:meth:`perceive`'s ``taken``), s; default half a frame at 30 Hz.
    """

    def __init__(
        self,
        cameras: Mapping[str, CameraModel],
        arm: ArmModel | None = None,
        *,
        regions_of_interest: bool = True,
        reuse_last_frame: bool = True,
        drive: DriveProfile | None = None,
        stale_after_s: float = STALE_AFTER_S,
    ) -> None:
        if len(cameras) < 2:
            raise InputError(f"perception needs at least two cameras; got {list(cameras)}")
        if not (math.isfinite(stale_after_s) and stale_after_s >= 0):
            raise InputError(f"stale_after_s must be a finite number ≥ 0; got {stale_after_s!r}")
        self.stale_after_s = float(stale_after_s)
        self._undistortions = {
            name: Undistortion(camera) for name, camera in cameras.items() if camera.distorted
        }
        self.cameras = {name: camera.pinhole for name, camera in cameras.items()}
        self.arm = ArmModel() if arm is None else arm
        self.regions_of_interest = bool(regions_of_interest)
        self.reuse_last_frame = bool(reuse_last_frame)
        # a dark arm shows no joint colours: its pose is fitted to its outline instead
        self.dark_arm = arm_is_dark(self.arm)
        self.joint_state: JointStateEstimator | SilhouetteJointEstimator = (
            SilhouetteJointEstimator(self.arm, self.cameras, drive=drive)
            if self.dark_arm
            else JointStateEstimator(self.arm, self.cameras, drive=drive)
        )
        self._shape = ArmShape(self.arm) if self.dark_arm else None
        # the sphere's filter follows its acceleration and jerk (seen by one camera alone, its
        # depth is the prediction's, and paths curve) and reads its depth from its outline's
        # radius too; a smooth and an agile model, mixed (ivr_pin.vision.target_filter, and
        # interacting_target_filter)
        self.sphere_filter = InteractingTargetFilter(
            [
                TargetFilter("jerk", target_radius=TARGET_RADIUS),
                TargetFilter("jerk", AGILE_JERK_PROCESS_NOISE, target_radius=TARGET_RADIUS),
            ]
        )
        self.box_filter = ConstantVelocityFilter()
        self._q = np.zeros(self.arm.nq)
        self._frames_since_full: dict[str, int] = {}
        self._spheres: dict[str, dict[str, SphereObservation]] = {}  # last frame's, per camera
        # each camera's coloured regions of the last frame: one that repeats keeps its blobs
        self._memories = {name: BlobMemory() for name in self.cameras}
        fixed = (
            self.joint_state.fixed_spheres
            if isinstance(self.joint_state, JointStateEstimator)
            else frozenset()
        )
        self._static = fixed & set(JOINT_SPHERES)
        self._moving = tuple(s for s in SPHERE_RADII if s not in self._static)
        self._moving_rows = [list(SPHERE_RADII).index(s) for s in self._moving]
        self._still_silhouettes: dict[str, dict[str, SphereSilhouette | None]] = {}
        self._frame = 0  # frames since the last reset
        self._first_two = tuple(self.cameras)[:2]  # the views of the report's baseline
        self._baseline_applies = _original_layout([self.cameras[n] for n in self._first_two])
        # each camera's P (3 rows) and the depth row of [R | t], stacked: (4 × cameras, 4)
        self._rows = np.vstack(
            [
                np.vstack([camera.P, np.append(camera.R[2], camera.t[2])])
                for camera in self.cameras.values()
            ]
        )
        self._focal_y = np.array([camera.K[1, 1] for camera in self.cameras.values()])

    def reset(self, q: npt.ArrayLike | None = None) -> None:
        """Forget everything: the next frame starts from ``q`` (default: the stretched pose)."""
        self._q = np.zeros(self.arm.nq) if q is None else np.array(q, dtype=np.float64)
        self.joint_state.reset(None if q is None else self._q)  # None: no idea of the pose
        self.sphere_filter.reset()
        self.box_filter.reset()
        self._frames_since_full = {}
        self._spheres = {}
        self._memories = {name: BlobMemory() for name in self.cameras}
        self._frame = 0

    @property
    def sphere_observations(self) -> dict[str, dict[str, SphereObservation]]:
        """Each camera's joint-sphere observations of the last frame it saw, by camera and
        sphere (a copy; empty after :meth:`reset`)."""
        return {name: dict(seen) for name, seen in self._spheres.items()}

    def perceive_still(self, images: Mapping[str, Image], t: float = 0.0) -> Estimate:
        """Estimate the arm and the targets from one image per camera with no history: a still.

        Forgets everything first (no idea of the pose), then looks twice at the same images:
        the second pass fits the spheres' outlines with their silhouettes predicted where the
        first pass found the arm (a cold start has none).
        """
        self.reset()
        self.perceive(images, t)
        return self.perceive(images, t)

    def perceive(
        self,
        images: Mapping[str, Image | None],
        t: float,
        q_command: npt.ArrayLike | None = None,
        *,
        taken: Mapping[str, float] | None = None,
    ) -> Estimate:
        """Estimate the arm and the targets at time ``t`` (s) from one image per camera.

        Args:
            images: one RGB image per camera, by camera name; ``None`` for a camera whose frame
                was dropped (everything it would have shown counts as hidden, and the camera is
                listed in ``Estimate.dropped``).
            t: the time of the estimate, s: when the frames were taken.
            q_command: in a closed loop, the joint position command (rad) the arm has been
                following since the previous frame: the joint fit predicts the arm there (see
                :meth:`JointStateEstimator.update`).
            taken: when each camera's image was taken, s, where that is not ``t`` (a camera
                absent here took its image at ``t``). An image taken more than
                ``stale_after_s`` before ``t`` is stale: it shows the arm and the targets where
                they were, and is left out as a dropped one would be (listed in
                ``Estimate.stale``) rather than fused with the fresh views.

        Raises:
            InputError: an image is missing for a camera, or is not an H×W×3 uint8 array of
                the camera's size; a ``q_command`` that is not a finite (4,) array; a time in
                ``taken`` that is not finite or is after ``t``.
        """
        missing = [name for name in self.cameras if name not in images]
        if missing:
            raise InputError(
                f"no image from camera(s) {missing}; got images from {list(images)} (pass None "
                "for a camera whose frame was dropped)"
            )
        dropped = tuple(name for name in self.cameras if images[name] is None)
        stale = self._stale(images, t, taken)
        if stale:
            images = {name: None if name in stale else image for name, image in images.items()}
        for name, image in images.items():
            if name in self.cameras and image is not None:
                self._check_image(name, image)
        if self._undistortions:
            images = {
                name: image
                if image is None or name not in self._undistortions
                else self._undistortions[name].image(image)
                for name, image in images.items()
            }
        if isinstance(self.joint_state, SilhouetteJointEstimator):
            estimate = self._perceive_dark(self.joint_state, images, t, q_command, dropped)
            return dataclasses.replace(estimate, stale=stale) if stale else estimate
        sphere_pixels: dict[str, dict[str, FloatArray | None]] = {}
        views: dict[str, TargetObservation] = {}
        hidden: list[tuple[str, str]] = []
        geometry = self._frame_geometry(t)
        visibility, target_visibility = self._visibility(t, q_command)
        occluded: list[tuple[str, str]] = []
        refresh = self._frame % STATIC_EVERY == 0  # look for the still spheres this frame
        self._frame += 1
        for name, frame in geometry.items():
            expected = frame.sphere_expected
            before = self._spheres.get(name) if self.reuse_last_frame else None
            image = images[name]
            if image is None:
                # a dropped frame shows nothing; the last frame's spheres stay for the next one
                sphere_pixels[name] = dict.fromkeys(JOINT_SPHERES)
                views[name] = classify_targets([], frame.target_pixels, frame.target_radii)
                hidden += [(name, s) for s in JOINT_SPHERES]
                hidden += [(name, "sphere"), (name, "box")]
                continue
            kept: frozenset[str] = frozenset()
            if not refresh and before is not None and self._still_there(image, before):
                kept = self._static
            regions = self._regions(name, frame, kept)
            memory = self._memories[name] if self.reuse_last_frame else None
            blobs = find_blobs(image, regions=regions, memory=memory)
            # a sphere whose blob is the same as last frame's keeps its centre (no new fit)
            spheres = observe_spheres(blobs, expected, before)
            if regions is not None and before is not None:
                spheres.update({sphere: before[sphere] for sphere in kept})
            targets_seen = len(blobs.get("orange", []))
            if regions is not None and (
                not all(o.visible for o in spheres.values()) or targets_seen < 2
            ):
                # something expected is missing: look at the whole frame now and then
                since = self._frames_since_full.get(name, 0) + 1
                if since >= REACQUIRE_EVERY:
                    blobs = find_blobs(image, memory=memory)
                    spheres = observe_spheres(blobs, expected, before)
                    since = 0
                self._frames_since_full[name] = since
            elif regions is None:
                self._frames_since_full[name] = 0
            self._spheres[name] = spheres
            view = views[name] = classify_targets(
                blobs.get("orange", []), frame.target_pixels, frame.target_radii
            )
            predicted = visibility.get(name, {})
            blocked = [s for s, seen in predicted.items() if not _usable(seen)]
            occluded += [(name, s) for s in blocked]
            check_box = not self.box_filter.initialised  # no box position to predict with
            sphere_pixels[name] = {
                sphere: (
                    obs.centroid
                    if obs.visible
                    and sphere not in blocked
                    and not _overlaps_a_target(obs, frame, view, check_box)
                    else None
                )
                for sphere, obs in spheres.items()
            }
            hidden += [(name, s) for s, pixel in sphere_pixels[name].items() if pixel is None]
            hidden += [
                (name, obj) for obj in ("sphere", "box") if _centre(views[name], obj) is None
            ]

        # yellow sits on the base and never moves: it says nothing about q, and the base
        # hides part of it, so its centre is the least precise (it still anchors the baseline)
        fit = self.joint_state.update(
            {
                name: {s: px for s, px in seen.items() if s != "yellow"}
                for name, seen in sphere_pixels.items()
            },
            t=t,
            q_command=q_command,
        )
        self._q = fit.q
        hidden += [pair for pair in fit.rejected if pair not in hidden]
        sphere, box, spoilt_views = self._update_targets(t, views, target_visibility)
        occluded += spoilt_views
        return Estimate(
            t=t,
            q=fit.q,
            joint1_observable=fit.joint1_observable,
            reprojection_rms_px=fit.reprojection_rms_px,
            sphere=sphere,
            box=box,
            hidden=tuple(hidden),
            views=views,
            dropped=dropped,
            q_covariance=fit.covariance,
            visibility=visibility,
            occluded=tuple(occluded),
            rejected=fit.rejected,
            stale=stale,
            report=lambda: self._baselines(sphere_pixels, views),
        )

    # -- internals ------------------------------------------------------------------------

    def _stale(
        self, images: Mapping[str, Image | None], t: float, taken: Mapping[str, float] | None
    ) -> tuple[str, ...]:
        """The cameras whose image (not a dropped one) was taken more than
        ``stale_after_s`` before ``t``."""
        if not taken:
            return ()
        stale = []
        for name, when in taken.items():
            if not (isinstance(when, int | float) and math.isfinite(when)):
                raise InputError(f"taken[{name!r}] must be a finite time, s; got {when!r}")
            if when > t + 1e-9:
                raise InputError(
                    f"the image from {name!r} was taken at {when} s, after the estimate's time "
                    f"{t} s"
                )
            fresh = t - when <= self.stale_after_s
            if name in self.cameras and images.get(name) is not None and not fresh:
                stale.append(name)
        return tuple(stale)

    def _check_image(self, name: str, image: Image) -> None:
        """An RGB image of the camera's size: pixels are read with the camera's intrinsics, and
        an image of another size would be misread."""
        checked_image(image)
        camera = self.cameras[name]
        if image.shape[:2] != (camera.height, camera.width):
            raise InputError(
                f"the image from {name!r} has shape {image.shape}; the camera's image is "
                f"({camera.height}, {camera.width}, 3)"
            )

    def _perceive_dark(
        self,
        joint_state: SilhouetteJointEstimator,
        images: Mapping[str, Image | None],
        t: float,
        q_command: npt.ArrayLike | None,
        dropped: tuple[str, ...],
    ) -> Estimate:
        """:meth:`perceive` for the dark arm: the joints from its outline
        (:class:`~ivr_pin.vision.silhouette_joint_state.SilhouetteJointEstimator`), the orange
        targets as for the coloured arm; the report's baseline, which needs the joints'
        colours, is NaN."""
        geometry = self._frame_geometry(t)
        _, target_visibility = self._visibility(t, q_command)
        self._frame += 1
        views: dict[str, TargetObservation] = {}
        hidden: list[tuple[str, str]] = []
        every_sphere = frozenset(SPHERE_RADII)
        for name, frame in geometry.items():
            image = images[name]
            if image is None:
                views[name] = classify_targets([], frame.target_pixels, frame.target_radii)
                hidden += [(name, "sphere"), (name, "box")]
                continue
            memory = self._memories[name] if self.reuse_last_frame else None
            regions = self._regions(name, frame, every_sphere)
            blobs = find_blobs(image, ("orange",), regions=regions, memory=memory)
            if regions is not None and len(blobs["orange"]) < 2:
                # a target expected is missing: look at the whole frame now and then
                since = self._frames_since_full.get(name, 0) + 1
                if since >= REACQUIRE_EVERY:
                    blobs = find_blobs(image, ("orange",), memory=memory)
                    since = 0
                self._frames_since_full[name] = since
            elif regions is None:
                self._frames_since_full[name] = 0
            views[name] = classify_targets(blobs["orange"], frame.target_pixels, frame.target_radii)
            hidden += [
                (name, obj) for obj in ("sphere", "box") if _centre(views[name], obj) is None
            ]
        fit = joint_state.update(
            {name: images[name] for name in self.cameras}, t=t, q_command=q_command
        )
        self._q = fit.q
        sphere, box, occluded = self._update_targets(t, views, target_visibility)
        nothing = np.full(self.arm.nq, np.nan), np.full(3, np.nan)
        return Estimate(
            t=t,
            q=fit.q,
            joint1_observable=fit.joint1_observable,
            reprojection_rms_px=fit.reprojection_rms_px,
            sphere=sphere,
            box=box,
            hidden=tuple(hidden),
            views=views,
            dropped=dropped,
            q_covariance=fit.covariance,
            occluded=tuple(occluded),
            report=lambda: nothing,
        )

    def _update_targets(
        self,
        t: float,
        views: Mapping[str, TargetObservation],
        target_visibility: Mapping[str, SphereVisibility],
    ) -> tuple[FilteredTarget, FilteredTarget, list[tuple[str, str]]]:
        """Both targets' filters updated with this frame's views; and the ``(camera, "sphere")``
        pairs whose pixel of the orange sphere was left out (see :attr:`Estimate.occluded`)."""
        spoilt = [
            name
            for name, seen in target_visibility.items()
            if _centre(views[name], "sphere") is not None and not _target_usable(seen)
        ]
        weak = frozenset(name for name in spoilt if _box_touched_usable(target_visibility[name]))
        left_out = [(name, "sphere") for name in spoilt if name not in weak]
        # an outline something nearer touches is cut where it enters: its circle's centre
        # holds (the trimmed fit), its radius does not (see _outline_radius)
        cut = frozenset(name for name, seen in target_visibility.items() if seen.touched_by)
        sphere = self.sphere_filter.update(
            t, *self._target_measurement(views, "sphere", frozenset(spoilt) - weak, weak, cut)
        )
        box = self.box_filter.update(t, *self._target_measurement(views, "box"))
        return sphere, box, left_out

    def _visibility(
        self, t: float, q_command: npt.ArrayLike | None
    ) -> tuple[dict[str, dict[str, SphereVisibility]], dict[str, SphereVisibility]]:
        """What each camera should show of each joint sphere, and of the orange sphere, at
        ``t`` (:func:`~ivr_pin.vision.visibility.predict_views`): the arm where the command it
        follows has taken it (:meth:`JointStateEstimator.expected_pose`; else at the last
        estimate), the targets at their filters' predictions.

        The joint spheres' part is empty before the estimate has a pose and after a cold reset
        (no idea of the pose: nothing can be predicted); the orange sphere's is empty until its
        filter has a position, and has the arm in front of it only where the pose is known.
        Whatever stands in front hides part of the orange sphere (a joint sphere and its link
        can cover nearly all of it, and the sliver left has no outline to place the centre
        by); only the box spoils it however much shows (:data:`TARGET_CONTAMINATING`)."""
        spheres: list[SphereBody] = []
        scene: list[Body] = []
        if not self.joint_state.cold and self._shape is not None:
            q = self._q if q_command is None else self.joint_state.expected_pose(q_command, t)
            scene = _shape_bodies(self._shape, q)
        elif not self.joint_state.cold:
            q = self._q if q_command is None else self.joint_state.expected_pose(q_command, t)
            positions = self.arm.frame_positions(q)
            # yellow is left out of the joint fit: it only stands in front of the others
            spheres = [
                SphereBody(s, positions[s], r) for s, r in SPHERE_RADII.items() if s != "yellow"
            ]
            scene = [
                SphereBody("yellow", positions["yellow"], SPHERE_RADII["yellow"]),
                *(
                    LinkBody(f"{a}-{b}", positions[a], positions[b], r, (a, b))
                    for (a, b), r in LINK_RADII.items()
                ),
            ]
        target = None
        if self.sphere_filter.initialised:
            target = SphereBody("sphere", self.sphere_filter.predict(t), TARGET_RADIUS)
        if self.box_filter.initialised:
            scene.append(BoxBody("box", self.box_filter.predict(t), np.array(BOX_HALF_SIZES)))
        if not spheres and target is None:
            return {}, {}
        # the joint spheres and the orange sphere, each against all the other bodies
        views = predict_views(
            self.cameras, spheres if target is None else [*spheres, target], scene
        )
        joints = (
            {name: {s: v for s, v in seen.items() if s != "sphere"} for name, seen in views.items()}
            if spheres
            else {}
        )
        sphere = {} if target is None else {name: seen["sphere"] for name, seen in views.items()}
        return joints, sphere

    def _still_there(self, image: Image, before: Mapping[str, SphereObservation]) -> bool:
        """Whether every still sphere seen last frame still shows its colour at its centre (a
        blank or black frame, or the arm passing in front, would not)."""
        for sphere in self._static:
            centre = before[sphere].centroid
            if centre is None or not shows_colour(image, centre, sphere):
                return False
        return True

    def _frame_geometry(self, t: float) -> dict[str, _FrameGeometry]:
        """What each camera should see at ``t``: the joint spheres at the last estimate, the
        targets at their filters' predictions.

        One kinematics pass and one projection (of every point into every camera) for
        everything a frame needs (the regions of interest, the expected radii, the targets'
        expected pixels and radii): computed once here instead of again by each use.
        """
        positions = self.arm.frame_positions(self._q)
        points = [positions[name] for name in SPHERE_RADII]
        radii = list(SPHERE_RADII.values())
        sized: list[str] = []  # targets with a filter: their radius at the last update's position
        predicted: list[str] = []  # targets with a filter: their position predicted for t
        filters = (
            ("sphere", self.sphere_filter, TARGET_RADIUS),
            ("box", self.box_filter, BOX_HALF_DIAGONAL),
        )
        for obj, target_filter, radius in filters:
            if target_filter.t is not None:
                points.append(target_filter.predict(target_filter.t))
                radii.append(radius)
                sized.append(obj)
        for obj, target_filter, _ in filters:
            if target_filter.initialised:
                points.append(target_filter.predict(t))
                radii.append(math.nan)  # a position only: no radius wanted
                predicted.append(obj)
        xyz, sizes = np.array(points), np.array(radii)
        spheres, targets = len(SPHERE_RADII), len(SPHERE_RADII) + len(sized)
        # per camera the rows of P (the homogeneous image) and the depth row of [R | t], for
        # every camera at once: one product instead of a few per camera
        images = (xyz @ self._rows[:, :3].T + self._rows[:, 3]).reshape(len(xyz), -1, 4)
        depth = images[..., 3]
        with np.errstate(divide="ignore", invalid="ignore"):
            # a sphere's image radius, as long as the camera is outside it
            image_radii = np.where(
                depth > sizes[:, None], self._focal_y * sizes[:, None] / depth, np.nan
            )
            pixels = images[..., :2] / depth[..., None]
        pixels = np.where(depth[..., None] > 0, pixels, np.nan)  # behind the camera: no image
        geometry = {}
        sphere_sizes = sizes[:spheres]
        for index, (name, radii_seen) in enumerate(
            zip(self.cameras, image_radii.T.tolist(), strict=True)
        ):
            seen = pixels[:, index]
            still = self._still_silhouettes.get(name)
            if still is None:  # the still spheres' silhouettes never change: made once
                still = self._still_silhouettes[name] = dict(
                    zip(
                        SPHERE_RADII,
                        sphere_silhouettes(self.cameras[name], xyz[:spheres], sphere_sizes),
                        strict=True,
                    )
                )
            silhouettes = dict(
                zip(
                    self._moving,
                    sphere_silhouettes(
                        self.cameras[name], xyz[self._moving_rows], sphere_sizes[self._moving_rows]
                    ),
                    strict=True,
                )
            )
            geometry[name] = _FrameGeometry(
                sphere_radii=dict(zip(SPHERE_RADII, radii_seen[:spheres], strict=True)),
                sphere_expected={
                    sphere: math.nan if silhouette is None else silhouette
                    for sphere in SPHERE_RADII
                    for silhouette in (silhouettes.get(sphere, still[sphere]),)
                },
                sphere_pixels=seen[:spheres],
                target_radii=dict(zip(sized, radii_seen[spheres:targets], strict=True)) or None,
                target_pixels=dict(zip(predicted, seen[targets:], strict=True)),
            )
        return geometry

    def _regions(
        self, name: str, frame: _FrameGeometry, skip: frozenset[str] = frozenset()
    ) -> list[tuple[int, int, int, int]] | None:
        """Rectangles around every predicted blob but the joint spheres in ``skip``, or None
        for the whole frame.

        The whole frame is searched until both targets' filters have seen them (the first
        frames), and always without :attr:`regions_of_interest`.
        """
        if not self.regions_of_interest:
            return None
        target_pixels = frame.target_pixels
        if name not in self._frames_since_full or len(target_pixels) < 2:
            return None
        circles = [
            (centre, radius)
            for centre, (sphere, radius) in zip(
                frame.sphere_pixels, frame.sphere_radii.items(), strict=True
            )
            if sphere not in skip
        ]
        target_radii = frame.target_radii or {}
        circles += [(target_pixels[o], target_radii.get(o, 20.0)) for o in ("sphere", "box")]
        regions = []
        for centre, radius in circles:
            u, v = centre.tolist()
            if not (math.isfinite(u) and math.isfinite(v) and math.isfinite(radius)):
                return None
            half = 1.5 * radius + ROI_MARGIN_PX
            x0, y0 = int(u - half), int(v - half)
            regions.append((x0, y0, int(2 * half) + 1, int(2 * half) + 1))
        return regions

    def _target_measurement(
        self,
        views: Mapping[str, TargetObservation],
        obj: str,
        left_out: frozenset[str] = frozenset(),
        weak: frozenset[str] = frozenset(),
        cut: frozenset[str] = frozenset(),
    ) -> tuple[FloatArray | None, list[TargetView]]:
        """The target's triangulated position (None unless two or more views saw it), and
        each view's pixel of it: what the filter fuses (the pixels alone where one camera saw
        it, or where the fix fails the filter's gate). The cameras in ``left_out`` count as
        not seeing it; those in ``weak`` give their pixel alone, last, with
        :data:`BOX_TOUCHED_PIXEL_STD`, and are not triangulated; those in ``cut`` (an outline
        something nearer touches) give no radius."""
        seen = [
            (name, self.cameras[name], _centre(view, obj), view)
            for name, view in views.items()
            if name not in left_out and name not in weak
        ]
        pairs = [(camera, pixel) for _, camera, pixel, _ in seen if pixel is not None]
        # the sphere's radius where its filter uses it: one view's depth, and now and then in
        # two views to learn each camera's bias (a free circle fit per view is not free)
        radii = obj == "sphere" and (len(pairs) == 1 or self._frame % RADIUS_EVERY == 0)
        target_views = [
            TargetView(
                camera, pixel, _outline_radius(view) if radii and name not in cut else math.nan
            )
            for name, camera, pixel, view in seen
            if pixel is not None
        ]
        for name in sorted(weak):
            pixel = _centre(views[name], obj)
            if pixel is not None:
                target_views.append(
                    TargetView(self.cameras[name], pixel, pixel_std=BOX_TOUCHED_PIXEL_STD)
                )
        return self._triangulate(pairs), target_views

    def _triangulate(self, pairs: list[tuple[CameraModel, FloatArray]]) -> FloatArray | None:
        if len(pairs) < 2:
            return None
        try:
            return triangulate([c for c, _ in pairs], [pixel for _, pixel in pairs]).point
        except InputError:
            # The pixels are finite and the cameras valid: the views' rays meet behind a
            # camera, or are parallel. They are not views of one target (a misclassified blob,
            # a stray orange thing): the target counts as unseen this frame.
            return None

    def _baselines(
        self,
        pixels: Mapping[str, Mapping[str, FloatArray | None]],
        views: Mapping[str, TargetObservation],
    ) -> tuple[FloatArray, FloatArray]:
        """The report's pipeline on the first two views: the arctan2 joint angles from the
        orthographic fusion of the joint spheres (NaN unless all four are seen in both), and
        the fused target sphere (NaN unless seen in both), m.

        One fusion call for every point seen in both views: the fusion is elementwise, so
        batching the points changes nothing but the number of times the inputs are checked.
        """
        q = np.full(self.arm.nq, np.nan)
        sphere = np.full(3, np.nan)
        if not self._baseline_applies:
            return q, sphere
        first, second = self._first_two
        origin1, origin2 = pixels[first]["yellow"], pixels[second]["yellow"]
        if origin1 is None or origin2 is None:
            return q, sphere
        names, seen1, seen2 = [], [], []
        for name in JOINT_SPHERES:
            pixel1, pixel2 = pixels[first][name], pixels[second][name]
            if pixel1 is not None and pixel2 is not None:
                names.append(name)
                seen1.append(pixel1)
                seen2.append(pixel2)
        target1, target2 = _centre(views[first], "sphere"), _centre(views[second], "sphere")
        if target1 is not None and target2 is not None:
            names.append("target")
            seen1.append(target1)
            seen2.append(target2)
        if not names:
            return q, sphere
        fused = dict(
            zip(
                names,
                orthographic_fusion(np.array(seen1), np.array(seen2), origin1, origin2),
                strict=True,
            )
        )
        if "target" in fused:
            sphere = fused.pop("target")
        if len(fused) == len(JOINT_SPHERES):
            q = joint_angles_arctan2(fused)
        return q, sphere


_BASELINE_AXES = (
    np.array([[0.0, 1.0, 0.0], [0.0, 0.0, -1.0], [-1.0, 0.0, 0.0]]),  # u +y, v -z, along -x
    np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]]),  # u +x, v -z, along +y
)
_BASELINE_AXIS_TOLERANCE = math.radians(1.0)


def _original_layout(cameras: list[CameraModel]) -> bool:
    """Whether two cameras face the arm as the original's do, the report's fusion's premise:
    the first looking along −x with u along +y, the second along +y with u along +x (within
    a degree)."""
    if len(cameras) < 2:
        return False
    return all(
        np.all(np.abs(camera.R - axes) < _BASELINE_AXIS_TOLERANCE)
        for camera, axes in zip(cameras, _BASELINE_AXES, strict=False)
    )


def _shape_bodies(shape: ArmShape, q: FloatArray) -> list[Body]:
    """The arm's parts at ``q`` as bodies that can stand in front of a target."""
    placed = shape.place(q)
    bodies: list[Body] = []
    for part, start, end, radius in zip(
        shape.parts, placed.starts, placed.ends, placed.radii.tolist(), strict=True
    ):
        if part.is_sphere:
            bodies.append(SphereBody(part.name, start, radius))
        else:
            bodies.append(LinkBody(part.name, start, end, radius))
    return bodies


def _usable(seen: SphereVisibility) -> bool:
    """Whether a joint sphere predicted to look as ``seen`` may be used in the joint fit: at
    least :data:`MIN_VISIBLE_FRACTION` of it shows, and no orange target in front touches it."""
    return seen.visible_fraction >= MIN_VISIBLE_FRACTION and not (
        CONTAMINATING.intersection(seen.touched_by)
    )


def _box_touched_usable(seen: SphereVisibility) -> bool:
    """Whether a view of the orange sphere that the box's image touches still gives its pixel,
    at :data:`BOX_TOUCHED_PIXEL_STD`: at least :data:`BOX_TOUCHED_MIN_VISIBLE` of it shows, and
    nothing but the box (and joint spheres or links, which the trimmed fit handles) is in
    front."""
    return seen.visible_fraction >= BOX_TOUCHED_MIN_VISIBLE


def _outline_radius(view: TargetObservation) -> float:
    """The radius of a free trimmed circle fit to the orange sphere's outline in one view, px
    (:func:`~ivr_pin.vision.circle_fit.fit_arc` without an expected radius): its depth's cue
    for the sphere's filter; NaN where the outline is merged with the box's or cut too much
    for its radius to be read (its longest arc under :data:`RADIUS_MIN_ARC` of the circle).

    Over 12 s of a tracking run the fit's radius less the model's (the mean of the perspective
    silhouette's semi-axes at the true position) was −0.05 px (camera1) and −0.08 px (camera2)
    with a scatter of 0.04 px; the filter learns that bias while two views fix the sphere."""
    if view.sphere is None or view.merged:
        return math.nan
    circle = fit_arc(blob_edges(view.sphere))
    if circle is None or circle.longest_arc < RADIUS_MIN_ARC:
        return math.nan
    return float(circle.radius)


def _target_usable(seen: SphereVisibility) -> bool:
    """Whether a view's pixel of the orange sphere, predicted to look as ``seen``, may go to its
    filter: at least :data:`MIN_VISIBLE_FRACTION` of it shows, and the box in front does not
    touch it (:data:`TARGET_CONTAMINATING`)."""
    return seen.visible_fraction >= MIN_VISIBLE_FRACTION and not (
        TARGET_CONTAMINATING.intersection(seen.touched_by)
    )


def _overlaps_a_target(
    sphere: SphereObservation, frame: _FrameGeometry, view: TargetObservation, check_box: bool
) -> bool:
    """Whether a joint sphere's seen image overlaps the orange sphere's seen image (and, with
    ``check_box``, the box's enclosing circle) in this view.

    The predicted visibility (:func:`_usable`) already leaves out a joint sphere that a target in
    front touches; this check, on what the images show, also catches a prediction gone wrong.
    For the box it is made only while the box's filter has no position (``check_box``): its
    enclosing circle is much wider than the box's image (58 px against 24 × 48 px, 4 m from a
    camera) and would leave out spheres in plain view.

    An orange target in front of a joint sphere cuts its outline with its own, and one that
    swallows it whole (the end effector tracking the sphere sits inside it: 0.3 m in 0.4 m) can
    leave a sliver whose centre is off by pixels; behind it, the sphere is whole but the two
    cannot be told apart here. Either way the pixel is left out of the joint fit, which has the
    other views and the prediction.
    """
    if sphere.centroid is None:
        return False
    radius = frame.sphere_radii.get(sphere.name, math.nan)
    if not math.isfinite(radius):
        return False
    u, v = sphere.centroid.tolist()
    targets = frame.target_radii or {}
    checks = [(view.sphere_centre, view.sphere_radius)]
    if check_box:
        checks.append((view.box_centre, targets.get("box", math.nan)))
    for centre, target_radius in checks:
        if centre is None or not math.isfinite(target_radius):
            continue
        if math.dist((u, v), centre.tolist()) < radius + target_radius + OVERLAP_MARGIN_PX:
            return True
    return False


def _centre(view: TargetObservation, obj: str) -> FloatArray | None:
    """The image of the target's centre in one view, px, or None where it was not seen."""
    centre: FloatArray | None = view.sphere_centre if obj == "sphere" else view.box_centre
    return centre
