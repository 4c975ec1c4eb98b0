"""The commands of ``ivr-pin``: one function per subcommand, from its parsed arguments to its
files, its printed summary and its exit status.

:func:`ivr_pin.runs.cli.build_parser` binds each to its subcommand (``args.run``). A command
prints the paths it wrote and its summary on stdout, its progress (:mod:`ivr_pin.runs.progress`)
and notes on stderr; it returns 0 when it ran, 1 when the run itself failed (``soak``,
``sweep``); bad input is an :class:`~ivr_pin.errors.InputError`, raised.
"""

import argparse
import contextlib
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ivr_pin.errors import InputError
from ivr_pin.runs.progress import Progress

if TYPE_CHECKING:
    from ivr_pin.camera import CameraModel
    from ivr_pin.runs.recording import RunRecording
    from ivr_pin.runs.video import RgbImage
    from ivr_pin.sim import World

DEFAULT_VIDEO_DURATION = 10.0
"""``render --video``: the video's length without ``--duration``, s."""
DEFAULT_VIDEO_FPS = 30.0
"""``render --video``: frames per second without ``--fps``."""


def fk_table_command(args: argparse.Namespace) -> int:
    from ivr_pin.model import ArmModel
    from ivr_pin.poses import read_poses
    from ivr_pin.resources import robot_urdf_path
    from ivr_pin.runs.fk_table import compute_fk_table, format_fk_table, write_fk_table

    if args.urdf is not None and args.robot is not None:
        raise InputError(
            f"give --urdf or --robot, not both (--robot {args.robot} is the bundled "
            f"{robot_urdf_path(args.robot).name}); got --urdf {args.urdf!r}"
        )
    # the world of the "from images" column is built from the model's URDF
    arm = ArmModel(args.urdf if args.robot is None else robot_urdf_path(args.robot))
    poses = None if args.poses is None else read_poses(args.poses, arm.nq)
    out = None if args.out is None else _output_dir(args.out)
    rows = compute_fk_table(
        arm, poses, from_images=not args.no_images, cameras=_camera_models(args)
    )
    print(format_fk_table(rows))
    if out is not None:
        write_fk_table(rows, out)
        print(out / "fk_table.txt")
        print(out / "metrics.json")
    return 0


def _world_for(args: argparse.Namespace) -> "World":
    """The world the ``render`` options describe (scenario, light, noise, seed, resolution)."""
    from ivr_pin.scenario import load_scenario
    from ivr_pin.sim import World

    # Read the scenario before building the world: a bad file then fails in milliseconds.
    scenario = None if args.scenario is None else load_scenario(args.scenario)
    return World(
        scenario,
        light_sweep=not args.no_light_sweep,
        image_noise_std=args.noise,
        seed=args.seed,
        resolution=None if args.resolution is None else (args.resolution[0], args.resolution[1]),
        robot=args.robot,
    )


@contextlib.contextmanager
def _recording(path: str | None) -> "Iterator[RunRecording | None]":
    """The ``--record`` file's recording while the run goes, closed after (None without)."""
    if path is None:
        yield None
        return
    from ivr_pin.runs.recording import RunRecording

    with RunRecording(path) as recording:
        yield recording


def _print_recording(path: str | None) -> None:
    if path is not None:
        print(f"{path} (open it with: rerun {path})")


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


def render_command(args: argparse.Namespace) -> int:
    """``render``: still images, or a video with ``--video``."""
    # Options of the other mode would be silently ignored; say so instead.
    if args.cameras is not None and not args.detections:
        raise InputError("--cameras applies only with --detections (perception's cameras)")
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
            images, summary = _with_detections(world, images, _camera_models(args))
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
    world: "World", images: dict[str, "RgbImage"], models: "dict[str, CameraModel] | None"
) -> tuple[dict[str, "RgbImage"], str]:
    """The images with what perception found in them drawn on, and a line on how well it did
    (perception given ``models``, or the world's true cameras)."""
    from ivr_pin.camera_file import matching_cameras
    from ivr_pin.runs.overlay import draw_detections
    from ivr_pin.vision.perception import Perception

    cameras = (
        world.camera_models() if models is None else matching_cameras(models, world.resolutions)
    )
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
    from ivr_pin.runs.video import SEPARATOR_WIDTH, VideoWriter, label, side_by_side
    from ivr_pin.trajectories import original_joint_motion

    duration = DEFAULT_VIDEO_DURATION if args.duration is None else args.duration
    fps = DEFAULT_VIDEO_FPS if args.fps is None else args.fps
    frames = max(1, round(duration * fps))
    dt = 1.0 / fps
    motion = original_joint_motion(move_joint1=args.joint1)
    with _world_for(args) as world:
        world.reset(motion(0.0), 0.0)
        directory = _output_dir(args.out)
        names = world.camera_names
        sizes = [world.resolutions[n] for n in names]
        frame_size = (
            sum(w for w, _ in sizes) + (len(names) - 1) * SEPARATOR_WIDTH,
            max(h for _, h in sizes),
        )
        with (
            VideoWriter(directory / "render", fps, frame_size) as video,
            Progress(frames, "render", "frame") as bar,
        ):
            for k in range(frames):
                if k:
                    # As the original publisher: q(t) of the last frame holds until this one.
                    world.step(motion(world.t), dt)
                images = world.render()
                video.write(
                    side_by_side([label(images[n], f"{n}  t = {world.t:.2f} s") for n in names])
                )
                bar.update_to(k + 1)
    print(video.path)
    note = f"; {video.fallback_reason}" if video.fallback_reason else ""
    print(f"ivr-pin render: wrote {video.description}{note}", file=sys.stderr)
    return 0


def _camera_models(args: argparse.Namespace) -> "dict[str, CameraModel] | None":
    """The ``--cameras FILE`` models (None without the option), read before any world is
    built: a bad file then fails in milliseconds."""
    from ivr_pin.camera_file import load_camera_file

    path = getattr(args, "cameras", None)
    return None if path is None else load_camera_file(path)


def calibrate_command(args: argparse.Namespace) -> int:
    from ivr_pin.runs.calibrate import (
        calibration_summary,
        run_calibration,
        write_calibration_outputs,
    )
    from ivr_pin.scenario import load_scenario

    if not 2 <= args.poses <= 20:
        raise InputError(f"--poses must be 2-20; got {args.poses}")
    if args.noise < 0:
        raise InputError(f"--noise must be ≥ 0; got {args.noise}")
    scenario = None if args.scenario is None else load_scenario(args.scenario)
    out = _output_dir(args.out)
    cameras_file = out / "cameras.toml" if args.cameras_out is None else Path(args.cameras_out)
    with Progress(args.poses, "calibrate", "pose") as bar:
        run = run_calibration(
            scenario,
            args.poses,
            args.noise,
            args.seed,
            args.distortion,
            args.principal_point,
            progress=lambda done, total: bar.update_to(done),
        )
    write_calibration_outputs(run, out, cameras_file)
    print(calibration_summary(run))
    print(cameras_file)
    print(out / "metrics.json")
    print(out / "calibration.png")
    return 0


def estimate_command(args: argparse.Namespace) -> int:
    from ivr_pin.runs.estimate import estimation_summary, run_estimation, write_estimation_outputs
    from ivr_pin.scenario import load_scenario

    # read the scenario before the world is built: a bad file then fails in milliseconds
    scenario = None if args.scenario is None else load_scenario(args.scenario)
    cameras = _camera_models(args)
    out = _output_dir(args.out)
    frames = max(1, round(args.duration * args.fps))
    with _recording(args.record) as record, Progress(frames, "estimate", "frame") as bar:
        log = run_estimation(
            args.duration,
            move_joint1=args.joint1,
            fps=args.fps,
            scenario=scenario,
            progress=lambda done, total: bar.update_to(done),
            robot=args.robot,
            record=record,
            cameras=cameras,
        )
    metrics = write_estimation_outputs(log, out)
    print(estimation_summary(metrics))
    for name in ("metrics.json", "log.csv", "joints.png", "sphere.png"):
        print(out / name)
    _print_recording(args.record)
    return 0


def track_command(args: argparse.Namespace) -> int:
    from ivr_pin.runs.loop import CAMERA_RATE
    from ivr_pin.runs.track import GAINS, EncoderSettings, run_tracking
    from ivr_pin.runs.tracking_outputs import tracking_summary, write_tracking_outputs
    from ivr_pin.scenario import load_scenario

    scenario = None if args.scenario is None else load_scenario(args.scenario)
    cameras = _camera_models(args)
    injector = None
    if args.faults is not None:
        from ivr_pin.faults import FaultInjector, load_faults, standard_faults

        faults = standard_faults() if args.faults == "standard" else load_faults(args.faults)
        injector = FaultInjector(faults, seed=args.seed)
    out = _output_dir(args.out)
    frames = max(1, round(args.duration * CAMERA_RATE))
    with _recording(args.record) as record, Progress(frames, "track", "frame") as bar:
        log = run_tracking(
            args.duration,
            GAINS[args.gains](),
            scenario=scenario,
            state_feedback=args.state_feedback,
            video=out / "video" if args.video else None,
            progress=lambda done, total: bar.update_to(done),
            fault=injector,
            variant=args.variant,
            drive=args.drive,
            torque_controller=args.controller,
            joint_source=args.joints,
            encoders=EncoderSettings(args.encoder_noise, 10 * args.encoder_noise),
            robot=args.robot,
            record=record,
            cameras=cameras,
        )
    metrics = write_tracking_outputs(log, out)
    print(tracking_summary(metrics, args.gains, args.state_feedback))
    names = ["metrics.json", "log.csv", "tracking.png"]
    names += [p.name for p in sorted(out.glob("video.*"))] if args.video else []
    for name in names:
        print(out / name)
    _print_recording(args.record)
    return 0


def bench_command(args: argparse.Namespace) -> int:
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


def soak_command(args: argparse.Namespace) -> int:
    from ivr_pin.runs.loop import CAMERA_RATE
    from ivr_pin.runs.soak import run_soak, soak_summary, write_soak_outputs

    out = None if args.out is None else _output_dir(args.out)
    frames = max(1, round(args.minutes * 60.0 * CAMERA_RATE))
    with Progress(frames, "soak", "frame") as bar:
        report = run_soak(
            args.minutes,
            seed=args.seed,
            variant=args.variant,
            progress=lambda done, total: bar.update_to(done),
            robot=args.robot,
            cameras=_camera_models(args),
        )
    print(soak_summary(report))
    if out is not None:
        write_soak_outputs(report, out)
        print(out / "soak.json")
        print(out / "soak.png")
    return 0 if not report.failures else 1


def compare_command(args: argparse.Namespace) -> int:
    """``compare``: the variants on one scenario, or with ``--suite`` / several ``--scenario``
    files every scenario × variant."""
    from ivr_pin.runs.compare import comparison_table, run_comparison, write_comparison_outputs
    from ivr_pin.runs.loop import CAMERA_RATE
    from ivr_pin.runs.scenario_suite import scenarios_from_files
    from ivr_pin.runs.track import GAINS
    from ivr_pin.scenario import load_scenario

    files = list(args.scenario or [])
    if args.cameras is not None and (args.suite or len(files) > 1 or args.drive == "torque"):
        raise InputError(
            "--cameras is for one scenario's servo runs: not with --suite, several "
            "--scenario files or --drive torque"
        )
    if args.drive == "torque":
        return _compare_torque(args, files)
    if args.suite and files:
        raise InputError(
            "--suite runs the suite's own scenarios; give either --suite or --scenario FILE ..."
        )
    if args.suite or len(files) > 1:
        if args.record is not None:
            raise InputError(
                "--record writes one scenario's runs; the suite's run in processes of their own "
                "(record one scenario at a time: --scenario FILE --record FILE.rrd)"
            )
        return _compare_suite(args, files)
    # one of the suite's files keeps its start pose (box-sweep's elbow on the box's side)
    entry = scenarios_from_files(files)[0] if files else None
    scenario = None if entry is None else load_scenario(entry.path)
    cameras = _camera_models(args)
    duration = 30.0 if args.duration is None else args.duration
    out = _output_dir(args.out)
    frames = max(1, round(duration * CAMERA_RATE))
    variants = args.variants
    with (
        _recording(args.record) as record,
        Progress(frames * len(variants), "compare", "frame") as bar,
    ):
        done_before = {name: index * frames for index, name in enumerate(variants)}

        def progress(name: str, done: int, total: int) -> None:
            bar.update_to(done_before[name] + done, note=name)

        logs = run_comparison(
            duration,
            variants,
            GAINS[args.gains](),
            scenario=scenario,
            video_dir=out if args.video else None,
            progress=progress,
            q0=None if entry is None else entry.start_q,
            robot=args.robot,
            record=record,
            cameras=cameras,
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
    _print_recording(args.record)
    return 0


def _compare_torque(args: argparse.Namespace, files: list[str]) -> int:
    """``compare --drive torque``: the torque-level controllers and PlaCo on one scenario."""
    from ivr_pin.runs.loop import CAMERA_RATE
    from ivr_pin.runs.scenario_suite import scenarios_from_files
    from ivr_pin.runs.torque_compare import (
        anchor_available,
        run_torque_comparison,
        torque_comparison_table,
        write_torque_comparison,
    )
    from ivr_pin.scenario import load_scenario

    if args.suite or len(files) > 1:
        raise InputError("--drive torque compares on one scenario: give at most one --scenario")
    entry = scenarios_from_files(files)[0] if files else None
    scenario = None if entry is None else load_scenario(entry.path)
    duration = 30.0 if args.duration is None else args.duration
    out = _output_dir(args.out)
    frames = max(1, round(duration * CAMERA_RATE))
    controllers = list(args.controllers)
    missing = "placo" in controllers and not anchor_available()
    if missing:
        controllers.remove("placo")
    with (
        _recording(args.record) as record,
        Progress(frames * len(controllers), "compare", "frame") as bar,
    ):
        done_before = {name: index * frames for index, name in enumerate(controllers)}

        def progress(name: str, done: int, total: int) -> None:
            bar.update_to(done_before[name] + done, note=name)

        logs = run_torque_comparison(
            duration,
            controllers,
            scenario=scenario,
            q0=None if entry is None or entry.start_q is None else np.array(entry.start_q),
            progress=progress,
            robot=args.robot,
            record=record,
        )
    metrics = write_torque_comparison(logs, out)
    print(torque_comparison_table(metrics, missing))
    print(out / "metrics.json")
    print(out / "tracking.png")
    for name in logs:
        print(out / name, "(metrics.json, log.csv, tracking.png)")
    _print_recording(args.record)
    return 0


def _compare_suite(args: argparse.Namespace, files: list[str]) -> int:
    """``compare --suite`` or ``compare --scenario A B ...``: one table of scenario × variant."""
    from ivr_pin.runs.compare import run_suite, suite_table
    from ivr_pin.runs.local_cluster import available_cores
    from ivr_pin.runs.loop import CAMERA_RATE
    from ivr_pin.runs.scenario_suite import scenarios_from_files, suite_scenarios
    from ivr_pin.runs.track import GAINS

    scenarios = suite_scenarios() if args.suite else scenarios_from_files(files)
    out = _output_dir(args.out)
    variants = args.variants
    frames = {
        s.name: max(
            1, round((s.duration_s if args.duration is None else args.duration) * CAMERA_RATE)
        )
        for s in scenarios
    }
    total = sum(frames[s.name] for s in scenarios) * len(variants)
    done_by_run: dict[tuple[str, str], int] = {}
    workers = available_cores() if args.workers is None else args.workers
    with Progress(total, "compare", "frame") as bar:

        def progress(scenario: str, variant: str, done: int, _: int) -> None:
            done_by_run[scenario, variant] = done
            bar.update_to(sum(done_by_run.values()), note=f"{scenario} {variant}")

        summary = run_suite(
            scenarios,
            out,
            variants,
            GAINS[args.gains](),
            duration=args.duration,
            video=args.video,
            progress=progress,
            workers=workers,
            robot=args.robot,
        )
    print(suite_table(summary))
    print(out / "suite.json")
    print(out / "suite.png")
    for entry in scenarios:
        print(out / entry.name, "(metrics.json, runs.png, and each variant's run files)")
    return 0


def sweep_command(args: argparse.Namespace) -> int:
    """``sweep``: variants × gains × seeds × scenarios, serially or on Dask."""
    import time

    from ivr_pin.runs.local_cluster import available_cores
    from ivr_pin.runs.sweep import (
        SERIAL,
        EpisodeError,
        EpisodeResult,
        episodes,
        run_sweep,
        validate_episodes,
    )
    from ivr_pin.runs.sweep_outputs import sweep_table, write_sweep_outputs

    if args.seed_list is not None:
        seeds = args.seed_list
    elif args.seeds < 1:
        raise InputError(f"--seeds must be ≥ 1; got {args.seeds}")
    else:
        seeds = list(range(args.seeds))
    if args.workers is not None and args.workers < 1:
        raise InputError(f"--workers must be ≥ 1; got {args.workers}")
    grid = episodes(
        args.variants,
        args.gains,
        seeds,
        args.scenarios or [None],
        args.duration,
        args.noise,
        robot=args.robot,
        cameras=args.cameras,
    )
    # every scenario file is read here, before a cluster starts (run_sweep would, after)
    validate_episodes(grid)
    scheduler = args.scheduler
    workers = args.workers if args.workers is not None else min(len(grid), available_cores())
    out = _output_dir(args.out)
    where = (
        "serially" if scheduler == SERIAL
        else f"on {workers} local Dask workers" if scheduler is None
        else f"on the Dask cluster at {scheduler}"
    )  # fmt: skip
    count = f"{len(grid)} episode{'s' if len(grid) > 1 else ''}"
    print(f"ivr-pin sweep: {count} {where}", file=sys.stderr)
    began = time.perf_counter()
    with Progress(len(grid), "sweep", "episode") as bar:

        def progress(done: int, total: int, row: EpisodeResult) -> None:
            bar.update_to(done, note=row.episode.describe())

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
