"""Property and fuzz tests (hypothesis) of vision: random noise, constant images, tiny images,
random coloured rectangles and circles drawn with OpenCV, wrong dtypes and shapes. Blob finding,
sphere observation, target classification and the whole perception step never crash: an
InputError for a bad array, or results whose numbers are finite (an Estimate's q always)."""

from typing import Any

import cv2
import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from ivr_pin import ArmModel, InputError
from ivr_pin.camera import CameraModel
from ivr_pin.sim import World
from ivr_pin.vision.perception import Perception
from ivr_pin.vision.segmentation import BLOB_COLOURS, find_blobs
from ivr_pin.vision.sphere_observation import observe_spheres
from ivr_pin.vision.targets import classify_targets

SIZE = 96
"""px: the images perception is given (the cameras' size)."""
ARM = ArmModel()
COLOURS = {  # RGB, as the world renders them, and a few others
    "yellow": (230, 230, 0),
    "blue": (0, 0, 230),
    "green": (0, 200, 0),
    "red": (230, 0, 0),
    "orange": (255, 140, 0),
    "white": (255, 255, 255),
    "grey": (120, 120, 120),
}


@pytest.fixture(scope="module")
def cameras() -> dict[str, CameraModel]:
    return World(resolution=(SIZE, SIZE), light_sweep=False).camera_models()


Image = np.ndarray[Any, np.dtype[np.uint8]]


def drawn(
    size: tuple[int, int],
    background: int,
    shapes: list[tuple[str, str, int, int, int, int]],
) -> Image:
    """An image of ``size`` (h, w) with coloured rectangles and circles drawn on it."""
    image = np.full((*size, 3), background, dtype=np.uint8)
    for shape, colour, x, y, a, b in shapes:
        rgb = COLOURS[colour]
        if shape == "rectangle":
            cv2.rectangle(image, (x, y), (x + a, y + b), rgb, thickness=-1)
        else:
            cv2.circle(image, (x, y), max(a, 1), rgb, thickness=-1, lineType=cv2.LINE_AA)
    return image


def images(size: st.SearchStrategy[tuple[int, int]]) -> st.SearchStrategy[Image]:
    shapes = st.lists(
        st.tuples(
            st.sampled_from(["rectangle", "circle"]),
            st.sampled_from(list(COLOURS)),
            st.integers(-10, SIZE + 10),
            st.integers(-10, SIZE + 10),
            st.integers(0, 40),
            st.integers(0, 40),
        ),
        max_size=8,
    )
    noise = size.flatmap(lambda s: hnp.arrays(np.uint8, (*s, 3)))
    constant = st.tuples(size, st.integers(0, 255)).map(
        lambda a: np.full((*a[0], 3), a[1], dtype=np.uint8)
    )
    pictures = st.tuples(size, st.integers(0, 255), shapes).map(lambda a: drawn(*a))
    return st.one_of(noise, constant, pictures, pictures.map(lambda i: i[::-1, ::-1]))


bad_images: st.SearchStrategy[Any] = st.one_of(
    hnp.arrays(st.sampled_from([np.float64, np.int16, np.bool_]), (8, 8, 3)),
    hnp.arrays(np.uint8, st.sampled_from([(8, 8), (8, 8, 4), (0, 8, 3), (8, 0, 3), (8, 8, 3, 1)])),
    st.lists(st.integers(0, 255), max_size=6),
    st.none(),
    st.text(max_size=4),
)


def assert_finite_blobs(blobs: dict[str, list[Any]]) -> None:
    assert set(blobs) == set(BLOB_COLOURS)
    for same in blobs.values():
        for blob in same:
            assert np.isfinite(blob.centroid).all() and blob.area > 0


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    image=images(st.tuples(st.integers(1, SIZE), st.integers(1, SIZE))),
    radii=st.one_of(
        st.none(),
        st.fixed_dictionaries({"blue": st.floats(0.5, 30.0), "red": st.just(float("nan"))}),
    ),
)
@example(image=np.zeros((1, 1, 3), dtype=np.uint8), radii=None)
@example(image=np.full((SIZE, SIZE, 3), 255, dtype=np.uint8), radii=None)
def test_blobs_spheres_and_targets_of_any_image_are_finite(
    image: Image, radii: dict[str, float] | None
) -> None:
    blobs = find_blobs(image)
    assert_finite_blobs(blobs)
    spheres = observe_spheres(blobs, radii)
    for observation in spheres.values():
        if observation.visible and observation.centroid is not None:
            assert np.isfinite(observation.centroid).all()
    view = classify_targets(blobs["orange"], {"sphere": np.array([10.0, 10.0])}, None)
    for centre in (view.sphere_centre, view.box_centre):
        if centre is not None:
            assert np.isfinite(centre).all()


@settings(max_examples=60, deadline=None)
@given(image=bad_images)
def test_a_bad_image_array_is_an_input_error(image: Any) -> None:
    with pytest.raises(InputError, match="image"):
        find_blobs(image)


@settings(
    max_examples=40,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
)
@given(
    frames=st.lists(
        st.tuples(
            images(st.just((SIZE, SIZE))),
            st.one_of(images(st.just((SIZE, SIZE))), st.none()),
            st.floats(0.0, 0.1),
        ),
        min_size=1,
        max_size=3,
    )
)
@example(  # orange blobs whose rays meet behind camera2: triangulation raised InputError
    frames=[
        (np.zeros((SIZE, SIZE, 3), np.uint8), None, 0.0),
        (
            drawn((SIZE, SIZE), 0, [("circle", "orange", 0, 5, 4, 0)]),
            drawn((SIZE, SIZE), 0, [("circle", "orange", 94, 94, 4, 0)]),
            0.0,
        ),
    ]
)
def test_perception_of_any_frames_gives_a_finite_q(
    cameras: dict[str, CameraModel], frames: list[tuple[Image, Image | None, float]]
) -> None:
    perception = Perception(cameras, ARM)
    first, second = list(cameras)[:2]
    t = 0.0
    for one, two, step in frames:
        t += step + 1.0 / 30.0
        estimate = perception.perceive({first: one, second: two}, t)
        assert estimate.q.shape == (4,) and np.isfinite(estimate.q).all(), estimate.q
        assert np.isfinite(estimate.reprojection_rms_px) or np.isnan(estimate.reprojection_rms_px)


@settings(
    max_examples=40,
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture],
)
@given(image=bad_images.filter(lambda image: image is not None))  # None: a dropped frame
def test_perception_refuses_a_bad_image_with_an_input_error(
    cameras: dict[str, CameraModel], image: Any
) -> None:
    perception = Perception(cameras, ARM)
    first, second = list(cameras)[:2]
    good = np.zeros((SIZE, SIZE, 3), dtype=np.uint8)
    with pytest.raises(InputError, match="image"):
        perception.perceive({first: good, second: image}, 0.0)
    with pytest.raises(InputError, match="camera"):
        perception.perceive({first: good}, 0.0)


@pytest.mark.parametrize("shape", [(SIZE, SIZE - 1, 3), (40, 40, 3), (2 * SIZE, SIZE, 3)])
def test_perception_refuses_an_image_of_another_size_than_the_camera(
    cameras: dict[str, CameraModel], shape: tuple[int, int, int]
) -> None:
    # the pixels would be read with the wrong intrinsics: a silently wrong estimate before
    perception = Perception(cameras, ARM)
    first, second = list(cameras)[:2]
    good = np.zeros((SIZE, SIZE, 3), dtype=np.uint8)
    with pytest.raises(InputError, match=second):
        perception.perceive({first: good, second: np.zeros(shape, dtype=np.uint8)}, 0.0)
