r"""The targets' Kalman filter: each target's position and velocity (and acceleration, jerk).

Three motion models (:class:`TargetFilter`'s ``motion``):

* ``"velocity"``, constant velocity: state :math:`x = [p, v]` (base frame, m and m/s),
  covariance :math:`P` (6 × 6), driven by white acceleration noise of spectral density
  :math:`q` (m²/s³),

  .. math::
      F = \begin{bmatrix} I & \Delta t\, I \\ 0 & I \end{bmatrix}, \qquad
      Q = q \begin{bmatrix} \Delta t^3/3\, I & \Delta t^2/2\, I \\ \Delta t^2/2\, I &
          \Delta t\, I \end{bmatrix};

* ``"acceleration"``, constant acceleration: :math:`x = [p, v, a]` (9 × 9), driven by white
  jerk of spectral density :math:`q` (m²/s⁵), per axis
  :math:`F_1 = \begin{bmatrix} 1 & \Delta t & \Delta t^2/2 \\ 0 & 1 & \Delta t \\ 0 & 0 & 1
  \end{bmatrix}`, :math:`Q_1 = q \begin{bmatrix} \Delta t^5/20 & \Delta t^4/8 & \Delta t^3/6
  \\ \Delta t^4/8 & \Delta t^3/3 & \Delta t^2/2 \\ \Delta t^3/6 & \Delta t^2/2 & \Delta t
  \end{bmatrix}` (:math:`F = F_1 \otimes I_3`, :math:`Q = Q_1 \otimes I_3`). Where one view
  leaves the depth to the prediction, a curving path (the orbits' centripetal 0.11 m/s²) is
  followed on its acceleration instead of its tangent: over 3 s of one view on the
  within-reach orbit the worst error falls from 0.6 to 0.23 m (synthetic views, a sixth of the
  error ½ a t² that constant velocity leaves along the depth);
* ``"jerk"``, constant jerk: :math:`x = [p, v, a, j]` (12 × 12), driven by white snap of
  density :math:`q` (m²/s⁷). In general, for the :math:`n`-th derivative driven by white noise,
  :math:`F_{1,ik} = \Delta t^{k-i} / (k-i)!` (:math:`k \ge i`) and
  :math:`Q_{1,ik} = q\,\Delta t^{m} / ((n-1-i)!\,(n-1-k)!\,m)`, :math:`m = 2n-1-i-k`, which
  gives the two above for :math:`n = 2, 3`. A path that turns turns its acceleration: on a
  circle the jerk is :math:`\omega^3 r`, and a constant-acceleration model leads it along the
  path by an error that shrinks only as its noise grows, while the jerk model follows the turn
  at the same noise (docs/design.md, "Fast targets"). The sphere's filter is this one
  (:data:`JERK_PROCESS_NOISE`), its coasting model the smooth constant-acceleration one.

**Two models.** A path that turns fast (1.5 m/s round a 3.4 m circle: a turning acceleration of
0.64 m/s², a jerk of 0.28 m/s³) outruns a smooth model, which then leads it along the path (1.2
cm there with q = 0.005), while a model agile enough to follow it (q = 0.5, 4 mm) has velocity
and acceleration estimates too noisy to coast on: over 3 s of one view it drifts 0.7 m along
the depth, the smooth one 0.27 m (these figures are of the constant-acceleration models). So a
filter runs both on the same measurements (``process_noise`` and ``coast_process_noise``): the
agile one is the estimate in every frame that has a two-view fix, and in a frame without one
the smooth one's state is taken over, which the agile one carries on from when fixes come
back. Each is a plain Kalman filter of the equations below. (The sphere's filter in perception
is two constant-jerk filters of this kind mixed by
:mod:`~ivr_pin.vision.interacting_target_filter`.)

Each frame brings one of three things:

* **Two views** (or more): the triangulated position :math:`z = p + w`,
  :math:`w \sim N(0, \sigma^2 I)`, :math:`H = [I \;\; 0]`.
* **One view**: that camera's pixel of the target's centre, :math:`z = \pi(p) + w`,
  :math:`w \sim N(0, \sigma_{px}^2 I_2)`, fused by an extended Kalman update through the
  camera's projection :math:`\pi(p) = (h_1/h_3, h_2/h_3)`, :math:`h = P_c [p; 1]`, with
  :math:`H = [\partial\pi/\partial p \;\; 0]`,
  :math:`\partial\pi/\partial p = (P_{c,1:2,1:3} - \pi\,P_{c,3,1:3}) / h_3` (px/m), a 2 × 3
  matrix whose null space is the camera's ray through the prediction. The view fixes the two
  directions across that ray (and, through the covariance, their velocities); along it, the
  depth, the update changes only what the prediction's correlations carry: it is left to the
  prediction, and its variance keeps growing with :math:`Q`.
  For a sphere of known radius ρ (``target_radius``) the view can also give the radius of
  its outline (a free circle fit, ``TargetView.radius_px``): the depth's cue. Its model is the
  mean of the perspective silhouette's semi-axes, :math:`r(p) = (a + b)/2`
  (:mod:`~ivr_pin.vision.silhouette`; about :math:`f\rho/d`, so a 0.05 px error in 11 px
  is 0.3 % of the depth, 5 cm at 16 m), its Jacobian by central differences, and the update
  is then a 3-D one, :math:`[u, v, r]`, with :math:`\sigma_r` (``radius_noise_px``). A
  fitted radius is biased by a few hundredths of a pixel (the segmentation's edge: −0.05 px
  in this world's renders): while two views fix the target, each camera's bias is learnt as
  the mean of :math:`r_{seen} - r(p)` (an exponential average over :data:`RADIUS_BIAS_FRAMES`
  radii) and taken off in its one-view frames; a camera with no bias learnt yet gives no
  radius.
* **Views that are not triangulated** (a view the caller trusts less, given with its own
  ``pixel_std``: the orange sphere with the box's image touching it) are fused as one view is,
  pixel by pixel with that σ, after the others: with one other view they fix the depth that
  view leaves free.
* **Nothing**: the prediction alone, its covariance growing with :math:`Q`.

**Gate.** Every measurement is first checked against the prediction: with :math:`\nu` its
innovation and :math:`S = H P H^T + R` the innovation's covariance, one whose Mahalanobis
distance :math:`\nu^T S^{-1} \nu` exceeds :data:`GATE_CHI2_POSITION` (3 degrees of freedom) or
:data:`GATE_CHI2_PIXEL` (2) is not the target (the box's blob taken for the sphere, a stray
orange thing, the two views' pixels of different things) and is left out. A two-view fix that
fails the gate the frame after one that failed it too (one stray fix, a link cutting the
sphere's outline, stays an outlier) is tried as a **manoeuvre**: a sudden change Δv of the
velocity since the last fix taken, τ ago, :math:`\Delta v \sim N(0, \sigma_{\Delta v}^2 I)`
(:data:`MANOEUVRE_SPEED_STD`), which adds :math:`\sigma_{\Delta v}^2 \begin{bmatrix} \tau^2 I
& \tau I \\ \tau I & I \end{bmatrix}` to the covariance of :math:`[p, v]`; a fix that passes
the gate on that covariance is taken with it. One that does not is tried view by view, so a
wrong blob in one view does not also lose the other. Views without a fix (one the caller
trusts less, with another) of which one passes and another fails count as such a fix: the
track is not confirmed by the one passing (it leaves the depth free along its ray), and from
the next frame the one failing is tried as a manoeuvre too. A filter that rejects everything for
:data:`REACQUIRE_S` while two views keep agreeing on something is lost rather than right: it
starts again at the next fix, moving as the last two rejected fixes say (a target that turned
back or was thrown faster than the gate lets a track follow is then picked up at its new
velocity, not at rest).

Units: positions m, velocities m/s, pixels px (OpenCV's convention, :mod:`ivr_pin.camera`).
"""

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from functools import partial

import numpy as np
import numpy.typing as npt

from ivr_pin.camera import CameraModel
from ivr_pin.errors import InputError
from ivr_pin.joint_vectors import FloatArray
from ivr_pin.vision.silhouette import sphere_silhouettes

GATE_CHI2_POSITION = 21.1
r"""The gate on a triangulated fix's :math:`\nu^T S^{-1} \nu` (χ² with 3 degrees of freedom: a
consistent fix passes with probability 0.9999)."""
GATE_CHI2_PIXEL = 18.4
r"""The gate on one view's pixel :math:`\nu^T S^{-1} \nu` (χ² with 2 degrees of freedom: a
consistent pixel passes with probability 0.9999)."""
RADIUS_BIAS_FRAMES = 30.0
"""Radii over which each camera's radius bias is averaged (see the module)."""
RADIUS_STEP_M = 1e-3
"""m: the step of the central differences of the radius model's Jacobian."""
REACQUIRE_S = 0.1
"""s: a filter whose every measurement has been gated out this long starts again at the next
two-view fix (it is lost: a target that jumped, or a track that followed the wrong blob)."""
TRANSITIONS_KEPT = 4
"""How many frame intervals' F and Q a filter keeps (see ``_propagate``)."""
RAY_DEPTH_STD = 0.2
"""The depth's standard deviation, as a share of the distance, of a filter started again on one
view's ray (see :class:`TargetFilter`)."""
MANOEUVRE_SPEED_STD = 3.0
r"""m/s: the standard deviation :math:`\sigma_{\Delta v}` of a sudden change of the target's
velocity (a manoeuvre: a path's sharp turn, a ball pushed, a target stopping dead) that a
second two-view fix in a row failing the gate is tried against (see the module's gate). At
1 m/s a soak's box stopping dead from 6.6 m/s was gated for three frames more, its estimate
running on 0.9 m past it; the arm's damper, kept from the estimate, let the arm 0.21 m into
the real box."""


JERK_PROCESS_NOISE = 70.0
"""m²/s⁷: the constant-jerk model's default white-snap density. Replayed on the closed loop's own
fixes (20 s runs) against the constant-acceleration model at 10 m²/s⁵: the steady error a
controller with Kp = 10/s is left with, (p̂ − p) + (v̂ − v)/Kp, went 11.4 → 7.0 mm RMS on the
fast circle and 6.4 → 4.6 mm on the fast figure-eight, 4.6 mm on both slow orbits; 30 gives
those 8.9, 4.9 and 4.3 mm, 300 gives 5.7, 4.8 and 5.2 mm (docs/design.md, "Fast targets")."""
COAST_PROCESS_NOISE = 0.005
"""m²/s⁵: the coasting model's jerk density (constant acceleration; see the module's two
models)."""

ACCELERATION_PROCESS_NOISE = 10.0
"""m²/s⁵: the constant-acceleration model's default white-jerk density (the sphere's filter
before it ran on constant jerk). A target turning fast turns its acceleration with it (on a 1 m
circle at 1.5 m/s, 3.4 m/s³ of jerk): at the former 0.5 the sphere's estimate ran 1.2 cm ahead
on that circle, its speed 12 % high; at 10 it was 4.7 mm RMS off, and at 20 and more a sudden
reversal at 1.5 m/s was followed less cleanly (1.7 cm off 0.2 s after the turn at 50, against
1 cm); docs/design.md, "Fast targets"."""


@dataclass(frozen=True, eq=False)
class TargetView:
    """One camera's pixel of a target's centre.

    Attributes:
        camera: the calibrated camera.
        pixel: (2,) ``(u, v)`` px.
        radius_px: the radius of a free circle fit to the target sphere's outline, px, where
            it is whole enough to be measured; NaN otherwise (and for the box).
        pixel_std: the pixel's standard deviation, px, where it is less precise than the
            filter's ``pixel_noise_px`` (a view the box's image touches); NaN: the filter's.
    """

    camera: CameraModel
    pixel: FloatArray
    radius_px: float = math.nan
    pixel_std: float = math.nan


@dataclass(frozen=True, eq=False)
class FilteredTarget:
    """A target's filtered state at time ``t``.

    Attributes:
        t: time of the estimate, s.
        position: (3,) m, base frame; NaN before the first measurement.
        velocity: (3,) m/s.
        coasting: True when this frame had no two-view fix (the position is a prediction, or
            along one view's ray a prediction).
        seconds_since_seen: time since the last two-view fix, s (inf before the first).
        views: how many views' measurements the filter took this frame: 2 for a triangulated
            fix or two views' pixels, 1 for one view's pixel, 0 for none.
        gated: how many measurements this frame the gate left out (a fix, and/or views' pixels).
        position_covariance: (3, 3) m², the position's covariance after this frame (NaN before
            the first measurement).
        acceleration: (3,) m/s², the acceleration and jerk models' estimate (zero for
            constant velocity; NaN before the first measurement).
    """

    t: float
    position: FloatArray
    velocity: FloatArray
    coasting: bool
    seconds_since_seen: float
    views: int = 0
    gated: int = 0
    position_covariance: FloatArray = field(default_factory=lambda: np.full((3, 3), np.nan))
    acceleration: FloatArray = field(default_factory=lambda: np.zeros(3))

    @property
    def position_std(self) -> FloatArray:
        """(3,) m: the position's standard deviation per axis (NaN where unknown)."""
        std: FloatArray = np.sqrt(np.diagonal(self.position_covariance))
        return std


MOTIONS = ("velocity", "acceleration", "jerk")
"""The motion models of :class:`TargetFilter` (see the module)."""


class TargetFilter:
    """Kalman filter of one target's position and velocity (see the module for the maths).

    Args:
        motion: ``"velocity"`` (constant velocity), ``"acceleration"`` (constant
            acceleration) or ``"jerk"`` (constant jerk).
        process_noise: spectral density q of the white acceleration (``"velocity"``, m²/s³;
            default 0.02, which suits the orbits' accelerations of about 0.1 m/s²) or of the
            white jerk (``"acceleration"``, m²/s⁵; default
            :data:`ACCELERATION_PROCESS_NOISE`) or of the white snap (``"jerk"``, m²/s⁷;
            default :data:`JERK_PROCESS_NOISE`). Smaller values smooth more but lag
            manoeuvres, larger ones follow them with noisier velocities.
        measurement_noise: standard deviation σ of a triangulated position, m.
        initial_velocity_std: standard deviation of the unknown velocity at the first fix, m/s.
        pixel_noise_px: standard deviation σ_px of one view's pixel of the target's centre, px
            (the default, 0.5 px, is σ = 0.02 m seen 18 m away by this world's cameras, whose
            focal length is 477 px).
        initial_acceleration_std: with ``"acceleration"`` or ``"jerk"``, the standard
            deviation of the unknown acceleration at the first fix, m/s².
        target_radius: the target sphere's radius, m, to read its depth from a view's radius
            (see the module); None (the box) reads none.
        radius_noise_px: standard deviation σ_r of a view's radius after its bias, px.
        coast_process_noise: q of the coasting model (see the module's two models), in the
            units of ``process_noise``; default :data:`COAST_PROCESS_NOISE` with
            ``"acceleration"``, and with ``"velocity"`` the same as ``process_noise``: a single
            model. With ``"jerk"`` the coasting model is a constant-acceleration one (m²/s⁵,
            default :data:`COAST_PROCESS_NOISE`): taken over, its state leaves the jerk at zero
            with the ``initial_jerk_std`` it starts with.
        initial_jerk_std: with ``"jerk"``, the standard deviation of the unknown jerk at the
            first fix (and after coasting), m/s³.

    Raises:
        InputError: an unknown motion, or a setting that is not a finite number > 0.
    """

    def __init__(
        self,
        motion: str = "velocity",
        process_noise: float | None = None,
        measurement_noise: float = 0.02,
        initial_velocity_std: float = 2.0,
        pixel_noise_px: float = 0.5,
        initial_acceleration_std: float = 0.5,
        target_radius: float | None = None,
        radius_noise_px: float = 0.05,
        coast_process_noise: float | None = None,
        initial_jerk_std: float = 5.0,
    ) -> None:
        if motion not in MOTIONS:
            raise InputError(f"motion must be one of {MOTIONS}; got {motion!r}")
        if process_noise is None:
            process_noise = {
                "velocity": 0.02,
                "acceleration": ACCELERATION_PROCESS_NOISE,
                "jerk": JERK_PROCESS_NOISE,
            }[motion]
        if coast_process_noise is None:
            coast_process_noise = process_noise if motion == "velocity" else COAST_PROCESS_NOISE
        for name, value in (
            ("process_noise", process_noise),
            ("measurement_noise", measurement_noise),
            ("initial_velocity_std", initial_velocity_std),
            ("pixel_noise_px", pixel_noise_px),
            ("initial_acceleration_std", initial_acceleration_std),
            ("target_radius", 1.0 if target_radius is None else target_radius),
            ("radius_noise_px", radius_noise_px),
            ("coast_process_noise", coast_process_noise),
            ("initial_jerk_std", initial_jerk_std),
        ):
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise InputError(f"{name} must be a finite number > 0; got {value!r}")
        self.motion = motion
        self.process_noise = float(process_noise)
        self.measurement_noise = float(measurement_noise)
        self.initial_velocity_std = float(initial_velocity_std)
        self.pixel_noise_px = float(pixel_noise_px)
        self.initial_acceleration_std = float(initial_acceleration_std)
        self.target_radius = None if target_radius is None else float(target_radius)
        self.radius_noise_px = float(radius_noise_px)
        self.coast_process_noise = float(coast_process_noise)
        self.initial_jerk_std = float(initial_jerk_std)
        self._order = MOTIONS.index(motion) + 2
        self._size = 3 * self._order
        # the coasting model: the same filter (a jerk model's: constant acceleration),
        # smoother, fed the same measurements
        self._coast: TargetFilter | None = None
        if self.coast_process_noise != self.process_noise or motion == "jerk":
            self._coast = TargetFilter(
                "acceleration" if motion == "jerk" else motion,
                self.coast_process_noise,
                measurement_noise,
                initial_velocity_std,
                pixel_noise_px,
                initial_acceleration_std,
                target_radius,
                radius_noise_px,
            )
        self.reset()

    def reset(self) -> None:
        """Forget the target: the next measurement starts the filter again."""
        if self._coast is not None:
            self._coast.reset()
        self._x = np.full(self._size, np.nan)
        self._p = np.eye(self._size)
        self._t: float | None = None
        self._last_seen = -math.inf
        self._last_taken = -math.inf  # the last measurement taken (a fix or a view), s
        self._taken_at = np.full(3, np.nan)  # the position after it, m
        self._rejecting_since: float | None = None  # first frame of an unbroken run of gating
        self._rejected_fix: tuple[float, FloatArray] | None = None  # its latest fix (t, z)
        self._radius_bias: dict[str, tuple[float, float]] = {}  # camera: (bias px, weight)
        self._transitions: list[tuple[float, FloatArray, FloatArray]] = []  # (dt, F, Q)
        self._fix: tuple[FloatArray, FloatArray] | None = None  # this update's (ν, S)

    @property
    def radius_bias(self) -> dict[str, float]:
        """Each camera's learnt radius bias, px (see the module): the fitted radius less the
        model's, while two views fix the target."""
        return {name: bias for name, (bias, _) in self._radius_bias.items()}

    @property
    def t(self) -> float | None:
        """Time of the last update, s; None before the first measurement."""
        return self._t

    @property
    def fix_log_likelihood(self) -> float | None:
        r"""The last update's two-view fix's log-likelihood under the filter's prediction,
        :math:`\ln N(\nu; 0, S)` with :math:`S = H P H^T + \sigma^2 I` (the covariance the
        fix was taken with, a manoeuvre's widened one included); ``None`` when that update took
        no fix (none given, gated, the first, a start again). What a multiple-model estimator
        weighs its models by (:mod:`~ivr_pin.vision.interacting_target_filter`)."""
        if self._fix is None:
            return None
        innovation, s = self._fix
        _, log_determinant = np.linalg.slogdet(2 * np.pi * s)
        return -0.5 * (float(innovation @ np.linalg.solve(s, innovation)) + float(log_determinant))

    @property
    def state(self) -> tuple[FloatArray, FloatArray]:
        """The state x and its covariance P (see :attr:`covariance`), copies."""
        return self._x.copy(), self._p.copy()

    def set_state(self, x: FloatArray, p: FloatArray) -> None:
        """Replace the state and its covariance (a multiple-model estimator's mixed prior) of
        an initialised filter; the rest of it (its clock, gate, coasting model) is kept.

        Raises:
            InputError: the filter has had no measurement, or shapes other than
                :attr:`state`'s, or values that are not finite.
        """
        x, p = np.asarray(x, dtype=np.float64), np.asarray(p, dtype=np.float64)
        if self._t is None:
            raise InputError("set_state needs an initialised filter (one measurement first)")
        if x.shape != self._x.shape or p.shape != self._p.shape:
            raise InputError(
                f"state must be shaped {self._x.shape} and {self._p.shape}; got {x.shape}, "
                f"{p.shape}"
            )
        if not (np.isfinite(x).all() and np.isfinite(p).all()):
            raise InputError("state must be finite")
        self._x, self._p = x.copy(), p.copy()

    @property
    def initialised(self) -> bool:
        """Whether the filter has had a measurement since the last reset."""
        return self._t is not None

    @property
    def covariance(self) -> FloatArray:
        """(6, 6) covariance of [p, v] (m², m²/s, m²/s²), (9, 9) of [p, v, a] with
        ``"acceleration"``, (12, 12) of [p, v, a, j] with ``"jerk"``; a copy."""
        return self._p.copy()

    def predict(self, t: float) -> FloatArray:
        """The predicted position at ``t`` (s), without changing the filter; NaN if never seen."""
        if self._t is None:
            return np.full(3, np.nan)
        dt = t - self._t
        position: FloatArray = self._x[:3] + dt * self._x[3:6]
        if self._order >= 3:
            position += 0.5 * dt * dt * self._x[6:9]
        if self._order == 4:
            position += dt * dt * dt / 6 * self._x[9:12]
        return position

    def predict_motion(self, t: float) -> tuple[FloatArray, FloatArray, FloatArray]:
        """The predicted position (m), velocity (m/s) and acceleration (m/s²) at ``t`` (s),
        ``(3,)`` each, without changing the filter: what a controller faster than the cameras
        acts on between frames. The acceleration is zero for a constant-velocity model; NaN
        everywhere if never seen."""
        if self._t is None:
            nan = np.full(3, np.nan)
            return nan, nan.copy(), nan.copy()
        dt = t - self._t
        x = self._x
        if self._order == 4:
            jerk = x[9:12]
            acceleration = x[6:9] + dt * jerk
            velocity = x[3:6] + dt * x[6:9] + 0.5 * dt * dt * jerk
            position = self.predict(t)
        elif self._order == 3:
            acceleration = x[6:9].copy()
            velocity = x[3:6] + dt * acceleration
            position = x[:3] + dt * x[3:6] + 0.5 * dt * dt * acceleration
        else:
            acceleration = np.zeros(3)
            velocity = x[3:6].copy()
            position = x[:3] + dt * velocity
        return position, velocity, acceleration

    def update(
        self,
        t: float,
        measurement: npt.ArrayLike | None = None,
        views: Sequence[TargetView] = (),
    ) -> FilteredTarget:
        """Advance to time ``t`` (s) and fuse this frame's measurement of the target.

        Args:
            t: s.
            measurement: the triangulated position, (3,) m; None if there is none.
            views: the cameras' pixels of the target this frame (those that saw it): with a
                ``measurement``, the views it was triangulated from, tried one by one if the
                fix fails the gate; without, usually the one view that saw it. Before the
                first fix they are ignored (one view cannot place a target).

        Raises:
            InputError: ``t`` not finite or going backwards, a measurement that is not 3
                finite numbers, or a view that is not a :class:`TargetView` with a finite
                (2,) pixel.
        """
        if not math.isfinite(t):
            raise InputError(f"t must be a finite time, s; got {t!r}")
        z = None if measurement is None else _position(measurement)
        checked = [_view(view) for view in views]
        if self._t is not None and t < self._t:
            raise InputError(f"t must not go backwards: {t} s after {self._t} s")
        coast = None if self._coast is None else self._coast.update(t, z, checked)
        self._fix = None
        if self._t is None:
            if z is None:
                return self._estimate(t, coasting=True)
            self._start(t, z)
            return self._estimate(t, coasting=False, views=2)
        self._propagate(t - self._t)
        self._t = t
        gated = 0
        if z is not None:
            manoeuvre = self._rejecting_since is not None  # the fix before failed too
            if self._correct_position(z) or (manoeuvre and self._correct_manoeuvre(z, t)):
                self._accepted(t)
                self._last_seen = t
                self._learn_radius_bias(checked)
                return self._estimate(t, coasting=False, views=2)
            gated += 1
            rejected, self._rejected_fix = self._rejected_fix, (t, z)
            if self._lost(t):
                self._start(t, z, rejected)
                return self._estimate(t, coasting=False, views=2, gated=gated)
        if coast is not None and self._coast is not None and self._coast.initialised:
            # no fix taken: the coasting model's state carries on, and is this filter's
            self._take_over(self._coast)
            if gated:
                self._rejecting(t)
            return coast
        used = 0
        # a lone view failing the gate the frame after a measurement failed it too is tried as
        # a manoeuvre, as a fix is: a target that stopped dead while one camera saw it
        manoeuvre = z is None and self._rejecting_since is not None
        views = sorted(checked, key=self._pixel_distance)
        for view in views:
            if used and z is not None:
                gated += 1  # the views disagree (the fix failed): only the likelier one is taken
                continue
            if self._correct_pixel(view) or (
                manoeuvre
                and self._as_manoeuvre(t - self._last_taken, partial(self._correct_pixel, view))
            ):
                used += 1
            else:
                gated += 1
        if used and z is None and not gated:
            self._accepted(t)
        elif gated:
            # two views without a fix (one the box touches) that disagree are as a fix that
            # failed: the one passing, alone, leaves the depth free along its ray, and the
            # prediction can run off along it (a soak's sphere stopped dead and the estimate
            # ran on 5 m down camera2's ray, camera1's view gated out every frame); the clock
            # runs, and from the next frame the one gated out is tried as a manoeuvre
            # with a fix that failed the gate, a view that passed alone does not prove the track
            # right (one view leaves the depth free): the clock towards "lost" runs on, or the
            # filter would follow one camera's ray away from a target that jumped
            if z is None and views and self._lost(t):
                # lost with one view left: start again on its ray (the prediction had run off
                # along a path the target left, and the gate held every view out of it)
                self._start_on_ray(t, views[0])
                return self._estimate(t, coasting=True, views=1, gated=gated)
            self._rejecting(t)
        return self._estimate(t, coasting=True, views=min(used, 2), gated=gated)

    # -- internals ------------------------------------------------------------------------

    def _start(
        self, t: float, z: FloatArray, before: tuple[float, FloatArray] | None = None
    ) -> None:
        """Start at the fix ``z`` with an unknown velocity, about zero or, given the fix
        ``before`` it (time s, (3,) m), the one the two make."""
        self._x = np.concatenate([z, np.zeros(self._size - 3)])
        if before is not None and 0.0 < t - before[0] <= 2 * REACQUIRE_S:
            self._x[3:6] = (z - before[1]) / (t - before[0])
        variances = [self.measurement_noise**2] * 3 + [self.initial_velocity_std**2] * 3
        if self._order >= 3:
            variances += [self.initial_acceleration_std**2] * 3
        if self._order == 4:
            variances += [self.initial_jerk_std**2] * 3
        self._p = np.diag(variances)
        self._t = self._last_seen = t
        self._accepted(t)

    def _take_over(self, coast: "TargetFilter") -> None:
        """The coasting model's state as this filter's: a jerk model's jerk at zero, as
        unknown as at the start and uncorrelated with the rest."""
        n = coast._size
        self._x = np.zeros(self._size)
        self._x[:n] = coast._x
        self._p = np.zeros((self._size, self._size))
        self._p[:n, :n] = coast._p
        if self._size > n:
            self._p[n:, n:] = self.initial_jerk_std**2 * np.eye(self._size - n)

    def _accepted(self, t: float) -> None:
        self._rejecting_since = None
        self._rejected_fix = None
        self._last_taken = t
        self._taken_at = self._x[:3].copy()

    def _rejecting(self, t: float) -> None:
        if self._rejecting_since is None:
            self._rejecting_since = t

    def _lost(self, t: float) -> bool:
        """Whether every measurement has been gated out for :data:`REACQUIRE_S` up to ``t``
        (this frame's included)."""
        self._rejecting(t)
        assert self._rejecting_since is not None
        return t - self._rejecting_since >= REACQUIRE_S

    def _propagate(self, dt: float) -> None:
        """x ← F x, P ← F P Fᵀ + Q (see the module)."""
        if dt <= 0:
            return
        # the same interval to rounding (k/30 − (k−1)/30 varies in its last bits); a world
        # stepping in 2 ms has two frame intervals (16 and 17 steps), so a few are kept
        kept = next((t for t in self._transitions if abs(t[0] - dt) <= 1e-9 * dt), None)
        if kept is None:
            kept = (dt, *self._matrices(dt))
            self._transitions = [kept, *self._transitions[: TRANSITIONS_KEPT - 1]]
        _, f, noise = kept
        self._x = f @ self._x
        self._p = f @ self._p @ f.T + noise

    def _matrices(self, dt: float) -> tuple[FloatArray, FloatArray]:
        """F and Q over ``dt`` (s): made once per interval (frames come at a steady rate; the
        last :data:`TRANSITIONS_KEPT` intervals' are kept)."""
        if self._order == 2:
            f1 = np.array([[1.0, dt], [0.0, 1.0]])
            q1 = np.array([[dt**3 / 3, dt**2 / 2], [dt**2 / 2, dt]])
        elif self._order == 3:
            f1 = np.array([[1.0, dt, dt * dt / 2], [0.0, 1.0, dt], [0.0, 0.0, 1.0]])
            q1 = np.array(
                [
                    [dt**5 / 20, dt**4 / 8, dt**3 / 6],
                    [dt**4 / 8, dt**3 / 3, dt**2 / 2],
                    [dt**3 / 6, dt**2 / 2, dt],
                ]
            )
        else:  # the general form of the module's docstring
            n = self._order
            f1 = np.array(
                [[dt ** (k - i) / math.factorial(k - i) if k >= i else 0.0 for k in range(n)]
                 for i in range(n)]
            )  # fmt: skip
            q1 = np.array(
                [
                    [
                        dt ** (2 * n - 1 - i - k)
                        / (
                            math.factorial(n - 1 - i)
                            * math.factorial(n - 1 - k)
                            * (2 * n - 1 - i - k)
                        )
                        for k in range(n)
                    ]
                    for i in range(n)
                ]
            )
        f: FloatArray = np.kron(f1, np.eye(3))
        noise: FloatArray = self.process_noise * np.kron(q1, np.eye(3))
        return f, noise

    def _correct_position(self, z: FloatArray) -> bool:
        """The Kalman update with the fix ``z`` (H = [I 0]), unless it fails the gate; the
        innovation and its covariance kept (:attr:`fix_log_likelihood`).

        :meth:`_correct`'s products with H written out: P Hᵀ is P's first three columns and
        H P Hᵀ its upper-left block (the same numbers: H's ones and zeros add nothing)."""
        innovation = z - self._x[:3]
        ph = self._p[:, :3]
        s = ph[:3] + self.measurement_noise**2 * np.eye(3)
        inverse = np.linalg.inv(s)
        if not float(innovation @ inverse @ innovation) <= GATE_CHI2_POSITION:
            return False
        gain = ph @ inverse
        self._x = self._x + gain @ innovation
        p = self._p - gain @ ph.T
        self._p = 0.5 * (p + p.T)
        self._fix = (innovation, s)
        return True

    def _correct_manoeuvre(self, z: FloatArray, t: float) -> bool:
        """The fix ``z`` as a manoeuvre (see the module's gate), since the last fix taken."""
        return self._as_manoeuvre(t - self._last_seen, lambda: self._correct_position(z))

    def _as_manoeuvre(self, since: float, correct: Callable[[], bool]) -> bool:
        """A measurement as a manoeuvre (see the module's gate): ``correct`` (a Kalman update)
        run on the covariance widened by a velocity change ``since`` s ago; nothing if it
        fails the gate even so."""
        if not math.isfinite(since):
            return False
        jump = MANOEUVRE_SPEED_STD**2 * np.array([[since * since, since], [since, 1.0]])
        widened = self._p.copy()
        widened[:6, :6] += np.kron(jump, np.eye(3))
        kept, self._p = self._p, widened
        if correct():
            return True
        self._p = kept
        return False

    def _start_on_ray(self, t: float, view: TargetView) -> None:
        """Start again on ``view``'s ray, at rest with an unknown velocity: at the depth its
        outline's radius gives (a camera whose radius bias is learnt), else at the distance
        from the camera of the last position taken, :data:`RAY_DEPTH_STD` sure of it along the
        ray (relative) and to the pixel across it."""
        camera = view.camera
        ray = camera.R.T @ np.linalg.solve(camera.K, np.append(view.pixel, 1.0))
        ray /= np.linalg.norm(ray)
        centre = camera.position
        distance = float(np.linalg.norm(self._taken_at - centre))
        learnt = self._radius_bias.get(camera.name)
        if self.target_radius is not None and learnt and view.radius_px - learnt[0] > 0:
            # the outline's radius is about f ρ / d (at the image's centre; the first fixes
            # then correct the depth)
            distance = float(camera.K[1, 1]) * self.target_radius / (view.radius_px - learnt[0])
        seen = self._last_seen
        self._start(t, centre + distance * ray)
        self._last_seen = seen  # a view is not a two-view fix
        across = (self.pixel_noise_px * distance / float(camera.K[1, 1])) ** 2
        along = (RAY_DEPTH_STD * distance) ** 2
        self._p[:3, :3] = across * np.eye(3) + (along - across) * np.outer(ray, ray)

    def _pixel_model(self, view: TargetView) -> tuple[FloatArray, FloatArray] | None:
        """The innovation (2,) px and Jacobian H (2, n) px/m of one view at the prediction, or
        None where the prediction is at or behind the camera."""
        projection = view.camera.P
        h = projection[:, :3] @ self._x[:3] + projection[:, 3]
        if not h[2] > 0:
            return None
        image = h[:2] / h[2]
        jacobian = np.zeros((2, self._size))
        jacobian[:, :3] = (projection[:2, :3] - np.outer(image, projection[2, :3])) / h[2]
        return view.pixel - image, jacobian

    def _radius_model(self, camera: CameraModel, point: FloatArray) -> tuple[float, FloatArray]:
        """The model's radius of the target's outline at ``point`` (px) and its gradient (3,)
        px/m (central differences); NaN where the camera cannot see it whole."""
        assert self.target_radius is not None
        offsets = np.vstack([np.zeros(3), RADIUS_STEP_M * np.eye(3), -RADIUS_STEP_M * np.eye(3)])
        silhouettes = sphere_silhouettes(
            camera, point + offsets, np.full(len(offsets), self.target_radius)
        )
        radii = np.array(
            [
                math.nan if s is None else 0.5 * (s.radial_semi_axis + s.tangential_semi_axis)
                for s in silhouettes
            ]
        )
        gradient: FloatArray = (radii[1:4] - radii[4:7]) / (2 * RADIUS_STEP_M)
        return float(radii[0]), gradient

    def _learn_radius_bias(self, views: Sequence[TargetView]) -> None:
        """Average each view's fitted radius less the model's at the fixed position."""
        if self.target_radius is None:
            return
        for view in views:
            if not math.isfinite(view.radius_px):
                continue
            model, _ = self._radius_model(view.camera, self._x[:3])
            if not math.isfinite(model):
                continue
            bias, weight = self._radius_bias.get(view.camera.name, (0.0, 0.0))
            weight = min(weight + 1.0, RADIUS_BIAS_FRAMES)
            bias += (view.radius_px - model - bias) / weight
            self._radius_bias[view.camera.name] = (bias, weight)

    def _view_model(self, view: TargetView) -> tuple[FloatArray, FloatArray, FloatArray] | None:
        """One view's innovation, Jacobian and noise variances at the prediction: the pixel's
        (2,) px, (2, n) px/m, and with a radius and a learnt bias the radius's as a third row;
        None where the prediction is at or behind the camera."""
        model = self._pixel_model(view)
        if model is None:
            return None
        innovation, jacobian = model
        variances = np.full(2, self._pixel_variance(view))
        learnt = self._radius_bias.get(view.camera.name)
        if self.target_radius is not None and math.isfinite(view.radius_px) and learnt:
            radius, gradient = self._radius_model(view.camera, self._x[:3])
            if math.isfinite(radius) and np.all(np.isfinite(gradient)):
                row = np.zeros((1, self._size))
                row[0, :3] = gradient
                innovation = np.append(innovation, view.radius_px - learnt[0] - radius)
                jacobian = np.vstack([jacobian, row])
                variances = np.append(variances, self.radius_noise_px**2)
        return innovation, jacobian, variances

    def _pixel_distance(self, view: TargetView) -> float:
        """The Mahalanobis distance of one view's pixel from the prediction (inf: no image)."""
        model = self._pixel_model(view)
        if model is None:
            return math.inf
        innovation, jacobian = model
        s = jacobian @ self._p @ jacobian.T + self._pixel_variance(view) * np.eye(2)
        return float(innovation @ np.linalg.solve(s, innovation))

    def _pixel_variance(self, view: TargetView) -> float:
        """px²: the view's own pixel variance where it gives one, else the filter's."""
        std = view.pixel_std if math.isfinite(view.pixel_std) else self.pixel_noise_px
        return std * std

    def _correct_pixel(self, view: TargetView) -> bool:
        """The extended Kalman update with one view's pixel (and radius), unless it fails the
        gate (:data:`GATE_CHI2_PIXEL` on the pixel; with the radius, :data:`GATE_CHI2_POSITION`
        on the three, and if that fails the pixel alone is tried)."""
        model = self._view_model(view)
        if model is None:
            return False
        innovation, jacobian, variances = model
        if len(innovation) == 3:
            if self._correct(innovation, jacobian, variances, GATE_CHI2_POSITION):
                return True
            # the radius alone may be off (an outline cut unforeseen): the pixel still counts
            innovation, jacobian, variances = innovation[:2], jacobian[:2], variances[:2]
        return self._correct(innovation, jacobian, variances, GATE_CHI2_PIXEL)

    def _correct(
        self, innovation: FloatArray, h: FloatArray, variance: float | FloatArray, gate: float
    ) -> bool:
        """x ← x + K ν, P ← P − K H P (symmetrised), R = diag(``variance``); nothing if
        νᵀ S⁻¹ ν > ``gate``. Whether it was applied."""
        r = np.diag(np.broadcast_to(np.asarray(variance, dtype=np.float64), len(innovation)))
        ph = self._p @ h.T
        s = h @ ph + r
        inverse = np.linalg.inv(s)
        if not float(innovation @ inverse @ innovation) <= gate:
            return False
        gain = ph @ inverse  # P Hᵀ S⁻¹
        self._x = self._x + gain @ innovation
        # with this (optimal) gain the Joseph form (I − K H) P (I − K H)ᵀ + K R Kᵀ is
        # P − K (P Hᵀ)ᵀ; symmetrised, it stays positive definite over long runs (a tenth of
        # the products)
        p = self._p - gain @ ph.T
        self._p = 0.5 * (p + p.T)
        return True

    def _estimate(self, t: float, coasting: bool, views: int = 0, gated: int = 0) -> FilteredTarget:
        known = self._t is not None
        return FilteredTarget(
            t=t,
            position=self.predict(t) if known else np.full(3, np.nan),
            velocity=self._x[3:6].copy(),
            coasting=coasting,
            seconds_since_seen=t - self._last_seen,
            views=views,
            gated=gated,
            position_covariance=self._p[:3, :3].copy() if known else np.full((3, 3), np.nan),
            acceleration=self._x[6:9].copy() if self._order >= 3 else np.zeros(3),
        )


def _position(measurement: npt.ArrayLike) -> FloatArray:
    try:
        z = np.asarray(measurement, dtype=np.float64)
    except (TypeError, ValueError):
        z = np.full(0, np.nan)
    if z.shape != (3,) or not np.all(np.isfinite(z)):
        raise InputError(f"measurement must be 3 finite numbers (m); got {measurement!r}")
    return z


def _view(view: object) -> TargetView:
    if (
        type(view) is TargetView
        and type(view.pixel) is np.ndarray
        and view.pixel.dtype == np.float64
        and view.pixel.shape == (2,)
        and type(view.camera) is CameraModel
        and type(view.radius_px) is float
        and type(view.pixel_std) is float
        and math.isfinite(view.pixel[0] + view.pixel[1])
        and (view.radius_px > 0 or math.isnan(view.radius_px))
        and (0 < view.pixel_std < math.inf or math.isnan(view.pixel_std))
    ):
        return view  # the usual view, as perception makes it
    if not isinstance(view, TargetView) or not isinstance(view.camera, CameraModel):
        raise InputError(f"a view must be a TargetView of a CameraModel; got {view!r}")
    pixel = np.asarray(view.pixel, dtype=np.float64)
    if pixel.shape != (2,) or not np.all(np.isfinite(pixel)):
        raise InputError(f"a view's pixel must be 2 finite numbers (u, v), px; got {view.pixel!r}")
    radius = view.radius_px
    if not isinstance(radius, int | float) or not (math.isnan(radius) or radius > 0):
        raise InputError(f"a view's radius must be a number > 0 px, or NaN; got {radius!r}")
    std = view.pixel_std
    if not isinstance(std, int | float) or not (math.isnan(std) or 0 < std < math.inf):
        raise InputError(f"a view's pixel_std must be a finite number > 0 px, or NaN; got {std!r}")
    if pixel is view.pixel:
        return view
    return TargetView(view.camera, pixel, float(radius), float(std))


class ConstantVelocityFilter(TargetFilter):
    """:class:`TargetFilter` with constant velocity, by its own settings' names.

    Args:
        acceleration_noise: spectral density q of the white acceleration, m²/s³.
        measurement_noise: standard deviation σ of a triangulated position, m.
        initial_velocity_std: standard deviation of the unknown velocity at the first fix, m/s.
        pixel_noise_px: standard deviation σ_px of one view's pixel of the target's centre, px.

    Raises:
        InputError: a setting that is not a finite number > 0.
    """

    def __init__(
        self,
        acceleration_noise: float = 0.02,
        measurement_noise: float = 0.02,
        initial_velocity_std: float = 2.0,
        pixel_noise_px: float = 0.5,
    ) -> None:
        try:
            super().__init__(
                "velocity",
                acceleration_noise,
                measurement_noise,
                initial_velocity_std,
                pixel_noise_px,
            )
        except InputError as error:
            raise InputError(str(error).replace("process_noise", "acceleration_noise")) from None
