"""PlaCo's DynamicsSolver as an open anchor for the torque-level controllers, through a pipe.

The project's operational-space and torque-QP controllers are compared with a solver that is not
the project's own: PlaCo's task-space inverse dynamics (``placo.DynamicsSolver``). PlaCo 0.10.2
pins pin 3.8.0, which cannot live beside the product's pin 4.1, so it runs in a virtualenv of
its own (``make anchor`` builds ``.venv-anchor``, never part of ``make install``) as the
line-oriented JSON server ``anchors/placo_dynamics.py``. :class:`PlacoAnchor` starts that server,
configures it and asks it for torques; this module needs only the standard library and numpy.

What the server solves, per call: with the arm's state ``(q, v)`` and a target point for the end
effector (position, velocity, acceleration), the joint accelerations ``qdd`` and torques ``tau``
that satisfy the equation of motion ``M(q) qdd + h(q, v) = tau`` exactly (PlaCo builds ``tau``
from it), bring the end effector's acceleration as close as it can to
``target_acceleration + kd (target_velocity - pdot) + kp (target - p)`` (a soft task of large
weight by default, or a hard one), pull the joints softly toward ``posture`` with the same law in
joint space, regularise the torques (PlaCo's ``torque_cost``), and keep ``|tau|`` within the
URDF's effort limits when asked. Gravity is (0, 0, -9.81) m/s^2 in the URDF's base frame.

Units: rad, rad/s, rad/s^2 for the joints (the URDF's joint order, joint1..joint4), m, m/s,
m/s^2 for points in the base frame, N m for torques, s for times.
"""

import json
import math
import os
import selectors
import subprocess
import tempfile
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType
from typing import IO, Any, Literal, Self

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]

REPO_ROOT = Path(__file__).resolve().parents[2]
"""The source checkout this module sits in (the anchor lives beside the package, not in it)."""
SERVER = REPO_ROOT / "anchors" / "placo_dynamics.py"
"""The server script, run by the anchor venv's interpreter."""
DEFAULT_URDF = REPO_ROOT / "urdf" / "ivr_arm.urdf"
"""The arm's URDF in the checkout."""
DEFAULT_VENV = ".venv-anchor"
"""The anchor venv, relative to :data:`REPO_ROOT` (``ANCHOR_VENV`` overrides it, as it does for
``scripts/make-anchor-env``)."""
STARTUP_TIMEOUT_S = 60.0
"""s: how long the server may take to import PlaCo, load the URDF and answer the config."""
STEP_TIMEOUT_S = 10.0
"""s: how long one solve may take before the server is taken for hung and killed."""


class AnchorUnavailable(RuntimeError):  # noqa: N818 (the name the callers catch)
    """The anchor's environment (``.venv-anchor``, PlaCo) or its server script is missing."""


class AnchorError(RuntimeError):
    """The anchor server refused a request, failed to solve, died or stopped answering."""


@dataclass(frozen=True)
class AnchorSolution:
    """One answer of the server."""

    tau: FloatArray
    """N m, the joint torques, shape ``(n,)``."""
    qdd: FloatArray
    """rad/s^2, the joint accelerations they produce, shape ``(n,)``."""
    solve_s: float
    """s, the server's own time for setting the state, updating the kinematics and solving."""
    round_trip_s: float
    """s, the client's time from sending the request to having parsed the answer."""


def default_venv() -> Path:
    """The anchor venv: ``$ANCHOR_VENV`` (relative to the checkout) or ``.venv-anchor``."""
    path = Path(os.environ.get("ANCHOR_VENV") or DEFAULT_VENV)
    return path if path.is_absolute() else REPO_ROOT / path


def _vector(value: npt.ArrayLike, size: int, name: str) -> FloatArray:
    """``value`` as a finite float64 array of shape ``(size,)``, or a ValueError saying why."""
    try:
        array = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be {size} numbers, got {value!r}") from exc
    if array.shape != (size,):
        raise ValueError(f"{name} must have shape ({size},), got shape {array.shape}")
    if not np.isfinite(array).all():
        raise ValueError(f"{name} must be finite, got {array.tolist()}")
    return array


def _scalar(value: float, name: str, *, positive: bool) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ValueError(f"{name} must be a finite number, got {value!r}")
    if value < 0 or (positive and value == 0):
        raise ValueError(f"{name} must be {'positive' if positive else 'non-negative'}: {value}")
    return float(value)


class PlacoAnchor:
    """PlaCo's DynamicsSolver in its own process: torques for a state and an end-effector target.

    A context manager; :meth:`close` (or leaving the ``with`` block) stops the server. The
    constructor checks its arguments, starts ``anchors/placo_dynamics.py`` with the anchor venv's
    Python, sends the config and checks the answer; :attr:`versions` holds the server's PlaCo
    and pinocchio versions and :attr:`joints` its joint names (the order of ``q``, ``v`` and
    ``tau``).

    Args:
        venv: the anchor venv (default :func:`default_venv`).
        urdf: the robot (default the arm's, :data:`DEFAULT_URDF`).
        frame: the frame whose origin the position task drives.
        dt: s, the control period (PlaCo uses it for its velocity and joint limits, unused here).
        kp: 1/s^2, the position task's stiffness.
        kd: 1/s, its damping; ``None`` is PlaCo's critically damped 2 sqrt(kp).
        posture: rad, the joints task's target, one value per joint.
        posture_weight: the joints task's weight (soft), against the position task's.
        posture_kp: 1/s^2, the joints task's stiffness; its damping is 2 sqrt(posture_kp).
        torque_limits: keep ``|tau|`` within the URDF's effort limits.
        position_priority: ``"soft"`` (a weighted cost, saturates gracefully against the torque
            limits) or ``"hard"`` (an equality: exact, but the solve fails when the limits
            cannot meet it).
        position_weight: the soft position task's weight (default the server's, 1e4).

    Raises:
        AnchorUnavailable: the venv or the server script is missing, or PlaCo does not import
            there; the message says to run ``make anchor``.
        ValueError: an argument is malformed (checked before the venv is looked for, except
            the posture's length and the frame's name, which the server checks).
        AnchorError: the server refused the config or did not answer.
    """

    def __init__(
        self,
        *,
        venv: str | os.PathLike[str] | None = None,
        urdf: str | os.PathLike[str] | None = None,
        frame: str = "end_effector",
        dt: float = 0.002,
        kp: float = 400.0,
        kd: float | None = None,
        posture: Sequence[float] | npt.ArrayLike = (0.0, 0.0, 0.0, 0.0),
        posture_weight: float = 1.0,
        posture_kp: float = 100.0,
        torque_limits: bool = True,
        position_priority: Literal["soft", "hard"] = "soft",
        position_weight: float | None = None,
    ) -> None:
        self._process: subprocess.Popen[str] | None = None
        self._stderr: IO[bytes] | None = None
        self._selector: selectors.BaseSelector | None = None

        if not SERVER.is_file():  # an installed wheel: the anchor lives in the checkout only
            raise AnchorUnavailable(
                f"the anchor server {SERVER} is missing: the anchor needs a source checkout "
                "(then `make anchor`)"
            )
        urdf_path = Path(urdf) if urdf is not None else DEFAULT_URDF
        if not urdf_path.is_file():
            raise ValueError(f"urdf must be a URDF file, got {str(urdf_path)!r}")
        if not isinstance(frame, str) or not frame:
            raise ValueError(f"frame must be a frame name, got {frame!r}")
        if not isinstance(torque_limits, bool):
            raise ValueError(f"torque_limits must be True or False, got {torque_limits!r}")
        if position_priority not in ("soft", "hard"):
            raise ValueError(
                f"position_priority must be 'soft' or 'hard', got {position_priority!r}"
            )
        try:
            posture_array = np.asarray(posture, dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"posture must be a finite 1-D vector, got {posture!r}") from exc
        if posture_array.ndim != 1 or not np.isfinite(posture_array).all():
            raise ValueError(f"posture must be a finite 1-D vector, got {posture!r}")
        config: dict[str, Any] = {
            "urdf": str(urdf_path.resolve()),
            "frame": frame,
            "dt": _scalar(dt, "dt", positive=True),
            "kp": _scalar(kp, "kp", positive=True),
            "kd": None if kd is None else _scalar(kd, "kd", positive=False),
            "posture": posture_array.tolist(),
            "posture_weight": _scalar(posture_weight, "posture_weight", positive=False),
            "posture_kp": _scalar(posture_kp, "posture_kp", positive=True),
            "torque_limits": torque_limits,
            "position_priority": position_priority,
        }
        if position_weight is not None:
            config["position_weight"] = _scalar(position_weight, "position_weight", positive=True)

        venv_path = Path(venv) if venv is not None else default_venv()
        python = venv_path / "bin" / "python"
        if not python.is_file():
            raise AnchorUnavailable(
                f"the PlaCo anchor's environment is missing (no {python}); run `make anchor` "
                "in the checkout to build it (scripts/make-anchor-env)"
            )
        # held for the server's lifetime (its stderr, read when it fails); closed by close()
        self._stderr = tempfile.TemporaryFile()  # noqa: SIM115
        self._process = subprocess.Popen(
            [str(python), str(SERVER)],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=self._stderr,
            text=True,
            bufsize=1,
            encoding="utf-8",
        )
        assert self._process.stdout is not None
        self._selector = selectors.DefaultSelector()
        self._selector.register(self._process.stdout, selectors.EVENT_READ)
        try:
            reply = self._exchange(config, STARTUP_TIMEOUT_S)
            if reply.get("ok") is not True:
                error = str(reply.get("error", reply))
                if "ModuleNotFoundError" in error or "ImportError" in error:
                    raise AnchorUnavailable(
                        f"PlaCo does not import in {venv_path} ({error}); run `make anchor` to "
                        "rebuild it"
                    )
                if error.startswith("ValueError"):  # e.g. a posture of the wrong length
                    raise ValueError(f"the anchor server refused the config: {error}")
                raise AnchorError(f"the anchor server refused the config: {error}")
            self.joints: tuple[str, ...] = tuple(str(name) for name in reply["joints"])
            """The joint names, in the order of ``q``, ``v``, ``tau`` and ``qdd``."""
            self.versions: dict[str, str] = {
                "placo": str(reply["placo"]),
                "pinocchio": str(reply["pinocchio"]),
            }
            """The server's PlaCo and pinocchio versions."""
            self.position_priority = str(reply.get("position_priority", position_priority))
            """``"soft"`` or ``"hard"``, as the server configured it."""
            self.position_weight = float(reply.get("position_weight", math.nan))
            """The position task's weight (used when soft)."""
        except BaseException:
            self.close()
            raise

    @property
    def n(self) -> int:
        """The number of joints."""
        return len(self.joints)

    def solve(
        self,
        q: npt.ArrayLike,
        v: npt.ArrayLike,
        target: npt.ArrayLike,
        target_velocity: npt.ArrayLike | None = None,
        target_acceleration: npt.ArrayLike | None = None,
    ) -> AnchorSolution:
        """The server's torques and accelerations for the state ``(q, v)`` and the target.

        Args:
            q: rad, the joint positions, shape ``(n,)``.
            v: rad/s, the joint velocities, shape ``(n,)``.
            target: m, the point the frame should reach, in the base frame, shape ``(3,)``.
            target_velocity: m/s, its velocity (feed-forward), shape ``(3,)``; ``None`` is zero.
            target_acceleration: m/s^2, its acceleration (feed-forward); ``None`` is zero.

        Raises:
            ValueError: an input of the wrong shape or not finite (checked before sending).
            AnchorError: the server could not solve (its message), died or did not answer.
        """
        zero = np.zeros(3)
        request = {
            "q": _vector(q, self.n, "q").tolist(),
            "v": _vector(v, self.n, "v").tolist(),
            "target": _vector(target, 3, "target").tolist(),
            "target_velocity": (
                zero if target_velocity is None else _vector(target_velocity, 3, "target_velocity")
            ).tolist(),
            "target_acceleration": (
                zero
                if target_acceleration is None
                else _vector(target_acceleration, 3, "target_acceleration")
            ).tolist(),
        }
        start = time.perf_counter()
        reply = self._exchange(request, STEP_TIMEOUT_S)
        round_trip_s = time.perf_counter() - start
        if "error" in reply:
            raise AnchorError(f"the anchor server could not solve: {reply['error']}")
        tau = np.asarray(reply["tau"], dtype=np.float64)
        qdd = np.asarray(reply["qdd"], dtype=np.float64)
        if tau.shape != (self.n,) or qdd.shape != (self.n,):
            raise AnchorError(f"the anchor server answered malformed arrays: {reply!r}")
        return AnchorSolution(tau, qdd, float(reply["solve_s"]), round_trip_s)

    def torque(
        self,
        q: npt.ArrayLike,
        v: npt.ArrayLike,
        target: npt.ArrayLike,
        target_velocity: npt.ArrayLike | None = None,
        target_acceleration: npt.ArrayLike | None = None,
    ) -> tuple[FloatArray, float]:
        """The joint torques (N m, shape ``(n,)``) and the server's solve time (s).

        :meth:`solve` with only those two; the same arguments, units and errors.
        """
        solution = self.solve(q, v, target, target_velocity, target_acceleration)
        return solution.tau, solution.solve_s

    def close(self) -> None:
        """Stop the server (EOF on its stdin, then a kill if it lingers). Idempotent."""
        process, self._process = self._process, None
        if process is not None:
            try:
                if process.stdin is not None:
                    process.stdin.close()
            except OSError:
                pass
            try:
                process.wait(timeout=5.0)
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait()
            if process.stdout is not None:
                process.stdout.close()
        if self._selector is not None:
            self._selector.close()
            self._selector = None
        if self._stderr is not None:
            self._stderr.close()
            self._stderr = None

    def __enter__(self) -> Self:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        self.close()

    def _exchange(self, message: dict[str, Any], timeout_s: float) -> dict[str, Any]:
        """Send one line and read the one line that answers it."""
        process = self._process
        if process is None or self._selector is None:
            raise AnchorError("the anchor server is closed")
        assert process.stdin is not None and process.stdout is not None
        try:
            process.stdin.write(json.dumps(message, allow_nan=False) + "\n")
            process.stdin.flush()
        except (BrokenPipeError, OSError) as exc:
            raise self._died("its stdin is closed") from exc
        # One request, one line: nothing is left in the stream's buffer between answers, so
        # waiting on the pipe itself is safe.
        if not self._selector.select(timeout_s):
            process.kill()
            raise self._died(f"no answer within {timeout_s} s; killed")
        line = process.stdout.readline()
        if not line:
            raise self._died("it exited")
        reply = json.loads(line)
        if not isinstance(reply, dict):
            raise AnchorError(f"the anchor server answered {line!r}")
        return reply

    def _died(self, what: str) -> AnchorError:
        stderr = ""
        if self._stderr is not None:
            self._stderr.seek(0)
            stderr = self._stderr.read().decode("utf-8", "replace")[-2000:]
        return AnchorError(f"the anchor server failed: {what}; its stderr: {stderr.strip()!r}")
