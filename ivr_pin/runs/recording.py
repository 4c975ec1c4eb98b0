r"""A run you can watch: a rerun recording (``.rrd``) of the cameras, the arm, the targets and the
errors on one timeline.

:class:`RunRecording` writes, frame by frame, under an optional prefix (one per run when several
runs share a file, as ``ivr-pin compare --record`` does):

* ``world/cameras/<camera>/image``: the view perception got (JPEG; a dropped one is not
  logged), with ``…/detections/sphere`` and ``…/detections/box`` (the orange blobs' centres
  found in that view, the sphere's with its radius) and ``…/estimated_arm`` (the joint spheres
  at the estimated q, projected and joined);
* ``world/cameras/<camera>``: the camera's pose, and its image's pinhole (static), so the views
  stand in the 3-D scene where the cameras are;
* ``world/arm/true`` and ``world/arm/estimated``: the joint spheres at the true and the
  estimated q (points of their radii) and the links between them (line strips), base frame, m;
* ``world/sphere/true``, ``world/sphere/estimated``, ``world/box/true`` (a box of the world's
  half sizes), ``world/box/estimated``;
* ``errors/tracking`` (end effector to sphere, m), ``errors/joints/joint1…4`` (estimate − truth,
  rad), ``errors/sphere`` (estimate to truth, m), and, where the run gives it,
  ``clearance/arm_box`` (the whole arm's signed distance from the box, m).

The timeline is ``time`` (simulated seconds) and ``frame`` (the camera frame's index). Open it
with ``rerun FILE.rrd`` (the viewer comes with the ``rerun-sdk`` package).
"""

import itertools
from collections.abc import Mapping
from pathlib import Path
from types import TracebackType

import cv2
import numpy as np
import numpy.typing as npt
import rerun as rr
import rerun.blueprint as rrb

from ivr_pin.camera import CameraModel
from ivr_pin.errors import InputError
from ivr_pin.ground_truth import BOX_HALF_SIZES
from ivr_pin.joint_vectors import FloatArray
from ivr_pin.model import JOINT_SPHERES, ArmModel
from ivr_pin.vision.perception import SPHERE_RADII, TARGET_RADIUS, Estimate

Image = npt.NDArray[np.uint8]

JPEG_QUALITY = 85
"""The camera images' JPEG quality: about 60 kB a view (a raw 800 × 800 view is 1.9 MB)."""
TRUE_COLOUR = (80, 200, 80)
ESTIMATED_COLOUR = (255, 160, 40)
SPHERE_COLOUR = (255, 120, 0)
BOX_COLOUR = (200, 90, 0)


class RunRecording:
    """A rerun recording of runs written to ``path`` as they go (see the module).

    Args:
        path: the ``.rrd`` file to write (its directory is created if need be).
        application: the recording's application id (what the viewer calls it).

    Each run begins with :meth:`begin` (its prefix, robot and cameras), then logs its frames
    with :meth:`log_frame`. Use as a context manager, or call :meth:`close`.

    Raises:
        InputError: a path that does not end in ``.rrd`` or cannot be written.
    """

    def __init__(self, path: str | Path, application: str = "ivr-pin") -> None:
        target = Path(path)
        if target.suffix != ".rrd":
            raise InputError(f"a recording is a .rrd file; got {str(path)!r}")
        try:
            target.parent.mkdir(parents=True, exist_ok=True)
        except OSError as error:
            raise InputError(f"cannot write the recording {str(path)!r}: {error}") from None
        self.path = target
        self._stream = rr.RecordingStream(application_id=application)
        self._root = ""
        self._arm: ArmModel | None = None
        self._cameras: dict[str, CameraModel] = {}
        self._radii = np.array([SPHERE_RADII.get(name, 0.3) for name in JOINT_SPHERES])

    def __enter__(self) -> "RunRecording":
        return self

    def __exit__(
        self,
        kind: type[BaseException] | None,
        error: BaseException | None,
        trace: TracebackType | None,
    ) -> None:
        self.close()

    def close(self) -> None:
        """Flush what is logged to the file and stop writing (a recording no run began writes
        an empty file)."""
        if self._arm is None:
            self._stream.save(str(self.path))
        self._stream.flush()
        self._stream.disconnect()

    def begin(self, prefix: str, arm: ArmModel, cameras: Mapping[str, CameraModel]) -> None:
        """Start a run: its frames go under ``prefix`` (``""``: the recording's root), its arm's
        spheres are placed by ``arm``, its views stand where ``cameras`` are. The first run's
        layout is the viewer's (:func:`run_layout`)."""
        first = self._arm is None
        self._root = prefix.strip("/") + "/" if prefix.strip("/") else ""
        self._arm = arm
        self._cameras = dict(cameras)
        if first:  # the file starts with the first run's layout as the viewer's default
            self._stream.save(
                str(self.path), default_blueprint=run_layout(self._root, list(self._cameras))
            )
        self._log_static(self._root)

    def log_frame(
        self,
        frame: int,
        t: float,
        seen: Mapping[str, Image | None],
        estimate: Estimate,
        q_true: FloatArray,
        sphere_true: FloatArray,
        box_true: FloatArray,
        arm_box_clearance: float | None = None,
    ) -> None:
        """Log camera frame ``frame`` (taken at ``t``, s) of the run :meth:`begin` started: the
        views perception got, its estimate, and the truth (q rad; the targets' centres, m).

        Raises:
            InputError: no run begun.
        """
        arm = self._arm
        if arm is None:
            raise InputError("begin() a run before logging its frames")
        log = self._stream.log
        root = self._root
        self._stream.set_time("frame", sequence=frame)
        self._stream.set_time("time", duration=t)
        q_estimated = np.asarray(estimate.q, dtype=np.float64)
        true_spheres = _spheres(arm, q_true)
        estimated_spheres = _spheres(arm, q_estimated) if np.isfinite(q_estimated).all() else None
        for name, camera in self._cameras.items():
            image = seen.get(name)
            path = f"{root}world/cameras/{name}"
            if image is None:
                continue
            ok, jpeg = cv2.imencode(
                ".jpg",
                cv2.cvtColor(image, cv2.COLOR_RGB2BGR),
                [cv2.IMWRITE_JPEG_QUALITY, JPEG_QUALITY],
            )
            if ok:
                log(
                    f"{path}/image",
                    rr.EncodedImage(contents=jpeg.tobytes(), media_type="image/jpeg"),
                )
            view = estimate.views.get(name)
            if view is not None and view.sphere_centre is not None:
                radius = view.sphere_radius if np.isfinite(view.sphere_radius) else 10.0
                log(
                    f"{path}/image/detections/sphere",
                    rr.Points2D([view.sphere_centre], radii=[radius], colors=[SPHERE_COLOUR]),
                )
            else:
                log(f"{path}/image/detections/sphere", rr.Clear(recursive=False))
            if view is not None and view.box_centre is not None:
                log(
                    f"{path}/image/detections/box",
                    rr.Points2D([view.box_centre], radii=[6.0], colors=[BOX_COLOUR]),
                )
            else:
                log(f"{path}/image/detections/box", rr.Clear(recursive=False))
            if estimated_spheres is not None:
                pixels = camera.project(estimated_spheres)
                log(
                    f"{path}/image/estimated_arm",
                    rr.LineStrips2D([pixels], colors=[ESTIMATED_COLOUR]),
                )
        self._log_arm(f"{root}world/arm/true", true_spheres, TRUE_COLOUR)
        if estimated_spheres is not None:
            # smaller than the true spheres, so that both show where they agree
            self._log_arm(f"{root}world/arm/estimated", estimated_spheres, ESTIMATED_COLOUR, 0.6)
        log(
            f"{root}world/sphere/true",
            rr.Points3D([sphere_true], radii=[TARGET_RADIUS], colors=[TRUE_COLOUR]),
        )
        log(
            f"{root}world/box/true",
            rr.Boxes3D(centers=[box_true], half_sizes=[BOX_HALF_SIZES], colors=[TRUE_COLOUR]),
        )
        sphere_estimate = np.asarray(estimate.sphere.position, dtype=np.float64)
        if np.isfinite(sphere_estimate).all():
            log(
                f"{root}world/sphere/estimated",
                rr.Points3D([sphere_estimate], radii=[TARGET_RADIUS], colors=[ESTIMATED_COLOUR]),
            )
            log(
                f"{root}errors/sphere",
                rr.Scalars(float(np.linalg.norm(sphere_estimate - sphere_true))),
            )
        box_estimate = np.asarray(estimate.box.position, dtype=np.float64)
        if np.isfinite(box_estimate).all():
            log(
                f"{root}world/box/estimated",
                rr.Boxes3D(
                    centers=[box_estimate], half_sizes=[BOX_HALF_SIZES], colors=[ESTIMATED_COLOUR]
                ),
            )
        end_effector = true_spheres[-1]
        log(f"{root}errors/tracking", rr.Scalars(float(np.linalg.norm(end_effector - sphere_true))))
        for index, error in enumerate((q_estimated - q_true).tolist(), start=1):
            log(f"{root}errors/joints/joint{index}", rr.Scalars(error))
        if arm_box_clearance is not None and np.isfinite(arm_box_clearance):
            log(f"{root}clearance/arm_box", rr.Scalars(float(arm_box_clearance)))

    # -- internals ------------------------------------------------------------------------

    def _log_arm(
        self, path: str, spheres: FloatArray, colour: tuple[int, int, int], scale: float = 1.0
    ) -> None:
        radii = scale * self._radii
        self._stream.log(f"{path}/spheres", rr.Points3D(spheres, radii=radii, colors=[colour]))
        links = [np.array(pair) for pair in itertools.pairwise(spheres)]
        self._stream.log(f"{path}/links", rr.LineStrips3D(links, colors=[colour]))

    def _log_static(self, root: str) -> None:
        """The cameras' pinholes and poses, and the view axes, once per run."""
        self._stream.log(f"{root}world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        for name, camera in self._cameras.items():
            path = f"{root}world/cameras/{name}"
            # the camera's pose in the base frame: x_world = Rᵀ (x_camera − t)
            self._stream.log(
                path,
                rr.Transform3D(
                    translation=camera.position,
                    mat3x3=camera.R.T,
                    relation=rr.TransformRelation.ParentFromChild,
                ),
                static=True,
            )
            self._stream.log(
                f"{path}/image",
                rr.Pinhole(
                    image_from_camera=camera.K,
                    width=camera.width,
                    height=camera.height,
                    camera_xyz=rr.ViewCoordinates.RDF,
                ),
                static=True,
            )


def _spheres(arm: ArmModel, q: FloatArray) -> FloatArray:
    """(4, 3) the joint spheres' centres at ``q``, m."""
    positions = arm.frame_positions(q)
    return np.array([positions[name] for name in JOINT_SPHERES])


def run_layout(root: str, cameras: list[str]) -> rrb.Blueprint:
    """The viewer's layout of a run under ``root``: the camera views stacked on the left, the
    3-D scene in the middle, the errors over time on the right."""
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(
                *(
                    rrb.Spatial2DView(origin=f"{root}world/cameras/{name}/image", name=name)
                    for name in cameras
                )
            ),
            rrb.Spatial3DView(
                origin=f"{root}world",
                name="arm and targets (green true, orange estimated)",
                # between the two cameras, above: the arm, both targets and both cameras
                eye_controls=rrb.EyeControls3D(
                    position=[11.0, -13.0, 9.0], look_target=[0.0, 0.0, 3.0], eye_up=[0, 0, 1]
                ),
            ),
            rrb.Vertical(
                rrb.TimeSeriesView(origin=f"{root}errors/tracking", name="tracking error, m"),
                rrb.TimeSeriesView(origin=f"{root}errors/joints", name="joint errors, rad"),
                rrb.TimeSeriesView(
                    origin=f"{root}",
                    contents=[f"{root}clearance/**", f"{root}errors/sphere"],
                    name="arm–box clearance and sphere error, m",
                ),
            ),
            column_shares=[1, 2, 1.2],
        ),
        collapse_panels=True,
    )
