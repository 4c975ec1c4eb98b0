"""The world benchmark measures what it says: anti-aliased renders, whole runs, clean JSON.

Correctness only, at small resolutions and one repeat; no assertion is on a time.
"""

import json
import sys
from pathlib import Path

import numpy as np
import numpy.typing as npt
import pytest

from ivr_pin.runs.benchmarks import world as world_benchmark
from ivr_pin.sim import World
from ivr_pin.trajectories import original_joint_motion

SMALL = (120, 120)


def grey_levels(image: npt.NDArray[np.uint8]) -> int:
    """How many distinct luma levels (ITU-R BT.601, rounded to 8 bits) ``image`` has."""
    luma = np.rint(image @ np.array([0.299, 0.587, 0.114]))
    return len(np.unique(luma))


def offscreen_samples(world: World) -> int:
    """The multisampling of the offscreen buffer the world's renderer really made."""
    # made by the first render; private, but this is what is tested
    (renderer,) = world._renderers.values()
    return int(renderer._mjr_context.offSamples)


def test_the_anti_aliased_world_renders_multisampled_with_smoother_edges() -> None:
    with (
        world_benchmark.make_world(SMALL) as default,
        world_benchmark.make_world(SMALL, world_benchmark.AA_SAMPLES) as smoothed,
    ):
        for world in (default, smoothed):
            world_benchmark.rendered_state(world)
        plain, aa = default.render(), smoothed.render()
        assert offscreen_samples(default) == 0
        assert offscreen_samples(smoothed) == world_benchmark.AA_SAMPLES == 4
    assert plain.keys() == aa.keys() == {"camera1", "camera2"}
    for name in plain:
        assert plain[name].shape == aa[name].shape == (SMALL[1], SMALL[0], 3)
        changed = (plain[name] != aa[name]).any(axis=2)
        # the same scene: only edge pixels blend, so few change, and they add in-between levels
        assert 0 < changed.mean() < 0.1, name
        assert grey_levels(aa[name]) > 1.2 * grey_levels(plain[name]), name


@pytest.mark.parametrize("seconds", [0.2, 0.51])
@pytest.mark.parametrize("render", [False, True])
def test_the_closed_loop_runs_exactly_the_requested_simulated_time(
    seconds: float, render: bool
) -> None:
    motion = original_joint_motion()
    with world_benchmark.make_world((32, 32)) as world:
        run = world_benchmark.closed_loop(world, motion, seconds, render)
        assert abs(world.t - seconds) <= world.timestep
        assert abs(run.simulated_s - seconds) <= world.timestep
        # 0.51 s is not a whole number of 30 Hz ticks: the last one is cut short, not dropped
        ticks = int(np.ceil(seconds * world_benchmark.CAMERA_RATE - 1e-9))
        assert run.frames == (2 * ticks if render else 0)
        assert run.wall_s > 0 and run.real_time_factor == run.simulated_s / run.wall_s
        # the arm is following the motion (moving), which never leaves the joint limits
        assert np.abs(world.joint_velocity).max() > 0
        assert world.clipped_commands == 0


def test_a_second_run_starts_afresh() -> None:
    motion = original_joint_motion()
    with world_benchmark.make_world((32, 32)) as world:
        first = world_benchmark.closed_loop(world, motion, 0.2, render=False)
        q_first = world.truth().q
        second = world_benchmark.closed_loop(world, motion, 0.2, render=False)
        assert second.simulated_s == pytest.approx(first.simulated_s, abs=1e-12)
        np.testing.assert_allclose(world.truth().q, q_first, atol=1e-12)


def test_main_prints_every_case_and_writes_json_that_round_trips(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "world.json"
    argv = ["world.py", "--repeats", "1", "--seconds", "0.1", "--resolution", "48", "32"]
    monkeypatch.setattr(sys, "argv", [*argv, "--json", str(path)])
    world_benchmark.main()
    printed = capsys.readouterr().out

    rows = json.loads(path.read_text(encoding="utf-8"))
    assert all(set(row) == {"case", "method", "median", "unit"} for row in rows)
    timings = [world_benchmark.Timing(**row) for row in rows]
    assert world_benchmark.report(timings) == printed.rstrip("\n")
    methods = [(t.case, t.method, t.unit) for t in timings]
    assert methods == [
        ("render 48×32", "camera camera1", "ms"),
        ("render 48×32", "camera camera2", "ms"),
        ("render 48×32", world_benchmark.PAIR, "ms"),
        ("render 48×32", world_benchmark.PAIR_AA, "ms"),
        ("render 48×32", world_benchmark.PAIR_NOISE, "ms"),
        ("physics step (2 ms)", world_benchmark.MJ_STEP, "µs"),
        ("physics step (2 ms)", world_benchmark.WORLD_STEP, "µs"),
        ("physics step (2 ms)", world_benchmark.WORLD_FRAME_STEP, "µs"),
        ("closed loop, 0.1 s", world_benchmark.LOOP, "RTF"),
        ("closed loop, 0.1 s", world_benchmark.PHYSICS_ONLY, "RTF"),
        ("closed loop, 0.1 s", world_benchmark.TRACK_LOOP, "RTF"),
    ]
    assert all(isinstance(t.median, float) and t.median > 0 for t in timings)
    for t in timings:
        assert t.method in printed
    assert "4× anti-aliasing:" in printed and "World.step:" in printed
    assert "Goal: both 800×800 views in ≤ 25 ms per pair" in printed
    assert "Goal: ivr-pin track's loop at ≥ 2.5× real time" in printed
    assert "(measured at 48×32)" in printed
    assert printed.rstrip().endswith(("meets it", "MISSES it"))
