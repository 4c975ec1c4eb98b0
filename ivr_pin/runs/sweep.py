"""``ivr-pin sweep``: many closed-loop episodes (variants × gains × seeds × scenarios), in parallel.

An :class:`Episode` is one :func:`~ivr_pin.runs.track.run_tracking` run, described by plain
data (names, a seed, a file path, numbers) so that it pickles to another process or machine.
:func:`run_episode` runs one, building its own World, and returns its :class:`EpisodeResult`:
the episode's fields and the scalar metrics of
:func:`~ivr_pin.runs.tracking_metrics.tracking_metrics`.
:func:`run_sweep` runs many, in this process (``scheduler="serial"``) or on Dask distributed:
a local cluster of one single-threaded process per worker by default (each process renders
headless through its own EGL context), or an existing cluster by its scheduler's address.

Seeds. The seed is the whole of an episode's randomness: it seeds the World's image noise
(``World(seed=seed)``, as ``run_tracking(seed=seed)`` does) and the start pose,
:func:`start_pose`: each joint uniform within :data:`START_FRACTION` of its range around 0,
drawn from its own stream (``numpy.random.default_rng([seed, 1])``), so that the start does not
share random numbers with the noise. The same seed gives the same episode, serially and on any
worker; only the timings (``step_median_us``, ``step_p99_us``, ``vision_ms_median``, ``wall_s``)
differ. One episode is reproduced alone by::

    run_tracking(duration_s, GAINS[gains](), scenario=load_scenario(scenario),
                 q0=start_pose(seed, arm.lower, arm.upper), variant=variant,
                 image_noise_std=image_noise_std, seed=seed, robot=robot)

The start may be far from the sphere: the metrics leave out the first
:data:`~ivr_pin.runs.tracking_metrics.SETTLE_S` seconds, the approach (an episode no longer
than that is scored over every frame, approach included).

:mod:`ivr_pin.runs.sweep_outputs` aggregates the rows over seeds and writes them (a table, CSV,
JSON and a plot).

On an existing cluster every worker needs ivr-pin installed and the scenario files at the same
paths; an episode that fails there is reported by :class:`EpisodeError`, naming it.
"""

import itertools
import math
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ivr_pin.camera_file import load_camera_file, matching_cameras
from ivr_pin.control.variants import VARIANTS
from ivr_pin.errors import InputError, IvrPinError
from ivr_pin.joint_vectors import FloatArray
from ivr_pin.resources import ROBOTS, robot_urdf_path
from ivr_pin.runs.local_cluster import check_workers, local_client
from ivr_pin.runs.track import GAINS, run_tracking
from ivr_pin.runs.tracking_metrics import tracking_metrics
from ivr_pin.scenario import Scenario, load_scenario

if TYPE_CHECKING:
    # imported where a sweep runs on Dask: the serial path and the CLI's start stay light
    from distributed import Client

SERIAL = "serial"
"""The ``scheduler`` of :func:`run_sweep` that runs every episode in this process, in order."""
START_FRACTION = 0.5
"""The start pose's joints are uniform within this fraction of each joint's range around 0:
joint 1 within ±π/2 rad, joints 2–4 within ±π/4 rad (the limits are ±π and ±π/2)."""
TIMING_FIELDS: tuple[str, ...] = ("step_median_us", "step_p99_us", "vision_ms_median", "wall_s")
"""The fields of :class:`EpisodeResult` that are measured times: they differ from run to run."""


@dataclass(frozen=True)
class Episode:
    """One closed-loop run of a sweep.

    Attributes:
        variant: the null-space controller, one of :data:`VARIANTS`.
        gains: the PID preset, a name in :data:`~ivr_pin.runs.track.GAINS`.
        seed: ≥ 0; the image noise's and the start pose's (:func:`start_pose`).
        scenario: a scenario TOML file's path, or ``None`` for the original orbits.
        duration_s: s.
        image_noise_std: Gaussian noise on every rendered pixel, grey levels.
        robot: the bundled robot (:data:`~ivr_pin.resources.ROBOTS`), which travels with the
            episode to its worker.
        cameras: a camera-model file's path (:mod:`ivr_pin.camera_file`) perception is given
            in place of the true cameras, or ``None``.
    """

    variant: str
    gains: str
    seed: int
    scenario: str | None
    duration_s: float
    image_noise_std: float
    robot: str = "coloured"
    cameras: str | None = None

    @property
    def scenario_name(self) -> str:
        """The scenario file's stem, or ``original``."""
        return "original" if self.scenario is None else Path(self.scenario).stem

    def describe(self) -> str:
        """A short label: ``qp-strict, gains default, seed 3, original, 30 s, noise 0``."""
        return (
            f"{self.variant}, gains {self.gains}, seed {self.seed}, {self.scenario_name}, "
            f"{self.duration_s:g} s, noise {self.image_noise_std:g}"
        )


@dataclass(frozen=True)
class EpisodeResult:
    """One episode's row: its :class:`Episode` fields, its start pose and its scalar metrics
    (as :func:`~ivr_pin.runs.tracking_metrics.tracking_metrics` names them; scored after the
    first :data:`~ivr_pin.runs.tracking_metrics.SETTLE_S` s).

    Attributes:
        q0: the start pose, rad (:func:`start_pose` of the seed).
        tracking_rms_m, tracking_max_m: the true end effector's distance to the true sphere, m.
        reach_floor_rms_m: the part of it no controller can remove (out of reach), m.
        tracking_excess_rms_m: the error above that floor, m.
        tracking_reachable_rms_m: the error where the sphere was within reach, m (NaN: never).
        green_box_min_m, green_box_mean_m: the true green joint's distance from the box, m.
        joint_limit_violations: frames with a true joint past its limits.
        solver_failures: steps whose QP failed.
        refused_steps: steps where the controller refused a non-finite estimate.
        saturated_steps: steps where the joints could not deliver the task velocity.
        clipped_commands: commands the World clipped to the joint limits.
        velocity_limit_exceeded_steps: physics steps with a joint over its velocity limit.
        frames: camera frames in the episode.
        step_median_us, step_p99_us: the controller's step, µs (a timing).
        vision_ms_median: perception per frame pair, ms (a timing).
        wall_s: the whole episode, World built and torn down included, s (a timing).
    """

    variant: str
    gains: str
    seed: int
    scenario: str | None
    duration_s: float
    image_noise_std: float
    robot: str
    cameras: str | None
    q0: tuple[float, ...]
    tracking_rms_m: float
    tracking_max_m: float
    reach_floor_rms_m: float
    tracking_excess_rms_m: float
    tracking_reachable_rms_m: float
    green_box_min_m: float
    green_box_mean_m: float
    joint_limit_violations: int
    solver_failures: int
    refused_steps: int
    saturated_steps: int
    clipped_commands: int
    velocity_limit_exceeded_steps: int
    frames: int
    step_median_us: float
    step_p99_us: float
    vision_ms_median: float
    wall_s: float

    @property
    def episode(self) -> Episode:
        """The episode this row is the result of."""
        return Episode(
            self.variant,
            self.gains,
            self.seed,
            self.scenario,
            self.duration_s,
            self.image_noise_std,
            self.robot,
        )

    def record(self) -> dict[str, object]:
        """The row as a flat mapping: ``q0`` as ``q0_1`` … ``q0_4``, everything else as is."""
        values = asdict(self)
        q0 = values.pop("q0")
        flat: dict[str, object] = {}
        for name, value in values.items():
            flat[name] = value
            if name == "robot":  # the last of the episode's fields
                flat.update({f"q0_{j + 1}": float(v) for j, v in enumerate(q0)})
        return flat


class EpisodeError(IvrPinError):
    """An episode failed while it ran; the message names the episode and the cause."""


def episodes(
    variants: Sequence[str] = VARIANTS,
    gains: Sequence[str] = ("default",),
    seeds: Sequence[int] = (0, 1, 2),
    scenarios: Sequence[str | None] = (None,),
    duration_s: float = 30.0,
    image_noise_std: float = 0.0,
    robot: str = "coloured",
    cameras: str | None = None,
) -> list[Episode]:
    """Every combination of the values, variants outermost and seeds innermost.

    Args:
        variants: names from :data:`VARIANTS`.
        gains: names from :data:`~ivr_pin.runs.track.GAINS`.
        seeds: integers ≥ 0.
        scenarios: scenario TOML paths, made absolute here (a worker's working directory is
            not this one's); ``None`` is the original orbits.
        duration_s: s, each episode.
        image_noise_std: grey levels, each episode.
        robot: the bundled robot (:data:`~ivr_pin.resources.ROBOTS`), each episode.
        cameras: a camera-model file for every episode's perception (made absolute), or
            ``None`` for the true cameras.

    Raises:
        InputError: an empty or repeated list, or a value :func:`validate_episodes` rejects.
    """
    for name, values in (
        ("variants", variants),
        ("gains", gains),
        ("seeds", seeds),
        ("scenarios", scenarios),
    ):
        if not values or len(set(values)) != len(values):
            raise InputError(f"{name} must be a non-empty list without repeats; got {values!r}")
    paths = [None if s is None else str(Path(s).absolute()) for s in scenarios]
    camera_file = None if cameras is None else str(Path(cameras).absolute())
    built = [
        Episode(variant, gain, seed, scenario, duration_s, image_noise_std, robot, camera_file)
        for variant, gain, scenario, seed in itertools.product(variants, gains, paths, seeds)
    ]
    _check_values(built)
    return built


def validate_episodes(episodes: Sequence[Episode]) -> None:
    """Check every episode before any runs: a bad one fails in milliseconds, not on a worker.

    Raises:
        InputError: no episodes; an unknown variant or gains preset; a negative or non-integer
            seed; a non-finite or non-positive duration; a negative or non-finite noise; an
            unknown robot.
        TrajectoryError: a scenario file that is missing or not a valid scenario.
        CameraFileError: a camera file that is missing, malformed or does not model the
            episode's scenario's cameras.
    """
    if not episodes:
        raise InputError("a sweep needs at least one episode; got none")
    _check_values(episodes)
    scenarios = {
        path: None if path is None else load_scenario(path)
        for path in {e.scenario for e in episodes}
    }
    for e in episodes:
        if e.cameras is not None:
            scenario = scenarios[e.scenario] or Scenario.original()
            sizes = {p.name: p.resolution for p in scenario.cameras}
            matching_cameras(load_camera_file(e.cameras), sizes, e.cameras)


def _check_values(episodes: Iterable[Episode]) -> None:
    """The checks of :func:`validate_episodes` that need no file."""
    for e in episodes:
        if e.variant not in VARIANTS:
            raise InputError(
                f"unknown variant {e.variant!r}; the variants are {', '.join(VARIANTS)}"
            )
        if e.gains not in GAINS:
            raise InputError(f"unknown gains {e.gains!r}; the presets are {', '.join(GAINS)}")
        if isinstance(e.seed, bool) or not isinstance(e.seed, int) or e.seed < 0:
            raise InputError(f"a seed must be an integer ≥ 0; got {e.seed!r}")
        if not math.isfinite(e.duration_s) or e.duration_s <= 0:
            raise InputError(f"duration_s must be finite and > 0 s; got {e.duration_s!r}")
        if not math.isfinite(e.image_noise_std) or e.image_noise_std < 0:
            raise InputError(f"image_noise_std must be finite and ≥ 0; got {e.image_noise_std!r}")
        if e.robot not in ROBOTS:
            raise InputError(f"unknown robot {e.robot!r}; the robots are {', '.join(ROBOTS)}")


def start_pose(seed: int, lower: FloatArray, upper: FloatArray) -> FloatArray:
    """The episode's start pose, rad: each joint uniform within :data:`START_FRACTION` of its
    range ``[lower, upper]`` (rad) around 0, from ``numpy.random.default_rng([seed, 1])``."""
    rng = np.random.default_rng([seed, 1])
    low = START_FRACTION * np.asarray(lower, dtype=np.float64)
    high = START_FRACTION * np.asarray(upper, dtype=np.float64)
    pose: FloatArray = rng.uniform(low, high)
    return pose


def run_episode(episode: Episode) -> EpisodeResult:
    """Run one episode in this process (its own World) and score it.

    Raises:
        InputError, TrajectoryError: as :func:`validate_episodes`.
    """
    from ivr_pin.model import ArmModel

    began = time.perf_counter()
    validate_episodes([episode])
    scenario = None if episode.scenario is None else load_scenario(episode.scenario)
    arm = ArmModel(robot_urdf_path(episode.robot))
    q0 = start_pose(episode.seed, arm.lower, arm.upper)
    log = run_tracking(
        episode.duration_s,
        GAINS[episode.gains](),
        scenario=scenario,
        q0=q0,
        variant=episode.variant,
        image_noise_std=episode.image_noise_std,
        seed=episode.seed,
        robot=episode.robot,
        cameras=None if episode.cameras is None else load_camera_file(episode.cameras),
    )
    metrics = tracking_metrics(log)
    wall_s = time.perf_counter() - began

    def number(key: str) -> float:
        value = metrics[key]
        assert isinstance(value, int | float), f"{key} is not a number: {value!r}"
        return float(value)

    def count(key: str) -> int:
        value = metrics[key]
        assert isinstance(value, int), f"{key} is not a count: {value!r}"
        return value

    return EpisodeResult(
        **asdict(episode),
        q0=tuple(float(v) for v in q0),
        tracking_rms_m=number("tracking_rms_m"),
        tracking_max_m=number("tracking_max_m"),
        reach_floor_rms_m=number("reach_floor_rms_m"),
        tracking_excess_rms_m=number("tracking_excess_rms_m"),
        tracking_reachable_rms_m=number("tracking_reachable_rms_m"),
        green_box_min_m=number("green_box_min_m"),
        green_box_mean_m=number("green_box_mean_m"),
        joint_limit_violations=count("joint_limit_violations"),
        solver_failures=count("solver_failures"),
        refused_steps=count("refused_steps"),
        saturated_steps=count("saturated_steps"),
        clipped_commands=count("clipped_commands"),
        velocity_limit_exceeded_steps=count("velocity_limit_exceeded_steps"),
        frames=count("frames"),
        step_median_us=number("step_median_us"),
        step_p99_us=number("step_p99_us"),
        vision_ms_median=number("vision_ms_median"),
        wall_s=wall_s,
    )


Progress = Callable[[int, int, EpisodeResult], None]
"""Called with (episodes done, episodes in all, the row just finished), in finishing order."""


def run_sweep(
    episodes: Sequence[Episode],
    scheduler: str | None = None,
    workers: int = 2,
    progress: Progress | None = None,
) -> list[EpisodeResult]:
    """Run every episode and return their rows in the episodes' order.

    Args:
        episodes: what to run (:func:`episodes` builds a grid).
        scheduler: ``None``: a local Dask cluster of ``workers`` processes, one thread each,
            started and shut down here; :data:`SERIAL`: this process, one episode after the
            other; otherwise the address of an existing Dask scheduler
            (``tcp://host:8786``), whose workers must have ivr-pin and the scenario files.
        workers: the local cluster's processes (≥ 1; at most one per episode is started).
        progress: called as each episode finishes.

    Raises:
        InputError, TrajectoryError: a bad episode (:func:`validate_episodes`), before any run;
            ``workers`` < 1; a scheduler address that cannot be reached.
        EpisodeError: an episode failed; the rest are cancelled.
    """
    validate_episodes(episodes)
    check_workers(workers)
    if scheduler == SERIAL:
        return _run_serial(episodes, progress)
    return _run_on_dask(episodes, scheduler, min(workers, len(episodes)), progress)


def _run_serial(episodes: Sequence[Episode], progress: Progress | None) -> list[EpisodeResult]:
    rows = []
    for index, episode in enumerate(episodes):
        try:
            row = run_episode(episode)
        except Exception as error:
            raise _failure(index, episodes, error) from error
        rows.append(row)
        if progress is not None:
            progress(index + 1, len(episodes), row)
    return rows


def _run_on_dask(
    episodes: Sequence[Episode], address: str | None, workers: int, progress: Progress | None
) -> list[EpisodeResult]:
    from distributed import Client

    if address is None:
        with local_client(workers) as client:
            return _gather(client, episodes, progress)
    try:
        remote = Client(address, timeout="10s")  # type: ignore[no-untyped-call]
    except (OSError, TimeoutError, ValueError) as error:
        raise InputError(f"cannot connect to the Dask scheduler at {address!r}: {error}") from None
    with remote:
        return _gather(remote, episodes, progress)


def _gather(
    client: "Client", episodes: Sequence[Episode], progress: Progress | None
) -> list[EpisodeResult]:
    """Submit every episode to ``client`` and collect the rows as they finish."""
    from distributed import as_completed

    # pure=False: every episode runs, even two equal ones (their timings are the point too)
    futures = client.map(run_episode, list(episodes), pure=False)
    order = {future.key: index for index, future in enumerate(futures)}
    rows: list[EpisodeResult | None] = [None] * len(episodes)
    try:
        for done, future in enumerate(as_completed(futures), start=1):  # type: ignore[no-untyped-call]
            index = order[future.key]
            if future.status != "finished":
                error = future.exception()
                assert isinstance(error, BaseException)
                raise _failure(index, episodes, error) from error
            row = future.result()
            assert isinstance(row, EpisodeResult)
            rows[index] = row
            if progress is not None:
                progress(done, len(episodes), row)
    finally:
        client.cancel([f for f in futures if not f.done()])  # type: ignore[no-untyped-call]
    assert all(row is not None for row in rows)
    return [row for row in rows if row is not None]


def _failure(index: int, episodes: Sequence[Episode], error: BaseException) -> EpisodeError:
    return EpisodeError(
        f"episode {index + 1} of {len(episodes)} ({episodes[index].describe()}) failed: "
        f"{type(error).__name__}: {error}"
    )
