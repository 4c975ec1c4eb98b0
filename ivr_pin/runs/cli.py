"""The ``ivr-pin`` command line."""

import argparse
import math
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ivr_pin import __version__
from ivr_pin.control.variants import VARIANTS
from ivr_pin.errors import InputError, IvrPinError

if TYPE_CHECKING:
    from ivr_pin.runs.video import RgbImage
    from ivr_pin.sim import World

_DEFAULT_DURATION = 10.0
_DEFAULT_FPS = 30.0


def _fk_table(args: argparse.Namespace) -> int:
    from ivr_pin.model import ArmModel
    from ivr_pin.poses import read_poses
    from ivr_pin.runs.fk_table import compute_fk_table, format_fk_table, write_fk_table

    arm = ArmModel(args.urdf)
    poses = None if args.poses is None else read_poses(args.poses, arm.nq)
    out = None if args.out is None else _output_dir(args.out)
    rows = compute_fk_table(arm, poses, from_images=not args.no_images)
    print(format_fk_table(rows))
    if out is not None:
        write_fk_table(rows, out)
        print(out / "fk_table.txt")
        print(out / "metrics.json")
    return 0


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


def _world_for(args: argparse.Namespace) -> "World":
    """The world the ``render`` options describe (scenario, light, noise, seed, resolution)."""
    from ivr_pin.sim import World
    from ivr_pin.trajectories import load_scenario

    # Read the scenario before building the world: a bad file then fails in milliseconds.
    scenario = None if args.scenario is None else load_scenario(args.scenario)
    width, height = args.resolution
    return World(
        scenario,
        light_sweep=not args.no_light_sweep,
        image_noise_std=args.noise,
        seed=args.seed,
        resolution=(width, height),
    )


def _output_dir(path: str) -> Path:
    """``path`` as a directory, created if need be."""
    directory = Path(path)
    try:
        directory.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise InputError(
            f"cannot create the output directory {path!r}: {error.strerror or error}"
        ) from None
    return directory


def _render(args: argparse.Namespace) -> int:
    """``render``: still images, or a video with ``--video``."""
    # Options of the other mode would be silently ignored; say so instead.
    if args.video:
        still_only = [
            name for name, value in (("--q", args.q), ("--t", args.t)) if value is not None
        ] + (["--detections"] if args.detections else [])
        if still_only:
            verb = "apply" if len(still_only) > 1 else "applies"
            raise InputError(
                f"{' and '.join(still_only)} only {verb} without --video (the video follows "
                "the original joint motion from t = 0)"
            )
        return _render_video(args)
    video_only = [
        name
        for name, given in (
            ("--duration", args.duration is not None),
            ("--fps", args.fps is not None),
            ("--joint1", args.joint1),
        )
        if given
    ]
    if video_only:
        verb = "apply" if len(video_only) > 1 else "applies"
        raise InputError(f"{', '.join(video_only)} only {verb} with --video")
    return _render_still(args)


def _render_still(args: argparse.Namespace) -> int:
    """``render`` without ``--video``: one PNG per camera at ``--q`` and ``--t``."""
    from PIL import Image

    t = 0.0 if args.t is None else args.t
    with _world_for(args) as world:
        # q = None is the arm at all zeros.
        world.reset(args.q, t)
        images = world.render()
        if args.detections:
            images, summary = _with_detections(world, images)
            print(summary, file=sys.stderr)
    directory = _output_dir(args.out)
    outputs = dict(images)
    if args.detections:
        from ivr_pin.runs.video import label, side_by_side

        outputs["views"] = side_by_side([label(images[n], n) for n in world.camera_names])
    for name, image in outputs.items():
        path = directory / f"{name}.png"
        try:
            Image.fromarray(image).save(path)
        except OSError as error:
            raise InputError(f"cannot write {path}: {error.strerror or error}") from None
        print(path)
    return 0


def _with_detections(
    world: "World", images: dict[str, "RgbImage"]
) -> tuple[dict[str, "RgbImage"], str]:
    """The images with what perception found in them drawn on, and a line on how well it did."""
    from ivr_pin.runs.overlay import draw_detections
    from ivr_pin.vision.perception import Perception

    cameras = world.camera_models()
    estimate = Perception(cameras, world.arm).perceive_still(images, world.t)
    truth = world.truth()
    drawn = {n: draw_detections(images[n], estimate, cameras[n], world.arm) for n in images}
    joint_error = float(np.max(np.abs(estimate.q - truth.q)))
    sphere_error = float(np.linalg.norm(estimate.sphere.position - truth.sphere))
    summary = (
        f"detections: joints within {joint_error:.3f} rad of the truth, sphere within "
        f"{sphere_error:.3f} m"
    )
    return drawn, summary


def _render_video(args: argparse.Namespace) -> int:
    """``render --video``: both views side by side over the original joint motion."""
    from tqdm import tqdm

    from ivr_pin.runs.video import SEPARATOR_WIDTH, VideoWriter, label, side_by_side
    from ivr_pin.trajectories import original_joint_motion

    duration = _DEFAULT_DURATION if args.duration is None else args.duration
    fps = _DEFAULT_FPS if args.fps is None else args.fps
    frames = max(1, round(duration * fps))
    dt = 1.0 / fps
    motion = original_joint_motion(move_joint1=args.joint1)
    with _world_for(args) as world:
        world.reset(motion(0.0), 0.0)
        directory = _output_dir(args.out)
        names = world.camera_names
        width, height = world.resolution
        frame_size = (len(names) * width + (len(names) - 1) * SEPARATOR_WIDTH, height)
        with VideoWriter(directory / "render", fps, frame_size) as video:
            for k in tqdm(range(frames), desc="render", unit="frame", file=sys.stderr):
                if k:
                    # As the original publisher: q(t) of the last frame holds until this one.
                    world.step(motion(world.t), dt)
                images = world.render()
                video.write(
                    side_by_side([label(images[n], f"{n}  t = {world.t:.2f} s") for n in names])
                )
    print(video.path)
    note = f"; {video.fallback_reason}" if video.fallback_reason else ""
    print(f"ivr-pin render: wrote {video.description}{note}", file=sys.stderr)
    return 0


def _estimate(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from ivr_pin.runs.estimate import run_estimation, write_estimation_outputs

    out = _output_dir(args.out)
    frames = max(1, round(args.duration * args.fps))
    with tqdm(total=frames, desc="estimate", unit="frame", file=sys.stderr) as bar:
        log = run_estimation(
            args.duration,
            move_joint1=args.joint1,
            fps=args.fps,
            progress=lambda done, total: bar.update(done - bar.n),
        )
    metrics = write_estimation_outputs(log, out)
    print(_estimation_summary(metrics))
    for name in ("metrics.json", "log.csv", "joints.png", "sphere.png"):
        print(out / name)
    return 0


def _track(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from ivr_pin.runs.track import CAMERA_RATE, GAINS, run_tracking, write_tracking_outputs
    from ivr_pin.trajectories import load_scenario

    scenario = None if args.scenario is None else load_scenario(args.scenario)
    injector = None
    if args.faults is not None:
        from ivr_pin.faults import FaultInjector, load_faults, standard_faults

        faults = standard_faults() if args.faults == "standard" else load_faults(args.faults)
        injector = FaultInjector(faults, seed=args.seed)
    out = _output_dir(args.out)
    frames = max(1, round(args.duration * CAMERA_RATE))
    with tqdm(total=frames, desc="track", unit="frame", file=sys.stderr) as bar:
        log = run_tracking(
            args.duration,
            GAINS[args.gains](),
            scenario=scenario,
            state_feedback=args.state_feedback,
            video=out / "video" if args.video else None,
            progress=lambda done, total: bar.update(done - bar.n),
            fault=injector,
            variant=args.variant,
        )
    metrics = write_tracking_outputs(log, out)
    print(_tracking_summary(metrics, args.gains, args.state_feedback))
    names = ["metrics.json", "log.csv", "tracking.png"]
    names += [p.name for p in sorted(out.glob("video.*"))] if args.video else []
    for name in names:
        print(out / name)
    return 0


def _bench(args: argparse.Namespace) -> int:
    from ivr_pin.runs.benchmarks.suite import bench_table, run_benchmarks, write_bench_json

    def announce(name: str) -> None:
        print(f"ivr-pin bench: {name} ...", file=sys.stderr, flush=True)

    rows = run_benchmarks(args.only, quick=args.quick, progress=announce)
    print(bench_table(rows))
    if args.json is not None:
        path = Path(args.json)
        write_bench_json(rows, path)
        print(path)
    return 0


def _soak(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from ivr_pin.runs.soak import run_soak, soak_summary, write_soak_outputs
    from ivr_pin.runs.track import CAMERA_RATE

    out = None if args.out is None else _output_dir(args.out)
    frames = max(1, round(args.minutes * 60.0 * CAMERA_RATE))
    with tqdm(total=frames, desc="soak", unit="frame", file=sys.stderr) as bar:
        report = run_soak(
            args.minutes,
            seed=args.seed,
            variant=args.variant,
            progress=lambda done, total: bar.update(done - bar.n),
        )
    print(soak_summary(report))
    if out is not None:
        write_soak_outputs(report, out)
        print(out / "soak.json")
        print(out / "soak.png")
    return 0 if not report.failures else 1


def _tracking_summary(metrics: dict[str, object], gains: str, state_feedback: bool) -> str:
    """The headline figures of a tracking run."""
    source = "true joint angles (comparison only)" if state_feedback else "the cameras alone"
    return "\n".join(
        [
            f"gains {gains}, joints from {source}; after the first {metrics['settle_s']:.0f} s:",
            f"  tracking error RMS {metrics['tracking_rms_m']:.3f} m, max "
            f"{metrics['tracking_max_m']:.3f} m",
            f"  of which out of reach (no controller can do better): RMS "
            f"{metrics['reach_floor_rms_m']:.3f} m; above that floor: RMS "
            f"{metrics['tracking_excess_rms_m']:.3f} m, "
            f"max {metrics['tracking_excess_max_m']:.3f} m",
            f"  where the sphere is within reach ({metrics['reachable_fraction']:.0%} of the "
            f"time): RMS {metrics['tracking_reachable_rms_m']:.3f} m",
            f"  joint limit violations {metrics['joint_limit_violations']}, refused estimates "
            f"{metrics['refused_steps']}; controller step median {metrics['step_median_us']:.1f} "
            f"µs, p99 {metrics['step_p99_us']:.1f} µs; vision {metrics['vision_ms_median']:.2f} ms",
            f"  null space: {metrics['variant']}; green joint to box min "
            f"{metrics['green_box_min_m']:.3f} m, mean {metrics['green_box_mean_m']:.3f} m; "
            f"solver failures {metrics['solver_failures']}",
            *_fault_summary(metrics),
        ]
    )


def _fault_summary(metrics: dict[str, object]) -> list[str]:
    """A line on the injected faults, if there were any."""
    if not metrics["fault_frames"]:
        return []
    kinds = metrics["fault_frames_by_kind"]
    assert isinstance(kinds, dict)
    touched = ", ".join(f"{kind} {count}" for kind, count in kinds.items() if count)
    return [
        f"  faults in {metrics['fault_frames']} frame pairs ({touched}); dropped views "
        f"{metrics['dropped_views']}; above the reach floor the error was RMS "
        f"{metrics['tracking_excess_rms_during_faults_m']:.3f} m during them (and "
        f"{metrics['fault_recovery_s']:g} s after), "
        f"{metrics['tracking_excess_rms_without_faults_m']:.3f} m otherwise"
    ]


def _compare(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from ivr_pin.runs.compare import comparison_table, run_comparison, write_comparison_outputs
    from ivr_pin.runs.track import CAMERA_RATE, GAINS
    from ivr_pin.trajectories import load_scenario

    scenario = None if args.scenario is None else load_scenario(args.scenario)
    out = _output_dir(args.out)
    frames = max(1, round(args.duration * CAMERA_RATE))
    variants = args.variants
    with tqdm(total=frames * len(variants), desc="compare", unit="frame", file=sys.stderr) as bar:
        done_before = {name: index * frames for index, name in enumerate(variants)}

        def progress(name: str, done: int, total: int) -> None:
            bar.set_postfix_str(name, refresh=False)
            bar.update(done_before[name] + done - bar.n)

        logs = run_comparison(
            args.duration,
            variants,
            GAINS[args.gains](),
            scenario=scenario,
            video_dir=out if args.video else None,
            progress=progress,
        )
    metrics = write_comparison_outputs(logs, out)
    print(comparison_table(metrics))
    print(out / "metrics.json")
    print(out / "green_box.png")
    for name in variants:
        print(out / name, "(metrics.json, log.csv, tracking.png)")
    if args.video:
        for path in sorted(out.glob("*.mp4")) + sorted(out.glob("*.gif")):
            print(path)
    return 0


def _sweep(args: argparse.Namespace) -> int:
    """``sweep``: variants × gains × seeds × scenarios, serially or on Dask."""
    import os
    import time

    from tqdm import tqdm

    from ivr_pin.runs.sweep import (
        SERIAL,
        EpisodeError,
        EpisodeResult,
        episodes,
        run_sweep,
        sweep_table,
        validate_episodes,
        write_sweep_outputs,
    )

    if args.seed_list is not None:
        seeds = args.seed_list
    elif args.seeds < 1:
        raise InputError(f"--seeds must be ≥ 1; got {args.seeds}")
    else:
        seeds = list(range(args.seeds))
    if args.workers is not None and args.workers < 1:
        raise InputError(f"--workers must be ≥ 1; got {args.workers}")
    grid = episodes(
        args.variants, args.gains, seeds, args.scenarios or [None], args.duration, args.noise
    )
    # every scenario file is read here, before a cluster starts (run_sweep would, after)
    validate_episodes(grid)
    scheduler = args.scheduler
    workers = args.workers if args.workers is not None else min(len(grid), os.cpu_count() or 1)
    out = _output_dir(args.out)
    where = (
        "serially" if scheduler == SERIAL
        else f"on {workers} local Dask workers" if scheduler is None
        else f"on the Dask cluster at {scheduler}"
    )  # fmt: skip
    count = f"{len(grid)} episode{'s' if len(grid) > 1 else ''}"
    print(f"ivr-pin sweep: {count} {where}", file=sys.stderr)
    began = time.perf_counter()
    with tqdm(total=len(grid), desc="sweep", unit="episode", file=sys.stderr) as bar:

        def progress(done: int, total: int, row: EpisodeResult) -> None:
            bar.set_postfix_str(row.episode.describe(), refresh=False)
            bar.update(done - bar.n)

        try:
            rows = run_sweep(grid, scheduler, workers, progress)
        except EpisodeError as error:
            # not bad input: the run itself failed
            print(f"ivr-pin sweep: error: {error}", file=sys.stderr)
            return 1
    elapsed = time.perf_counter() - began
    write_sweep_outputs(rows, out)
    print(sweep_table(rows))
    print(f"{count} {where} in {elapsed:.1f} s")
    for name in ("sweep.csv", "metrics.json", "sweep.png"):
        print(out / name)
    return 0


def _estimation_summary(metrics: dict[str, object]) -> str:
    """The headline figures of an estimation run, as a short table."""
    rms = metrics["joint_rms_rad"]
    peak = metrics["joint_max_rad"]
    assert isinstance(rms, dict) and isinstance(peak, dict)
    lines = [f"{'joint':<8}{'model RMS':>12}{'model max':>12}{'report RMS':>12}{'report max':>12}"]
    for joint in rms["model"]:
        lines.append(
            f"{joint:<8}{rms['model'][joint]:12.4f}{peak['model'][joint]:12.4f}"
            f"{rms['baseline'][joint]:12.4f}{peak['baseline'][joint]:12.4f}"
        )
    lines.append("(rad; the report's method assumes joint 1 = 0)")
    lines.append(
        f"sphere: median {metrics['sphere_err_median_m']:.3f} m, p95 "
        f"{metrics['sphere_err_p95_m']:.3f} m (report's orthographic fusion: median "
        f"{metrics['sphere_baseline_err_median_m']:.3f} m); box median "
        f"{metrics['box_err_median_m']:.3f} m"
    )
    lines.append(
        f"sphere/box told apart in {100 * float(metrics['classification_accuracy']):.1f} % of "  # type: ignore[arg-type]
        f"{metrics['classified_frames']} frames; {metrics['frames']} frames, "
        f"{metrics['occluded_frames']} with something hidden; vision "
        f"{metrics['vision_ms_median']:.2f} ms median per frame pair"
    )
    return "\n".join(lines)


def _add_run_options(command: argparse.ArgumentParser) -> None:
    """The options every scored run takes: where its files go and how long it runs."""
    command.add_argument(
        "--out", required=True, metavar="DIR", help="output directory (created if need be)"
    )
    command.add_argument(
        "--duration", type=_positive_float, metavar="S", default=30.0, help="seconds (default 30)"
    )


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
        "--urdf", default=None, help="URDF of the arm (default: the bundled urdf/ivr_arm.urdf)"
    )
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
    fk_table.set_defaults(run=_fk_table)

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
        help=f"length of the video, s (default: {_DEFAULT_DURATION:g})",
    )
    video.add_argument(
        "--fps",
        type=_positive_float,
        metavar="N",
        default=None,
        help=f"frames per second, also the control rate (default: {_DEFAULT_FPS:g})",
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
        help="TOML file of the targets' trajectories (default: the original orbits)",
    )
    world.add_argument(
        "--resolution",
        nargs=2,
        type=_positive_int,
        metavar=("W", "H"),
        default=[800, 800],
        help="size of each camera image, px, at most 800 × 800 (default: 800 800)",
    )
    render.set_defaults(run=_render)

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
    estimate.set_defaults(run=_estimate)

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
        help="spend the spare degree of freedom keeping the green joint from the box: by the "
        "null-space projector, a weighted or a strict QP (OSQP); none (default) does not",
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
    track.set_defaults(run=_track)

    bench = commands.add_parser(
        "bench",
        help="run every benchmark and print one table of medians and ratios to the baselines",
        description=(
            "Every speed benchmark in this one process: kinematics (ArmModel against raw "
            "Pinocchio and the hand-written numpy K(q), J(q)), control (the controller's step "
            "on Pinocchio against the same on numpy), nullspace (the projector and the "
            "persistent-OSQP QPs against pink with daqp and OSQP and qpsolvers' OSQP and daqp "
            "on the same problems), world (rendering, physics, real-time factor) and vision "
            "(perception per frame pair). One table of medians, each against its baseline "
            "measured in the same run, and the goals met or missed; --json writes it. A full "
            "run takes several minutes; --quick about one, noisier."
        ),
    )
    bench.add_argument(
        "--only",
        nargs="+",
        metavar="NAME",
        default=["kinematics", "control", "nullspace", "world", "vision"],
        help="which benchmarks (default all: kinematics control nullspace world vision)",
    )
    bench.add_argument("--quick", action="store_true", help="fewer repeats and frames")
    bench.add_argument("--json", metavar="FILE", default=None, help="also write the table as JSON")
    bench.set_defaults(run=_bench)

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
    soak.set_defaults(run=_soak)

    compare = commands.add_parser(
        "compare",
        help="run the loop once per null-space variant and compare them, scored",
        description=(
            "The closed loop of `ivr-pin track`, once per variant of null-space control (none, "
            "projector, qp-weighted, qp-strict) on the same scenario: a table of each one's "
            "tracking error, green-joint-to-box distance, joint-limit violations, step time and "
            "solver failures, and the goals met or missed; DIR/metrics.json, DIR/green_box.png "
            "(the green joint's distance from the box over time, every variant) and each run's "
            "own files in DIR/<variant>/; with --video DIR/<variant>.mp4."
        ),
    )
    _add_run_options(compare)
    compare.add_argument(
        "--variants",
        nargs="+",
        choices=VARIANTS,
        default=list(VARIANTS),
        metavar="VARIANT",
        help=f"which to run (default all: {' '.join(VARIANTS)})",
    )
    compare.add_argument(
        "--gains", choices=("default", "report"), default="default", help="the PID preset"
    )
    compare.add_argument(
        "--scenario", metavar="FILE", default=None, help="TOML file of the targets' trajectories"
    )
    compare.add_argument("--video", action="store_true", help="also write each run's two views")
    compare.set_defaults(run=_compare)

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
    sweep.set_defaults(run=_sweep)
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
