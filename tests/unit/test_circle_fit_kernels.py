"""The compiled trimmed circle fit is its own Python source, and refuses what it cannot fit."""

import numpy as np

from ivr_pin.vision.circle_fit import fit_arc
from ivr_pin.vision.circle_fit_kernels import FIT_SIZE, MIN_ARC_POINTS, _fit_arc_py, fit_arc_kernel


def _arc(rng: np.random.Generator) -> tuple[np.ndarray, float]:
    """Edge points of a noisy arc, a third of them pulled inside it (a cut) half the time, on
    the half-pixel grid of the segmentation's crack points; and a radius near the true one."""
    radius, centre = rng.uniform(3.0, 40.0), rng.uniform(20.0, 80.0, 2)
    m = int(rng.integers(MIN_ARC_POINTS, 200))
    angles = rng.uniform(0.0, 2 * np.pi) + np.sort(rng.uniform(0.0, rng.uniform(0.3, 6.3), m))
    points = centre + radius * np.column_stack([np.cos(angles), np.sin(angles)])
    points += rng.normal(0.0, 0.3, (m, 2))
    if rng.random() < 0.5:
        cut = rng.random(m) < 0.3
        points[cut] = centre + (points[cut] - centre) * rng.uniform(0.3, 0.9, (cut.sum(), 1))
    return np.round(points * 2) / 2, radius * rng.uniform(0.9, 1.1)


def test_the_compiled_fit_is_its_source(rng: np.random.Generator) -> None:
    for _ in range(300):
        points, radius = _arc(rng)
        for expected in (np.nan, radius):
            compiled, source = np.empty(FIT_SIZE), np.empty(FIT_SIZE)
            found = fit_arc_kernel(points, expected, compiled)
            assert found == _fit_arc_py(points, expected, source)
            if found:
                np.testing.assert_allclose(compiled, source, rtol=1e-12, atol=1e-12)


def test_a_whole_circle_is_found_and_too_few_or_collinear_points_are_not() -> None:
    angles = np.linspace(0.0, 2 * np.pi, 60, endpoint=False)
    circle = fit_arc(np.column_stack([50 + 12 * np.cos(angles), 40 + 12 * np.sin(angles)]))
    assert circle is not None
    np.testing.assert_allclose(circle.centre, [50.0, 40.0], atol=1e-9)
    assert abs(circle.radius - 12.0) < 1e-9 and circle.cut_fraction == 0.0
    assert circle.arc == circle.longest_arc == 1.0 and circle.rms < 1e-9
    assert (
        fit_arc(np.zeros((MIN_ARC_POINTS - 1, 2)) + np.arange(MIN_ARC_POINTS - 1)[:, None]) is None
    )
    line = np.column_stack([np.arange(20.0), 2 * np.arange(20.0)])
    assert fit_arc(line) is None
    assert fit_arc(np.full((20, 2), 3.0)) is None  # every point in one spot
