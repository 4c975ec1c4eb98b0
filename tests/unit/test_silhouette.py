"""A sphere's image under a pinhole camera: the ellipse, and its centre from a cut outline."""

import math

import numpy as np

from ivr_pin.camera import CameraModel
from ivr_pin.vision.circle_fit import fit_arc
from ivr_pin.vision.silhouette import SphereSilhouette, sphere_image_centre, sphere_silhouette

CAMERA = CameraModel.from_vertical_fov(
    "camera", 800, 800, math.radians(80), [18, 0, 5.5], [[0, 1, 0], [0, 0, -1], [-1, 0, 0]]
)


def random_sphere(rng: np.random.Generator) -> tuple[np.ndarray, float]:
    """A sphere somewhere in the camera's view, (centre m, radius m)."""
    while True:
        centre = rng.uniform([-6, -10, -4], [6, 10, 12])
        radius = rng.uniform(0.2, 1.0)
        pixel = CAMERA.project(centre)
        if np.all(np.abs(pixel - 400) < 380):
            return centre, radius


def outline(centre: np.ndarray, radius: float, count: int) -> np.ndarray:
    """Image points (count, 2) px of the sphere's outline: the rays tangent to it."""
    local = CAMERA.R @ centre + CAMERA.t
    distance = float(np.linalg.norm(local))
    axis = local / distance
    alpha = math.asin(radius / distance)
    first = np.cross(axis, [0.0, 0.0, 1.0])
    first /= np.linalg.norm(first)
    second = np.cross(axis, first)
    phi = np.linspace(0, 2 * math.pi, count, endpoint=False)
    rays = math.cos(alpha) * axis + math.sin(alpha) * (
        np.outer(np.cos(phi), first) + np.outer(np.sin(phi), second)
    )
    image = rays @ CAMERA.K.T
    points: np.ndarray = image[:, :2] / image[:, 2:]
    return points


def on_ellipse(points: np.ndarray, silhouette: SphereSilhouette) -> np.ndarray:
    """(p − e) in the ellipse's axes, scaled by them: 1 on the ellipse."""
    offset = points - silhouette.centre
    n = silhouette.radial
    along, across = offset @ n, offset @ np.array([-n[1], n[0]])
    value: np.ndarray = np.hypot(
        along / silhouette.radial_semi_axis, across / silhouette.tangential_semi_axis
    )
    return value


def test_the_outline_is_the_predicted_ellipse(rng: np.random.Generator) -> None:
    stretch = []
    for _ in range(300):
        centre, radius = random_sphere(rng)
        silhouette = sphere_silhouette(CAMERA, centre, radius)
        assert silhouette is not None
        np.testing.assert_allclose(
            on_ellipse(outline(centre, radius, 64), silhouette), 1, atol=1e-9
        )
        np.testing.assert_allclose(silhouette.projected_centre, CAMERA.project(centre), atol=1e-9)
        assert silhouette.radial_semi_axis >= silhouette.tangential_semi_axis
        depth = (CAMERA.R @ centre + CAMERA.t)[2]
        stretch.append(silhouette.radial_semi_axis / (CAMERA.K[1, 1] * radius / depth))
    # off the axis the image is visibly larger than f R / z (up to ≈ 1.5 at this 80° field)
    assert max(stretch) > 1.1


def test_on_the_optical_axis_it_is_a_circle_about_the_projected_centre() -> None:
    silhouette = sphere_silhouette(CAMERA, CAMERA.position + np.array([-10.0, 0.0, 0.0]), 0.5)
    assert silhouette is not None
    np.testing.assert_allclose(silhouette.centre, CAMERA.K[:2, 2], atol=1e-9)
    assert math.isclose(silhouette.radial_semi_axis, silhouette.tangential_semi_axis, rel_tol=1e-9)


def test_no_silhouette_from_inside_or_behind() -> None:
    assert (
        sphere_silhouette(CAMERA, CAMERA.position + np.array([0.1, 0.0, 0.0]), 0.5) is None
    )  # inside
    assert (
        sphere_silhouette(CAMERA, CAMERA.position + np.array([10.0, 0.0, 0.0]), 0.5) is None
    )  # behind


def test_the_centre_comes_back_from_a_cut_outline(rng: np.random.Generator) -> None:
    # up to 60 % of the outline hidden (a chord), the expected silhouette from a position 1 cm
    # off (as the fitted arm's is): the stretched circle fit still lands on the projected centre
    # (exactly, from the exact silhouette), while a circle of radius f R / z misses it
    def fit(points: np.ndarray, radius: float) -> np.ndarray | None:
        circle = fit_arc(points, radius)
        return None if circle is None else np.asarray(circle.centre)

    ours, naive = [], []
    for _ in range(200):
        centre, radius = random_sphere(rng)
        truth = CAMERA.project(centre)
        points = outline(centre, radius, 400)
        direction = rng.normal(size=2)
        spread = float(np.max(np.linalg.norm(points - truth, axis=1)))  # the image radius, px
        keep = (points - truth) @ direction / np.linalg.norm(direction) > rng.uniform(
            -1, 0.2
        ) * spread
        # (the cut is a chord at a fraction of the radius from the centre: 0–60 % hidden)
        nearby = sphere_silhouette(CAMERA, centre + rng.normal(0, 0.01 / math.sqrt(3), 3), radius)
        assert nearby is not None
        exact = sphere_silhouette(CAMERA, centre, radius)
        assert exact is not None
        recovered = sphere_image_centre(points[keep], exact, fit)
        assert recovered is not None and np.linalg.norm(recovered - truth) < 1e-9
        estimate = sphere_image_centre(points[keep], nearby, fit)
        assert estimate is not None
        ours.append(float(np.linalg.norm(estimate - truth)))
        depth = (CAMERA.R @ centre + CAMERA.t)[2]
        circle = fit(points[keep], CAMERA.K[1, 1] * radius / depth)
        assert circle is not None
        naive.append(float(np.linalg.norm(circle - truth)))
    assert np.median(ours) < 0.01 and max(ours) < 0.1
    assert np.median(naive) > 0.2
