"""PlaCo's DynamicsSolver as a line-oriented JSON server: an open anchor for torque-level control.

Run by the anchor venv's interpreter (``make anchor`` builds ``.venv-anchor``; PlaCo 0.10.2 pins
pin 3.8.0, which cannot live beside the product's pin 4.1). This script imports placo, pinocchio,
numpy and the standard library only, never ``ivr_pin``; the product talks to it through
``ivr_pin.runs.placo_anchor.PlacoAnchor``.

Protocol: one JSON object a line on stdin, one JSON object a line on stdout, in order.

1. Config, until one succeeds::

       {"urdf": path, "frame": "end_effector", "dt": 0.002, "kp": 400.0, "kd": 40.0,
        "posture": [4 floats], "posture_weight": 1.0, "posture_kp": 100.0,
        "torque_limits": true}

   optional: ``"posture_kd"`` (default 2 sqrt(posture_kp)), ``"position_priority"``
   (``"soft"``, the default, or ``"hard"``) and ``"position_weight"`` (default 1e4, soft only);
   ``"kd": null`` means 2 sqrt(kp), PlaCo's critically damped default.
   Answer: ``{"ok": true, "placo": version, "pinocchio": version, "joints": [names],
   "position_priority": ..., "position_weight": ...}`` or ``{"ok": false, "error": "..."}``.

2. Then each line is a state and a target (world frame of the URDF's root; SI units)::

       {"q": [4] rad, "v": [4] rad/s, "target": [3] m, "target_velocity": [3] m/s,
        "target_acceleration": [3] m/s^2}

   Answer: ``{"tau": [4] N m, "qdd": [4] rad/s^2, "solve_s": s}``, where ``solve_s`` is the
   time (``time.perf_counter``) of setting the state, updating the kinematics, setting the
   target and solving, and nothing else; ``{"error": "..."}`` on any failure (the server goes on).

3. EOF on stdin: exit 0.

The problem PlaCo solves (``DynamicsSolver.solve``): the decision variable is the generalized
acceleration of the floating-base model PlaCo always builds; ``mask_fbase(True)`` pins the base
(its acceleration is 0, its "torque" absorbs the reaction), and the joint torques are the
expression ``tau = M(q) qdd + h(q, v)`` (the equation of motion is built in, not a constraint
that could be violated). Tasks:

- a position task on ``frame``: desired acceleration ``kp (target - p) + kd (target_velocity -
  pdot) + target_acceleration`` (PlaCo's ``target_world``, ``dtarget_world``, ``ddtarget_world``);
  soft with a large weight by default, since a hard task makes the QP infeasible (the solve
  fails) as soon as the torque limits cannot meet it, while a heavy soft task saturates;
- a joints (posture) task to ``posture``: soft, low weight, gains ``posture_kp``/``posture_kd``.
  It is what settles the arm's one-dimensional self-motion: against the torque regularisation
  below, a weight much under 1 leaves that motion undamped (the arm keeps turning about the
  shoulder-to-hand line), and one much over 1 pulls the hand off a soft target (1: about 1e-5 m
  at rest against the position task's 1e4);
- PlaCo's own torque regularisation (soft, ``torque_cost`` 1e-3 on ``||tau||^2``);
- the URDF's effort limits as inequalities when ``torque_limits`` is true.

Gravity is (0, 0, -9.81) m/s^2 in the URDF's root frame.
"""

import json
import math
import os
import sys
import time
from importlib.metadata import version
from typing import Any

import numpy as np

GRAVITY = (0.0, 0.0, -9.81)
"""m/s^2, in the URDF's root frame."""
DEFAULT_POSITION_WEIGHT = 1e4
"""The soft position task's weight: against PlaCo's torque regularisation (1e-3 on N m squared)
it leaves the task acceleration within about 1e-3 m/s^2 of the desired one."""


def _claim_stdout() -> Any:
    """The protocol's stream: a private copy of stdout. File descriptor 1 (and ``sys.stdout``)
    then point at stderr, so that whatever PlaCo or pinocchio print (PlaCo's C++ writes warnings
    to std::cout) cannot break the protocol."""
    sys.stdout.flush()
    protocol = os.fdopen(os.dup(1), "w", buffering=1, encoding="utf-8")
    os.dup2(2, 1)
    sys.stdout = sys.stderr
    return protocol


def _vector(message: dict[str, Any], key: str, size: int) -> list[float]:
    value = message.get(key)
    if not isinstance(value, list) or len(value) != size:
        raise ValueError(f"{key!r} must be a list of {size} numbers, got {value!r}")
    out = []
    for x in value:
        if isinstance(x, bool) or not isinstance(x, int | float) or not math.isfinite(x):
            raise ValueError(f"{key!r} must hold {size} finite numbers, got {value!r}")
        out.append(float(x))
    return out


def _number(message: dict[str, Any], key: str, default: float | None = None) -> float:
    value = message.get(key, default)
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ValueError(f"{key!r} must be a finite number, got {value!r}")
    return float(value)


class Anchor:
    """The robot, the solver and its two tasks, built from a config message."""

    def __init__(self, config: dict[str, Any]) -> None:
        # Imported here, after _claim_stdout: PlaCo's C++ may print.
        import pinocchio
        import placo

        urdf = config.get("urdf")
        if not isinstance(urdf, str) or not os.path.isfile(urdf):
            raise ValueError(f"'urdf' must be the path of a URDF file, got {urdf!r}")
        frame = config.get("frame", "end_effector")
        if not isinstance(frame, str):
            raise ValueError(f"'frame' must be a frame name, got {frame!r}")
        dt = _number(config, "dt")
        kp = _number(config, "kp")
        kd = None if config.get("kd") is None else _number(config, "kd")
        posture_weight = _number(config, "posture_weight")
        posture_kp = _number(config, "posture_kp")
        posture_kd = None if config.get("posture_kd") is None else _number(config, "posture_kd")
        torque_limits = config.get("torque_limits")
        if not isinstance(torque_limits, bool):
            raise ValueError(f"'torque_limits' must be true or false, got {torque_limits!r}")
        priority = config.get("position_priority", "soft")
        if priority not in ("soft", "hard"):
            raise ValueError(f"'position_priority' must be 'soft' or 'hard', got {priority!r}")
        weight = _number(config, "position_weight", DEFAULT_POSITION_WEIGHT)
        for name, value in (("dt", dt), ("kp", kp), ("posture_kp", posture_kp)):
            if value <= 0:
                raise ValueError(f"{name!r} must be positive, got {value}")
        for name, value in (
            ("kd", kd),
            ("posture_kd", posture_kd),
            ("posture_weight", posture_weight),
        ):
            if value is not None and value < 0:
                raise ValueError(f"{name!r} must not be negative, got {value}")
        if weight <= 0:
            raise ValueError(f"'position_weight' must be positive, got {weight}")

        # No collision model: the solver here uses none, and loading it prints warnings.
        robot = placo.RobotWrapper(urdf, placo.Flags.ignore_collisions)
        if frame not in list(robot.frame_names()):
            raise ValueError(f"the URDF has no frame {frame!r}")
        joints = [str(name) for name in robot.joint_names()]
        n = len(joints)
        # PlaCo prepends a free flyer: q = [base xyz, base quaternion xyzw, joints], v = [6, joints]
        if robot.model.nq != 7 + n or robot.model.nv != 6 + n:
            raise ValueError("only URDFs with 1-DOF joints are supported")
        posture = _vector(config, "posture", n)
        robot.set_gravity(np.array(GRAVITY))

        solver = placo.DynamicsSolver(robot)
        solver.dt = dt
        solver.mask_fbase(True)
        solver.enable_torque_limits(torque_limits)

        position = solver.add_position_task(frame, np.zeros(3))
        position.configure(frame, priority, weight)
        position.kp = kp
        position.kd = -1.0 if kd is None else kd  # PlaCo: kd < 0 means 2 sqrt(kp)

        joints_task = solver.add_joints_task()
        joints_task.set_joints(dict(zip(joints, posture, strict=True)))
        joints_task.configure("posture", "soft", posture_weight)
        joints_task.kp = posture_kp
        joints_task.kd = -1.0 if posture_kd is None else posture_kd

        self.robot, self.solver, self.position = robot, solver, position
        self.joints, self.n = joints, n
        self.base_q = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0])
        self.base_v = np.zeros(6)
        self.reply = {
            "ok": True,
            "placo": version("placo"),
            "pinocchio": str(pinocchio.__version__),
            "joints": joints,
            "position_priority": priority,
            "position_weight": weight,
        }

    def step(self, message: dict[str, Any]) -> dict[str, Any]:
        """The torques and accelerations for one state and target (the protocol's step 2)."""
        q = np.array(_vector(message, "q", self.n))
        v = np.array(_vector(message, "v", self.n))
        target = np.array(_vector(message, "target", 3))
        target_velocity = np.array(_vector(message, "target_velocity", 3))
        target_acceleration = np.array(_vector(message, "target_acceleration", 3))

        start = time.perf_counter()
        robot = self.robot
        robot.state.q = np.concatenate((self.base_q, q))
        robot.state.qd = np.concatenate((self.base_v, v))
        robot.update_kinematics()
        self.position.target_world = target
        self.position.dtarget_world = target_velocity
        self.position.ddtarget_world = target_acceleration
        # No integration: the client owns the state and sends it with every request.
        result = self.solver.solve(False)
        solve_s = time.perf_counter() - start

        if not result.success:
            raise RuntimeError("PlaCo's QP has no solution (a hard task against the limits?)")
        tau = np.asarray(result.tau)[6:]
        qdd = np.asarray(result.qdd)[6:]
        if not (np.isfinite(tau).all() and np.isfinite(qdd).all()):
            raise RuntimeError("PlaCo returned a non-finite solution")
        return {"tau": tau.tolist(), "qdd": qdd.tolist(), "solve_s": solve_s}


def serve(lines: Any, protocol: Any) -> None:
    """Answer each line of ``lines`` on ``protocol`` until the lines run out."""
    anchor: Anchor | None = None
    for line in lines:
        if not line.strip():
            continue
        reply: dict[str, Any]
        try:
            message = json.loads(line)
            if not isinstance(message, dict):
                raise ValueError("each line must be a JSON object")
            if anchor is None:
                anchor = Anchor(message)
                reply = anchor.reply
            else:
                reply = anchor.step(message)
        except Exception as exc:
            reply = {"error": f"{type(exc).__name__}: {exc}"}
            if anchor is None:
                reply = {"ok": False, **reply}
        protocol.write(json.dumps(reply, allow_nan=False) + "\n")
        protocol.flush()


def main() -> int:
    protocol = _claim_stdout()
    serve(sys.stdin, protocol)
    return 0


if __name__ == "__main__":
    sys.exit(main())
