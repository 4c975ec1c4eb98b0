"""The MuJoCo world: built from the URDF, servo physics, state control, ground truth, bad input."""

import re
from pathlib import Path

import mujoco
import numpy as np
import pytest

from ivr_pin import ArmModel, InputError, SimulationError
from ivr_pin.arm_clearance import ArmBoxClearance
from ivr_pin.ground_truth import BOX_HALF_SIZES
from ivr_pin.scenario import Scenario
from ivr_pin.sim import JOINT_SPHERES, World
from ivr_pin.sim.lighting import AmbientSweep
from ivr_pin.trajectories import WaypointTrajectory

REPO = Path(__file__).resolve().parents[2]
STRETCHED = np.zeros(4)
# arm lying along x (joint 3 near its limit): the largest inertia about joints 1 and 2
LYING = np.array([0.0, 0.0, 1.45, 0.0])
BENT = np.array([0.7, 1.2, -0.4, 0.9])


@pytest.fixture(scope="module")
def world() -> World:
    return World(light_sweep=False)


def test_the_arm_comes_from_the_urdf_not_from_a_copy(world: World) -> None:
    for xml in (REPO / "sim").rglob("*.xml"):
        text = xml.read_text()
        assert "<joint" not in text and not re.search(r'name="link\d"', text), xml
    model = world.model
    names = [model.joint(j).name for j in range(model.njnt)]
    assert names == ["arm/joint1", "arm/joint2", "arm/joint3", "arm/joint4"]
    assert world.arm.joint_names == ("joint1", "joint2", "joint3", "joint4")
    assert model.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    arm_bodies = [b for b in range(model.nbody) if model.body(b).name.startswith("arm/")]
    assert arm_bodies and all(model.body_gravcomp[b] == 1.0 for b in arm_bodies)
    # per joint a position servo, force = kp (ctrl - q) - kv qdot with kp, kv > 0, and a
    # feedforward torque input; the URDF's effort limit bounds their sum
    assert model.nu == 8
    for a in range(4):
        kp, kv = model.actuator_gainprm[a, 0], -model.actuator_biasprm[a, 2]
        assert kp > 0 and kv > 0 and model.actuator_biasprm[a, 1] == -kp
        assert model.joint(int(model.actuator_trnid[a, 0])).name == f"arm/joint{a + 1}"
        motor = a + 4
        assert model.actuator_biastype[motor] == mujoco.mjtBias.mjBIAS_NONE
        assert model.actuator_trnid[motor, 0] == model.actuator_trnid[a, 0]
    np.testing.assert_allclose(model.jnt_actfrcrange, [[-1000, 1000]] * 4)
    for name in ("sphere", "box"):
        assert model.body(name).mocapid[0] >= 0


def run(world: World, command: np.ndarray, duration: float, dt: float = 0.002) -> np.ndarray:
    qs = []
    for _ in range(round(duration / dt)):
        world.step(command, dt)
        qs.append(world.truth().q)
    return np.array(qs)


@pytest.mark.parametrize(
    ("start", "joint", "delta"),
    [
        (STRETCHED, 0, 0.1),
        (LYING, 0, -0.1),
        (STRETCHED, 1, 0.1),
        (LYING, 1, 0.05),
        (BENT, 1, -0.1),
        (STRETCHED, 2, -0.1),
        (BENT, 2, 0.1),
        (STRETCHED, 3, 0.5),
        (BENT, 3, -0.5),
    ],
)
def test_a_step_settles_within_half_a_second_without_overshoot(
    world: World, start: np.ndarray, joint: int, delta: float
) -> None:
    world.reset(start)
    target = start.copy()
    target[joint] += delta
    qs = run(world, target, 0.6)
    error = qs[:, joint] - target[joint]
    t = np.arange(1, len(qs) + 1) * 0.002
    late = np.abs(error) > 1e-3
    settled_at = t[late][-1] if late.any() else 0.0
    assert settled_at <= 0.5, f"still {abs(error[late][-1]):.1e} rad off at {settled_at:.3f} s"
    overshoot = max(0.0, float(np.max(np.sign(delta) * error))) / abs(delta)
    assert overshoot < 0.05
    others = np.delete(np.arange(4), joint)
    assert np.abs(qs[:, others] - start[others]).max() < 0.05  # coupling stays small


@pytest.mark.parametrize("pose", [STRETCHED, LYING, BENT, np.array([0.0, 1.5, 0.0, 0.0])])
def test_full_range_steps_respect_the_velocity_limit_and_do_not_overshoot(
    world: World, pose: np.ndarray
) -> None:
    for joint in range(4):
        start, target = pose.copy(), pose.copy()
        start[joint], target[joint] = 0.95 * world.arm.lower[joint], 0.95 * world.arm.upper[joint]
        world.reset(start)
        peak, qs = 0.0, []
        for _ in range(1500 if joint == 0 else 1000):
            world.step(target, 0.002)
            peak = max(peak, abs(world.joint_velocity[joint]))
            qs.append(world.truth().q[joint])
        assert peak <= 1.01 * world.arm.velocity_limit[joint], (joint, peak)
        assert max(qs) <= target[joint] + 1e-3  # no overshoot
        assert qs[-1] == pytest.approx(target[joint], abs=1e-3)
        assert world.velocity_limit_exceeded_steps == 0
    # the light joint reaches its reference's speed limit (the URDF's, less the drive's margin)
    assert peak >= 0.99 * world.drive.velocity_limit[3]


@pytest.mark.parametrize("move_joint1", [False, True])
def test_the_original_motion_is_followed_within_the_limits(world: World, move_joint1: bool) -> None:
    from ivr_pin.trajectories import original_joint_motion

    motion = original_joint_motion(move_joint1)
    world.reset(motion(0.0))
    lags = []
    for tick in range(1, 20 * 30):
        world.step(motion(tick / 30), 1 / 30)
        lags.append(float(np.abs(world.truth().q - motion(tick / 30)).max()))
    assert world.velocity_limit_exceeded_steps == 0
    # starting at rest behind a moving command costs a few centiradians, then the joints ride
    # on the commands (interpolated over each tick, with inverse-dynamics feedforward)
    assert max(lags[:60]) < 0.05
    assert max(lags[60:]) < 0.005


def test_a_motion_beyond_the_effort_limit_is_counted_not_hidden(world: World) -> None:
    """All heavy joints swinging at once need more than 1000 N m: documented, and counted."""
    world.reset(np.array([-2.0, -1.2, 1.2, -1.4]))
    for _ in range(100):
        world.step(np.array([2.0, 1.2, -1.2, 1.4]), 0.02)
    assert world.velocity_limit_exceeded_steps > 0


def test_gravity_compensation_holds_a_stretched_out_arm(world: World) -> None:
    pose = np.array([0.3, 1.5, 0.0, 0.0])  # the arm horizontal
    world.reset(pose)
    qs = run(world, pose, 1.0, dt=0.02)
    assert np.abs(qs - pose).max() < 1e-6


def test_commands_outside_the_limits_are_clipped_and_counted() -> None:
    world = World(light_sweep=False)
    world.reset(np.array([0.0, 1.4, 0.0, -1.4]))
    beyond = np.array([4.0, 2.5, 0.0, -2.5])
    qs = run(world, beyond, 2.5, dt=0.02)
    assert world.clipped_commands == 125
    # MuJoCo's joint limits are soft: pressed against them a joint stays within 1e-4 rad
    assert np.all(qs <= world.arm.upper + 1e-4) and np.all(qs >= world.arm.lower - 1e-4)
    np.testing.assert_allclose(qs[-1], np.clip(beyond, world.arm.lower, world.arm.upper), atol=1e-3)
    world.step(np.zeros(4), 0.02)
    assert world.clipped_commands == 125
    world.reset()
    assert world.clipped_commands == 0


def test_time_advances_in_physics_steps_without_drift(world: World) -> None:
    world.reset(t=2.0)
    for _ in range(300):  # 10 s at 30 Hz: 1/30 s is 16.67 physics steps
        world.step(np.zeros(4), 1 / 30)
    assert world.t == pytest.approx(12.0, abs=world.timestep / 2)


def test_reset_places_everything_exactly(world: World, rng: np.random.Generator) -> None:
    arm = ArmModel()
    scenario = Scenario.original()
    for _ in range(20):
        q = rng.uniform(arm.lower, arm.upper)
        t = float(rng.uniform(0, 60))
        world.reset(q, t=t)
        truth = world.truth()
        assert truth.t == t
        np.testing.assert_array_equal(truth.q, q)
        markers = arm.frame_positions(q)
        for name in JOINT_SPHERES:
            np.testing.assert_allclose(truth.joint_spheres[name], markers[name], atol=1e-9)
        np.testing.assert_allclose(truth.sphere, scenario.sphere(t), atol=1e-12)
        np.testing.assert_allclose(truth.box, scenario.box(t), atol=1e-12)


def test_truth_after_stepping_is_the_current_state(world: World) -> None:
    """Positions are those of the state at world.t, not of the step before."""
    arm = ArmModel()
    world.reset(BENT, t=1.0)
    for _ in range(10):
        world.step(BENT + 0.3, 1 / 30)
        truth = world.truth()
        markers = arm.frame_positions(truth.q)
        for name in JOINT_SPHERES:
            np.testing.assert_allclose(truth.joint_spheres[name], markers[name], atol=1e-9)
        np.testing.assert_allclose(truth.sphere, Scenario.original().sphere(world.t), atol=1e-12)


def test_a_user_trajectory_moves_the_targets() -> None:
    still = WaypointTrajectory(times=(0.0,), positions=((1.0, 2.0, 3.0),))
    world = World(Scenario(sphere=still, box=Scenario.original().box))
    world.step(np.zeros(4), 0.5)
    np.testing.assert_allclose(world.truth().sphere, [1.0, 2.0, 3.0])


def test_ambient_sweep_is_a_triangle_wave() -> None:
    sweep = AmbientSweep()
    assert sweep.period == pytest.approx(40.0)
    for t, level in [(0, 0.1), (10, 0.4), (20, 0.7), (30, 0.4), (40, 0.1), (1 / 30, 0.101)]:
        assert sweep(t) == pytest.approx(level)
    levels = [sweep(t) for t in np.linspace(0, 200, 2001)]
    assert min(levels) >= 0.1 - 1e-12 and max(levels) <= 0.7 + 1e-12


@pytest.mark.parametrize(
    ("call", "error", "message"),
    [
        (lambda w: w.step(np.array([0.0, np.nan, 0.0, 0.0]), 0.01), InputError, "finite"),
        (lambda w: w.step(np.zeros(3), 0.01), InputError, r"q_command must have shape \(4,\)"),
        (lambda w: w.step(np.zeros(4), 0.0), InputError, "dt must be"),
        (lambda w: w.step(np.zeros(4), float("inf")), InputError, "dt must be"),
        (lambda w: w.reset(np.array([0.0, 2.0, 0.0, 0.0])), InputError, r"outside.*joint2"),
        (lambda w: w.reset(np.zeros(4), t=float("nan")), InputError, "t must be finite"),
        (lambda w: w.render(["camera3"]), SimulationError, r"camera3.*'camera1', 'camera2'"),
    ],
)
def test_bad_input_gets_a_clear_error(
    world: World, call: object, error: type[Exception], message: str
) -> None:
    world.reset()
    before = world.truth()
    with pytest.raises(error, match=message):
        call(world)  # type: ignore[operator]
    assert world.t == before.t  # a refused call changes nothing
    np.testing.assert_array_equal(world.truth().q, before.q)


def test_bad_world_settings_get_clear_errors(tmp_path: Path) -> None:
    with pytest.raises(InputError, match=r"at most 4096 px a side; got 5000 × 800"):
        World(resolution=(5000, 800))
    with pytest.raises(InputError, match="resolution must be positive"):
        World(resolution=(0, 800))
    with pytest.raises(InputError, match="image_noise_std"):
        World(image_noise_std=-1.0)
    broken = tmp_path / "world.xml"
    broken.write_text("<mujoco><worldbody/></mujoco>")
    with pytest.raises(SimulationError, match="no site 'arm_mount'"):
        World(world_xml=broken)
    broken.write_text("<mujoco><worldbody>")
    with pytest.raises(SimulationError, match="could not read"):
        World(world_xml=broken)


def test_importing_ivr_pin_chooses_egl_where_there_is_no_display() -> None:
    """Whatever imports mujoco first (a benchmark does, before ivr_pin.sim) finds the headless
    backend chosen; a choice already made is kept."""
    import os
    import subprocess
    import sys

    script = "import ivr_pin, os; print(os.environ.get('MUJOCO_GL'))"
    bare = {
        k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "DISPLAY", "WAYLAND_DISPLAY")
    }
    chosen = subprocess.run(
        [sys.executable, "-c", script], env=bare, capture_output=True, text=True
    )
    assert chosen.stdout.strip() == "egl", chosen.stderr
    kept = subprocess.run(
        [sys.executable, "-c", script],
        env={**bare, "MUJOCO_GL": "osmesa"},
        capture_output=True,
        text=True,
    )
    assert kept.stdout.strip() == "osmesa", kept.stderr


def test_the_arms_clearance_from_the_box_is_mujocos_own(rng: np.random.Generator) -> None:
    """ArmBoxClearance (Pinocchio's GeometryModel and coal) against MuJoCo's mj_geomDistance
    between the same world's arm collision geoms and its box, apart and overlapping."""
    world = World(light_sweep=False)
    clearance = ArmBoxClearance(world.arm)
    np.testing.assert_array_equal(world.box_half_sizes, BOX_HALF_SIZES)
    model, data = world.model, world.data
    box = model.geom("box").id
    mocap = model.body("box").mocapid[0]
    # the URDF's collision geoms: in the hidden group 3, their contacts switched off
    on_arm = [model.body(model.geom_bodyid[g]).name.startswith("arm/") for g in range(model.ngeom)]
    arm_geoms = [g for g in range(model.ngeom) if on_arm[g] and model.geom_group[g] == 3]
    assert len(arm_geoms) == len(clearance.geometry_names)
    overlapping = 0
    for _ in range(40):
        q = rng.uniform(world.arm.lower, world.arm.upper)
        world.reset(q)
        near = world.truth().joint_spheres[str(rng.choice(JOINT_SPHERES))]
        data.mocap_pos[mocap] += near + rng.normal(scale=0.6, size=3) - world.truth().box
        mujoco.mj_forward(model, data)
        truth = world.truth()
        theirs = min(
            mujoco.mj_geomDistance(model, data, g, box, 20.0, np.zeros(6)) for g in arm_geoms
        )
        ours = clearance.evaluate(truth.q, truth.box, world.box_half_sizes).distance
        assert ours == pytest.approx(theirs, abs=1e-6 if theirs > 0 else 1e-4)
        overlapping += ours < 0
    assert 5 <= overlapping <= 35


def test_the_drive_replayed_from_the_commands_is_the_worlds_reference(
    world: World, rng: np.random.Generator
) -> None:
    """A DriveReplica of World.drive, told each 30 Hz command and the time it took, is the
    world's reference to the bit (joint 1 pressed on its stops too: commands past the limits
    are clipped, and the reference brakes to a stop on them); at a gentle 0.5 rad/s the arm
    rides on it within 2 centiradians, closer than to the commands, which run ahead of it."""
    from ivr_pin.drive import DriveReplica

    world.reset(STRETCHED)
    replica = DriveReplica(world.drive, STRETCHED)
    command, off_reference, off_command = STRETCHED.copy(), 0.0, 0.0
    lower, upper = world.arm.lower, world.arm.upper
    for frame in range(300):
        if frame % 30 == 0:
            goal = rng.uniform(1.3 * lower, 1.3 * upper)
        command = np.clip(command + np.clip(goal - command, -0.5 / 30, 0.5 / 30), lower, upper)
        before = world.t
        world.step(command, 1 / 30)
        position = replica.follow(np.clip(command, lower, upper), world.t - before)
        np.testing.assert_array_equal(position, world.reference_position)
        assert np.all(position >= lower) and np.all(position <= upper)
        q = world.truth().q
        off_reference = max(off_reference, float(np.abs(q - position).max()))
        off_command = max(off_command, float(np.abs(q - command).max()))
    assert off_reference < 0.03  # measured 0.017
    assert off_command > 3 * off_reference  # measured 0.097


def test_the_arm_lands_on_each_command_a_frame_later(world: World) -> None:
    """Commands along a steady joint ramp at 30 Hz (up to 0.6 rad/s, the fast targets' joint
    speeds): once the servos ride it, the arm ends each frame on the command it was given, to
    0.1 mrad (a frame is 16.67 physics steps: the command is reached on a step's boundary), not
    ahead of it (the reference riding a step ahead and the servo's position error taken at the
    step's end put it two physics steps ahead: 2.5 mrad here, 6 mm at the tip on the fast
    circle)."""
    speed = np.array([0.6, -0.4, 0.5, -0.6])
    start = np.array([0.2, 0.3, -0.2, 0.4])
    world.reset(start)
    command = start.copy()
    for _ in range(5):  # from rest the reference accelerates onto the ramp
        world.step(command, 1 / 30)
    misses = []
    for k in range(1, 31):
        command = start + speed * (k / 30)
        world.step(command, 1 / 30)
        misses.append(np.abs(world.truth().q - command).max())
    assert max(misses[10:]) < 2e-4, max(misses[10:])
