"""The ``ivr-pin`` command line: its argument parser and :func:`main`.

Each subcommand's options are declared here; what it does is in :mod:`ivr_pin.runs.commands`,
bound to it as ``args.run``.
"""

import argparse
import math
import sys
from collections.abc import Sequence

from ivr_pin import __version__
from ivr_pin.control.variants import VARIANTS
from ivr_pin.errors import IvrPinError
from ivr_pin.resources import ROBOTS
from ivr_pin.runs.benchmarks.suite import BENCHMARKS
from ivr_pin.runs.commands import (
    DEFAULT_VIDEO_DURATION,
    DEFAULT_VIDEO_FPS,
    bench_command,
    calibrate_command,
    compare_command,
    estimate_command,
    fk_table_command,
    render_command,
    soak_command,
    sweep_command,
    track_command,
)


def _finite_float(text: str) -> float:
    """argparse type: a finite number."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be finite; got {text!r}")
    return value


def _positive_float(text: str) -> float:
    """argparse type: a finite number > 0."""
    value = _finite_float(text)
    if value <= 0:
        raise argparse.ArgumentTypeError(f"must be > 0; got {text!r}")
    return value


def _non_negative_float(text: str) -> float:
    """argparse type: a finite number ≥ 0."""
    value = _finite_float(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be ≥ 0; got {text!r}")
    return value


def _positive_int(text: str) -> int:
    """argparse type: an integer ≥ 1."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be ≥ 1; got {text!r}")
    return value


def _add_run_options(command: argparse.ArgumentParser) -> None:
    """The options every scored run takes: where its files go and how long it runs."""
    command.add_argument(
        "--out", required=True, metavar="DIR", help="output directory (created if need be)"
    )
    command.add_argument(
        "--duration", type=_positive_float, metavar="S", default=30.0, help="seconds (default 30)"
    )


def _add_record_option(command: argparse.ArgumentParser, what: str) -> None:
    """``--record FILE``: the run written as a rerun recording (ivr_pin.runs.recording)."""
    command.add_argument(
        "--record",
        metavar="FILE",
        default=None,
        help=f"also write {what} as a rerun recording (FILE.rrd): both views with the "
        "detections, the arm and the targets in 3-D, true and estimated, and the errors on one "
        "timeline; open it with `rerun FILE.rrd`",
    )


def _add_cameras_option(command: argparse.ArgumentParser) -> None:
    """``--cameras FILE``: the camera models perception is given (ivr_pin.camera_file)."""
    command.add_argument(
        "--cameras",
        metavar="FILE",
        default=None,
        help="camera models for perception, as `ivr-pin calibrate` writes them (default: the "
        "simulator's true cameras); they must model exactly the world's cameras",
    )


def _add_robot_option(command: argparse.ArgumentParser, default: str | None = "coloured") -> None:
    """``--robot``: the bundled robot (:data:`~ivr_pin.resources.ROBOTS`) the command's world is
    built with; ``default`` ``None`` tells a command whether it was given."""
    command.add_argument(
        "--robot",
        choices=tuple(ROBOTS),
        default=default,
        help="the coloured arm (default) or the black-joint variant (urdf/ivr_arm_black.urdf: "
        "every joint sphere black; its joints are fitted to its dark outline)",
    )


SUITE_TORQUE_VARIANTS = (
    "torque/osc",
    "torque/osc-kinematic",
    "torque/torque-qp-strict",
    "torque/torque-qp-weighted",
)
"""The suite's torque-level variants (as :data:`ivr_pin.runs.suite_runs.TORQUE_VARIANTS`)."""
TORQUE_COMPARED = ("osc", "osc-kinematic", "torque-qp-strict", "torque-qp-weighted", "placo")
"""The torque-level controllers ``ivr-pin compare --drive torque`` runs (as
:data:`ivr_pin.runs.torque_compare.CONTROLLERS`, named here to keep the parser's imports light)."""


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``ivr-pin`` and its subcommands."""
    parser = argparse.ArgumentParser(
        prog="ivr-pin",
        description="Model-based vision and control for a redundant 4-DOF arm.",
    )
    parser.add_argument("--version", action="version", version=f"ivr-pin {__version__}")
    commands = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)

    fk_table = commands.add_parser(
        "fk-table",
        help="the report's ten poses: q, K(q), Pinocchio's FK, the printed value, the difference",
        description=(
            "Recompute the 2020 report's forward-kinematics table: for each of its ten poses, "
            "the hand-derived K(q), Pinocchio's FK on the URDF, the value the report printed, "
            "and the distance between them; then the arm is placed at each pose in the "
            "simulated world and its end effector estimated from the two camera images alone."
        ),
    )
    fk_table.add_argument(
        "--urdf",
        default=None,
        help="URDF of the arm (default: the bundled urdf/ivr_arm.urdf; not with --robot)",
    )
    # None: not given, so that giving it beside --urdf can be refused (fk_table_command)
    _add_robot_option(fk_table, default=None)
    fk_table.add_argument(
        "--poses",
        metavar="FILE",
        default=None,
        help="CSV of your own poses, one row of joint1..joint4 (rad) each, instead of the report's",
    )
    fk_table.add_argument(
        "--out",
        metavar="DIR",
        default=None,
        help="also write DIR/fk_table.txt and DIR/metrics.json (ee_err_mean_m, ee_err_max_m)",
    )
    fk_table.add_argument(
        "--no-images",
        action="store_true",
        help="skip the simulated cameras: kinematics only, no 'from images' column",
    )
    _add_cameras_option(fk_table)
    fk_table.set_defaults(run=fk_table_command)

    render = commands.add_parser(
        "render",
        help="render the two cameras of the simulated world to PNGs, or a video of the motion",
        description=(
            "Render the simulated world's two cameras. Without --video: the arm placed at --q "
            "and the targets at time --t, one PNG per camera (DIR/camera1.png, "
            "DIR/camera2.png). With --video: the arm following the original world's joint "
            "sweeps from t = 0, both views side by side (camera1 left), to DIR/render.mp4, "
            "or DIR/render.gif where OpenCV cannot write MP4."
        ),
    )
    render.add_argument(
        "--out", required=True, metavar="DIR", help="output directory (created if need be)"
    )
    _add_robot_option(render)
    _add_cameras_option(render)
    still = render.add_argument_group("still images (without --video)")
    still.add_argument(
        "--q",
        nargs=4,
        type=_finite_float,
        metavar=("Q1", "Q2", "Q3", "Q4"),
        default=None,
        help="joint angles, rad, within the joint limits (default: 0 0 0 0)",
    )
    still.add_argument(
        "--t",
        type=_finite_float,
        metavar="T",
        default=None,
        help="time, s: where the targets are and the light sweep is (default: 0)",
    )
    still.add_argument(
        "--detections",
        action="store_true",
        help="draw what perception finds in the images on them (the arm's fitted joints, the "
        "sphere and the box), and write both views side by side to DIR/views.png",
    )
    video = render.add_argument_group("video")
    video.add_argument(
        "--video", action="store_true", help="render a video of the original joint motion"
    )
    video.add_argument(
        "--duration",
        type=_positive_float,
        metavar="S",
        default=None,
        help=f"length of the video, s (default: {DEFAULT_VIDEO_DURATION:g})",
    )
    video.add_argument(
        "--fps",
        type=_positive_float,
        metavar="N",
        default=None,
        help=f"frames per second, also the control rate (default: {DEFAULT_VIDEO_FPS:g})",
    )
    video.add_argument(
        "--joint1", action="store_true", help="sweep joint 1 too (the original keeps it at 0)"
    )
    world = render.add_argument_group("world")
    world.add_argument(
        "--no-light-sweep",
        action="store_true",
        help="keep the ambient light constant instead of sweeping it as the original does",
    )
    world.add_argument(
        "--noise",
        type=_non_negative_float,
        metavar="STD",
        default=0.0,
        help="standard deviation of Gaussian image noise, 8-bit levels (default: 0)",
    )
    world.add_argument(
        "--seed", type=int, metavar="N", default=0, help="seed of the image noise (default: 0)"
    )
    world.add_argument(
        "--scenario",
        metavar="FILE",
        default=None,
        help="TOML file of the targets' trajectories and the cameras (default: the original "
        "orbits and cameras)",
    )
    world.add_argument(
        "--resolution",
        nargs=2,
        type=_positive_int,
        metavar=("W", "H"),
        default=None,
        help="size of every camera's images, px, each keeping its field of view (default: the "
        "scenario's cameras' own, 800 800 for the original two)",
    )
    render.set_defaults(run=render_command)

    estimate = commands.add_parser(
        "estimate",
        help="estimate joints and targets from the cameras over the original motion, scored",
        description=(
            "Run the original joint motion in the simulated world with both targets moving and "
            "the light sweeping, estimate the joint angles and the targets from the two camera "
            "images alone, and score them against the world's ground truth: DIR/metrics.json, "
            "DIR/log.csv, DIR/joints.png and DIR/sphere.png. The 2020 report's pipeline "
            "(orthographic fusion, arctan2 joint angles) runs beside it as the baseline."
        ),
    )
    _add_run_options(estimate)
    estimate.add_argument(
        "--fps", type=_positive_float, metavar="N", default=30.0, help="camera rate (default 30)"
    )
    estimate.add_argument("--joint1", action="store_true", help="move joint 1 too: π sin(πt/15)")
    estimate.add_argument(
        "--scenario",
        metavar="FILE",
        default=None,
        help="TOML file of the targets' trajectories (default: the original orbits)",
    )
    _add_robot_option(estimate)
    _add_cameras_option(estimate)
    _add_record_option(estimate, "the run")
    estimate.set_defaults(run=estimate_command)

    track = commands.add_parser(
        "track",
        help="track the orange sphere with the end effector, from the cameras alone, scored",
        description=(
            "Close the loop: both camera images, 30 times a second, go through perception "
            "(joint angles and the filtered sphere) to the task-space controller, whose joint "
            "position commands the simulated servos follow (physics at 500 Hz). Scored against "
            "the world's ground truth: DIR/metrics.json, DIR/log.csv, DIR/tracking.png "
            "(the end effector against the sphere), and with --video DIR/video.mp4 (both views "
            "with the detections drawn). The original sphere leaves the arm's reach for part "
            "of its orbit; the metrics give that floor beside the error."
        ),
    )
    _add_run_options(track)
    track.add_argument(
        "--gains",
        choices=("default", "report"),
        default="default",
        help="the PID preset: default, or the 2020 report's Kp 0.5, Kd 0.2, Ki 1e-5",
    )
    track.add_argument(
        "--scenario",
        metavar="FILE",
        default=None,
        help="TOML file of the targets' trajectories (default: the original orbits)",
    )
    track.add_argument("--video", action="store_true", help="also write both views, annotated")
    track.add_argument(
        "--state-feedback",
        action="store_true",
        help="control on the true joint angles instead of the estimated ones (comparison only)",
    )
    track.add_argument(
        "--variant",
        choices=VARIANTS,
        default="none",
        help="spend the spare degree of freedom on the task stack (the whole arm kept from the "
        "box, the joints from their end stops): by recursive projectors, a weighted or a strict "
        "QP (each stage solved by daqp); none (default) does not",
    )
    track.add_argument(
        "--faults",
        metavar="FILE|standard",
        default=None,
        help="spoil the camera frames: a TOML file of [[fault]] tables (kinds black, drop, "
        "delay, noise, light, occluder; see ivr_pin/faults.py), or 'standard', one of each "
        "over 7-29 s",
    )
    track.add_argument("--seed", type=int, default=0, help="the faults' noise seed (default 0)")
    track.add_argument(
        "--drive",
        choices=("servo", "torque"),
        default="servo",
        help="how the joints are driven: servo (default: joint position commands at 30 Hz) or "
        "torque (a torque-level controller at the physics rate, 500 Hz, on the arm's encoders; "
        "the cameras give the targets)",
    )
    track.add_argument(
        "--controller",
        choices=("osc", "osc-kinematic", "torque-qp-strict", "torque-qp-weighted", "placo"),
        default="osc",
        help="with --drive torque: operational-space control with the dynamically consistent "
        "null space (osc), or with the kinematic projector I - J+J (osc-kinematic, to compare); "
        "or the stack as QPs over the joint accelerations within the effort and joint limits "
        "and the box damper, one per level (torque-qp-strict) or weighted (torque-qp-weighted); "
        "or the anchor, PlaCo's DynamicsSolver in its own environment (placo: make anchor)",
    )
    track.add_argument(
        "--joints",
        choices=("encoders", "cameras"),
        default="encoders",
        help="with --drive torque: the joints' state from the encoders (default) or from the "
        "cameras alone",
    )
    track.add_argument(
        "--encoder-noise",
        type=float,
        default=0.0,
        metavar="RAD",
        help="with --drive torque: the encoders' angle noise, rad (their velocity noise is ten "
        "times it, rad/s; default 0; angles are counted at 17 bits per turn)",
    )
    _add_robot_option(track)
    _add_cameras_option(track)
    _add_record_option(track, "the run")
    track.set_defaults(run=track_command)

    bench = commands.add_parser(
        "bench",
        help="run every benchmark and print one table of medians and ratios to the baselines",
        description=(
            "Every speed benchmark in this one process: kinematics (ArmModel against raw "
            "Pinocchio and the hand-written numpy K(q), J(q)), control (the controller's step "
            "on Pinocchio against the same on numpy), arm_box (the whole arm's distance from "
            "the box against pin.computeDistances), nullspace (the three-level task stack by "
            "projectors and by the strict and weighted QPs with daqp and OSQP, against pink "
            "with daqp and OSQP), world (rendering, physics, real-time factor) and vision "
            "(perception per frame pair). One table of medians, each against its baseline "
            "measured in the same run, and the goals met or missed; --json writes it. A full "
            "run takes several minutes; --quick about one, noisier."
        ),
    )
    bench.add_argument(
        "--only",
        nargs="+",
        metavar="NAME",
        default=list(BENCHMARKS),
        help=f"which benchmarks (default all: {' '.join(BENCHMARKS)})",
    )
    bench.add_argument("--quick", action="store_true", help="fewer repeats and frames")
    bench.add_argument("--json", metavar="FILE", default=None, help="also write the table as JSON")
    bench.set_defaults(run=bench_command)

    soak = commands.add_parser(
        "soak",
        help="run the closed loop for minutes on random targets: no NaN, no divergence, "
        "memory flat (run by hand)",
        description=(
            "The closed loop of `ivr-pin track` for --minutes of simulated time, the sphere "
            "hopping between random points within reach (a 1 s move, a 4 s hold) and the box "
            "near it. Fails (exit status 1) if a command is ever non-finite, if the loop "
            "diverges (misses 3 holds in a row: a hold is reached when the end effector is "
            "within 5 cm of the sphere over its second half), or if the process's memory grows "
            "(RSS sampled every 10 s, 50 MB or more after a 20 s warm-up). Reports the holds "
            "missed, the settled error and joint-limit overshoots. With --out, DIR/soak.json "
            "and DIR/soak.png."
        ),
    )
    soak.add_argument(
        "--minutes", type=_positive_float, default=10.0, help="simulated minutes (default 10)"
    )
    soak.add_argument("--seed", type=int, default=0, help="the random targets' seed")
    soak.add_argument(
        "--variant", choices=VARIANTS, default="none", help="the null-space controller"
    )
    soak.add_argument("--out", metavar="DIR", default=None, help="write soak.json and soak.png")
    _add_robot_option(soak)
    _add_cameras_option(soak)
    soak.set_defaults(run=soak_command)

    compare = commands.add_parser(
        "compare",
        help="run the loop once per null-space variant and compare them, scored; --suite: "
        "on every scenario of the suite",
        description=(
            "The closed loop of `ivr-pin track`, once per variant of null-space control (none, "
            "projector, qp-weighted, qp-strict) on the same scenario: a table of each one's "
            "tracking error, green-joint-to-box distance, joint-limit violations, step time and "
            "solver failures, and the goals met or missed; DIR/metrics.json, DIR/green_box.png "
            "(the green joint's distance from the box over time, every variant) and each run's "
            "own files in DIR/<variant>/; with --video DIR/<variant>.mp4. With --suite (the "
            "scenarios of ivr_pin.runs.scenario_suite: box-sweep, joint-limits, gimbal-lock, "
            "out-of-reach and the occlusion ones), or several --scenario files: every scenario "
            "× variant, one table (tracking RMS and its excess over none's, arm-box minimum and "
            "penetration frames, limit violations, frames near the gimbal lock, solver "
            "failures, step times), the goals on each scenario where the sphere stays within "
            "reach; DIR/suite.json, DIR/suite.png and per scenario DIR/<scenario>/metrics.json, "
            "DIR/<scenario>/runs.png and its runs' files."
        ),
    )
    compare.add_argument(
        "--out", required=True, metavar="DIR", help="output directory (created if need be)"
    )
    compare.add_argument(
        "--duration",
        type=_positive_float,
        metavar="S",
        default=None,
        help="seconds per run (default 30; with --suite each scenario's own, 12-18 s)",
    )
    compare.add_argument(
        "--variants",
        nargs="+",
        choices=(*VARIANTS, *SUITE_TORQUE_VARIANTS),
        default=list(VARIANTS),
        metavar="VARIANT",
        help=f"which to run (default: {' '.join(VARIANTS)}); with --suite also the torque "
        f"level's controllers with the whole stack, on the torque drive and the encoders: "
        f"{' '.join(SUITE_TORQUE_VARIANTS)}",
    )
    compare.add_argument(
        "--gains", choices=("default", "report"), default="default", help="the PID preset"
    )
    compare.add_argument(
        "--scenario",
        metavar="FILE",
        nargs="+",
        action="extend",
        default=None,
        help="TOML file(s) of the targets' trajectories (default: the original orbits); "
        "several (or the flag repeated) run as a suite",
    )
    compare.add_argument(
        "--suite",
        action="store_true",
        help="run the scenario suite (sim/scenarios: box-sweep, joint-limits, gimbal-lock, "
        "out-of-reach, occlusion-camera1/2 where present)",
    )
    compare.add_argument("--video", action="store_true", help="also write each run's two views")
    compare.add_argument(
        "--workers",
        type=_positive_int,
        metavar="N",
        default=None,
        help="with --suite or several --scenario files: runs side by side, one process each "
        "(default: one per available core; 1 runs them here, one after the other). The results "
        "are the same; the step timings then measure a shared machine",
    )
    compare.add_argument(
        "--drive",
        choices=("servo", "torque"),
        default="servo",
        help="torque: instead of the null-space variants, the torque-level controllers (osc, "
        "osc-kinematic, torque-qp-strict, torque-qp-weighted, each with the whole stack) and "
        "PlaCo's DynamicsSolver (placo, where `make anchor` has built it) back to back on one "
        "scenario, on the arm's encoders; one table (tracking, torques, saturation, energy, the "
        "lower levels' leak, clearance, step times), DIR/metrics.json, DIR/tracking.png",
    )
    compare.add_argument(
        "--controllers",
        nargs="+",
        choices=TORQUE_COMPARED,
        default=list(TORQUE_COMPARED),
        metavar="CONTROLLER",
        help=f"with --drive torque, which to run (default all: {' '.join(TORQUE_COMPARED)})",
    )
    _add_robot_option(compare)
    _add_cameras_option(compare)
    _add_record_option(
        compare, "each variant's (or controller's) run, under its name (not with --suite)"
    )
    compare.set_defaults(run=compare_command)

    calibrate = commands.add_parser(
        "calibrate",
        help="calibrate the cameras from the arm itself: intrinsics and poses, scored",
        description=(
            "Move the coloured arm through poses chosen to pin the cameras down (a first round "
            "spread for any camera, the rest picked for the cameras the first round found), "
            "find the joint spheres in every view, and estimate each camera's focal length, "
            "principal point, radial distortion and pose in the arm's base frame (the direct "
            "linear transform and solvePnP to start, then one robust bundle adjustment over "
            "all cameras and poses). Writes the camera models to DIR/cameras.toml (or "
            "--cameras-out FILE), which estimate, track and compare take as --cameras FILE, "
            "and DIR/metrics.json; prints each camera's reprojection error, its estimated "
            "uncertainty and its errors against the simulator's true cameras."
        ),
    )
    calibrate.add_argument(
        "--out", required=True, metavar="DIR", help="output directory (created if need be)"
    )
    calibrate.add_argument(
        "--scenario",
        metavar="FILE",
        default=None,
        help="TOML file whose cameras to calibrate (default: the original two); its targets "
        "are parked out of view",
    )
    calibrate.add_argument(
        "--poses",
        type=_positive_int,
        default=20,
        metavar="N",
        help="poses of the arm, 2-20 (default 20)",
    )
    calibrate.add_argument(
        "--noise",
        type=_finite_float,
        default=0.0,
        metavar="STD",
        help="Gaussian image noise, grey levels (default 0)",
    )
    calibrate.add_argument("--seed", type=int, default=0, help="poses' and noise's seed")
    calibrate.add_argument(
        "--distortion",
        choices=("auto", "none", "k1", "k1k2"),
        default="auto",
        help="radial distortion terms to estimate: chosen per camera by BIC (auto, default), "
        "or none, k1, k1 and k2",
    )
    calibrate.add_argument(
        "--principal-point",
        choices=("auto", "centre", "free"),
        default="auto",
        help="the principal point: chosen per camera by BIC (auto, default), the image's "
        "centre, or estimated",
    )
    calibrate.add_argument(
        "--cameras-out",
        metavar="FILE",
        default=None,
        help="where to write the camera models (default DIR/cameras.toml)",
    )
    calibrate.set_defaults(run=calibrate_command)

    sweep = commands.add_parser(
        "sweep",
        help="many scored runs (variants × gains × seeds × scenarios) in parallel on Dask",
        description=(
            "The closed loop of `ivr-pin track` once per combination of null-space variant, "
            "gains preset, seed and scenario, on a local Dask cluster (one process per worker) "
            "by default, on an existing one with --scheduler ADDRESS, or in this process with "
            "--scheduler serial; the same seeds give the same results either way. A seed sets "
            "the image noise and the start pose (each joint uniform within half its range "
            "around 0). Writes DIR/sweep.csv (one row per episode), DIR/metrics.json (the "
            "rows and a summary over seeds) and DIR/sweep.png, and prints a table over seeds."
        ),
    )
    _add_run_options(sweep)
    sweep.add_argument(
        "--variants",
        nargs="+",
        default=list(VARIANTS),
        metavar="VARIANT",
        help=f"null-space variants (default all: {' '.join(VARIANTS)})",
    )
    sweep.add_argument(
        "--gains",
        nargs="+",
        default=["default"],
        metavar="PRESET",
        help="PID presets: default, report (default: default)",
    )
    seeds = sweep.add_mutually_exclusive_group()
    seeds.add_argument(
        "--seeds", type=int, metavar="N", default=3, help="seeds 0 … N-1 (default 3)"
    )
    seeds.add_argument(
        "--seed-list", nargs="+", type=int, metavar="SEED", default=None, help="these seeds"
    )
    sweep.add_argument(
        "--scenarios",
        nargs="+",
        metavar="FILE",
        default=None,
        help="TOML files of the targets' trajectories (default: the original orbits)",
    )
    sweep.add_argument(
        "--noise",
        type=_non_negative_float,
        metavar="STD",
        default=0.0,
        help="Gaussian image noise, 8-bit levels (default 0: the seed then sets the start alone)",
    )
    sweep.add_argument(
        "--workers",
        type=int,
        metavar="N",
        default=None,
        help="local Dask workers, a process each (default: one per CPU, at most one per episode)",
    )
    sweep.add_argument(
        "--scheduler",
        metavar="ADDRESS|serial",
        default=None,
        help="an existing Dask scheduler (tcp://host:8786; its workers need ivr-pin and the "
        "scenario files), or 'serial' to run here, one after the other (default: a local "
        "cluster)",
    )
    _add_robot_option(sweep)
    _add_cameras_option(sweep)
    sweep.set_defaults(run=sweep_command)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``ivr-pin``; returns the exit status (2 for bad input, as argparse does)."""
    args = build_parser().parse_args(argv)
    try:
        status: int = args.run(args)
    except IvrPinError as error:
        print(f"ivr-pin {args.command}: error: {error}", file=sys.stderr)
        return 2
    return status


if __name__ == "__main__":
    sys.exit(main())
