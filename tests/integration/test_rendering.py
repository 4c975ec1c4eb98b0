"""Rendered images: format, determinism, the ambient-light sweep and seeded noise."""

import numpy as np
import pytest

from ivr_pin.sim import World
from ivr_pin.trajectories import original_joint_motion

SMALL = (200, 160)


def run(world: World, ticks: int) -> list[dict[str, np.ndarray]]:
    motion = original_joint_motion(move_joint1=True)
    frames = []
    for tick in range(1, ticks + 1):
        world.step(motion(tick / 30), 1 / 30)
        frames.append(world.render())
    return frames


def test_images_are_rgb_uint8_of_the_requested_size() -> None:
    with World(resolution=SMALL) as world:
        images = world.render()
        assert list(images) == ["camera1", "camera2"]
        for image in images.values():
            assert image.shape == (160, 200, 3) and image.dtype == np.uint8
        # the floor fills the bottom rows, the backdrop the top: neither is black
        assert images["camera1"][-1].mean() > 100 and images["camera1"][0].mean() > 50
        assert set(world.render(["camera2"])) == {"camera2"}


def test_the_same_seed_and_commands_give_bit_identical_images_and_states() -> None:
    results = []
    for _ in range(2):
        with World(image_noise_std=4.0, seed=7, resolution=SMALL) as world:
            frames = run(world, 10)
            results.append((frames, world.truth(), world.data.qvel.copy()))
    (frames_a, truth_a, qvel_a), (frames_b, truth_b, qvel_b) = results
    for a, b in zip(frames_a, frames_b, strict=True):
        for name in a:
            assert np.array_equal(a[name], b[name])
    assert np.array_equal(truth_a.q, truth_b.q) and np.array_equal(qvel_a, qvel_b)
    assert np.array_equal(truth_a.sphere, truth_b.sphere)
    with World(image_noise_std=4.0, seed=8, resolution=SMALL) as world:
        other = run(world, 10)
    assert not np.array_equal(other[-1]["camera1"], frames_a[-1]["camera1"])


def test_noise_is_gaussian_with_the_requested_spread() -> None:
    with World(light_sweep=False, resolution=SMALL) as clean:
        reference = clean.render()["camera1"].astype(float)
    with World(light_sweep=False, image_noise_std=5.0, seed=1, resolution=SMALL) as noisy:
        image = noisy.render()["camera1"].astype(float)
    difference = (image - reference)[(reference > 20) & (reference < 235)]  # away from clipping
    assert abs(difference.mean()) < 0.1
    assert difference.std() == pytest.approx(5.0, rel=0.05)


def test_consecutive_views_do_not_share_their_noise() -> None:
    """The noise comes from a table at random offsets: two views of a still scene, one frame
    after the other, and the two cameras of one frame, have uncorrelated noise."""
    with World(light_sweep=False, resolution=SMALL) as clean:
        reference = {name: image.astype(float) for name, image in clean.render().items()}
    with World(light_sweep=False, image_noise_std=5.0, seed=3, resolution=SMALL) as noisy:
        first, second = noisy.render(), noisy.render()
    noise = {
        (frame, name): (images[name].astype(float) - reference[name]).ravel()
        for frame, images in (("first", first), ("second", second))
        for name in images
    }
    pairs = [
        (noise["first", "camera1"], noise["second", "camera1"]),
        (noise["first", "camera1"], noise["first", "camera2"]),
    ]
    for a, b in pairs:
        assert abs(float(np.corrcoef(a, b)[0, 1])) < 0.02


def test_the_ambient_sweep_brightens_and_darkens_the_scene() -> None:
    def brightness(light_sweep: bool, t: float) -> float:
        with World(light_sweep=light_sweep, resolution=SMALL) as world:
            world.reset(t=t)
            return float(world.render()["camera1"].mean())

    dark, bright, back = brightness(True, 0.0), brightness(True, 20.0), brightness(True, 40.0)
    assert bright > dark + 20 and back == pytest.approx(dark, abs=0.5)
    # without the sweep only the moving targets change the picture
    assert brightness(False, 0.0) == pytest.approx(brightness(False, 20.0), abs=0.5)
