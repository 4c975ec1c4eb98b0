"""The plots' helpers: the shaded intervals are exactly the flagged runs."""

import numpy as np

from ivr_pin.runs.plots import _intervals


def test_intervals_are_the_runs_of_flags(rng: np.random.Generator) -> None:
    t = np.arange(200) / 30.0
    for _ in range(200):
        flags = rng.random(200) < rng.uniform(0.05, 0.95)
        flags &= rng.random(200) < 0.9  # ragged runs, of one sample too
        covered = np.zeros(200, dtype=bool)
        for start, stop in _intervals(t, flags):
            inside = (t >= start) & (t <= stop)
            assert flags[inside].all()  # no interval spans an unflagged sample
            covered |= inside
        np.testing.assert_array_equal(covered, flags)  # and every flagged sample is in one
    assert _intervals(t, np.zeros(200, dtype=bool)) == []
    assert _intervals(t, np.ones(200, dtype=bool)) == [(0.0, float(t[-1]))]
