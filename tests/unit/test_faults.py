"""Faults in the camera frames: each kind spoils what it says, when and where it says, and the
closed loop keeps running through them."""

import itertools
from collections.abc import Mapping
from pathlib import Path

import numpy as np
import pytest

from ivr_pin import InputError
from ivr_pin.faults import KINDS, OCCLUDER_GREY, Fault, FaultInjector, load_faults, standard_faults

DT = 1.0 / 30.0


def frames(k: int) -> dict[str, np.ndarray]:
    """Frame pair k: mid-grey images whose first pixel says which frame they are."""
    images = {name: np.full((40, 60, 3), 128, np.uint8) for name in ("camera1", "camera2")}
    for image in images.values():
        image[0, 0] = k
    return images


def run(injector: FaultInjector, count: int) -> list[Mapping[str, np.ndarray | None]]:
    return [injector(k * DT, frames(k)).images for k in range(count)]


def test_each_kind_spoils_only_its_camera_and_only_while_it_is_on() -> None:
    for kind in KINDS:
        injector = FaultInjector([Fault(kind, 10 * DT, 20 * DT, camera="camera1", frames=3)])
        delivered = run(injector, 30)
        for k, pair in enumerate(delivered):
            np.testing.assert_array_equal(pair["camera2"], frames(k)["camera2"])  # never touched
            if not 10 <= k < 20:
                np.testing.assert_array_equal(pair["camera1"], frames(k)["camera1"])
        assert injector.frames_by_kind == {other: 10 * (other == kind) for other in KINDS}
        spoilt = [pair["camera1"] for pair in delivered[10:20]]
        if kind == "drop":
            assert all(image is None for image in spoilt)
            continue
        assert all(image is not None and image.shape == (40, 60, 3) for image in spoilt)
        first = spoilt[0]
        assert first is not None and first.dtype == np.uint8
        if kind == "black":
            assert not first.any()
        elif kind == "delay":
            assert [int(image[0, 0, 0]) for image in spoilt if image is not None] == list(
                range(7, 17)
            )
        elif kind == "light":
            assert first[5, 5].tolist() == [255, 255, 255]  # 128 × 3, clipped
        elif kind == "noise":
            difference = first.astype(float) - 128.0
            assert abs(difference.mean()) < 1.5 and 17.0 < difference.std() < 23.0
        elif kind == "occluder":
            assert (first[12:24, 21:39] == OCCLUDER_GREY).all()  # (0.35, 0.3)-(0.65, 0.6)
            assert (first[30:, :] == 128).all()


def test_a_delivered_frame_carries_the_time_it_was_taken() -> None:
    injector = FaultInjector(
        [
            Fault("delay", 10 * DT, 20 * DT, camera="camera1", frames=3),
            Fault("drop", 25 * DT, 27 * DT),
        ]
    )
    for k in range(30):
        delivery = injector(k * DT, frames(k))
        if 10 <= k < 20:
            # the frame of three frames before, stamped when it was taken
            assert delivery.taken["camera1"] == pytest.approx((k - 3) * DT)
            image = delivery.images["camera1"]
            assert image is not None and int(image[0, 0, 0]) == k - 3
        elif 25 <= k < 27:
            assert delivery.taken == {}  # dropped views have no time
        else:
            assert delivery.taken == {"camera1": k * DT, "camera2": k * DT}
        if not 25 <= k < 27:
            assert delivery.taken["camera2"] == k * DT


def test_every_camera_when_none_is_named_and_the_noise_is_seeded() -> None:
    noise = Fault("noise", 0.0, 1.0)
    one, again, other = (FaultInjector([noise], seed=s) for s in (7, 7, 8))
    a, b, c = (injector(0.0, frames(0)).images for injector in (one, again, other))
    for name in ("camera1", "camera2"):
        np.testing.assert_array_equal(a[name], b[name])
        assert not np.array_equal(a[name], c[name])  # type: ignore[arg-type]
        assert not np.array_equal(a[name], frames(0)[name])  # type: ignore[arg-type]
    with pytest.raises(InputError, match="camera3"):
        FaultInjector([Fault("black", 0.0, 1.0, camera="camera3")])(0.0, frames(0))


def test_the_standard_faults_cover_every_kind_after_the_settle_one_at_a_time() -> None:
    faults = standard_faults()
    assert {f.kind for f in faults} == set(KINDS)
    spans = sorted((f.start, f.stop) for f in faults)
    assert spans[0][0] >= 5.0 and spans[-1][1] <= 30.0
    assert all(stop <= start for (_, stop), (start, _) in itertools.pairwise(spans))


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ('[[fault]]\nkind = "drop"\nstart = 1.0\nstop = 2.0\ncamera = "camera1"\n', None),
        ("[[fault]]\nkind = 'drop'\nstart = 1.0\nstop = ", "cannot read"),
        ("[sphere]\nx = 1\n", "expected one or more"),
        ('[[fault]]\nkind = "fog"\nstart = 1.0\nstop = 2.0\n', "unknown fault kind 'fog'"),
        ('[[fault]]\nkind = "drop"\nstart = 1.0\nstop = 2.0\nlength = 3\n', "unknown key"),
        ('[[fault]]\nkind = "drop"\nstart = 2.0\nstop = 1.0\n', "stop after it starts"),
        ('[[fault]]\nkind = "drop"\nstop = 1.0\n', "start"),
        ('[[fault]]\nkind = "delay"\nstart = 1.0\nstop = 2.0\nframes = 0\n', "whole number"),
        (
            '[[fault]]\nkind = "occluder"\nstart = 1.0\nstop = 2.0\n'
            "region = [0.5, 0.1, 0.4, 0.2]\n",
            "region",
        ),
    ],
    ids=["good", "not toml", "no faults", "kind", "key", "order", "missing", "delay", "region"],
)
def test_fault_files(tmp_path: Path, text: str, message: str | None) -> None:
    path = tmp_path / "faults.toml"
    path.write_text(text)
    if message is None:
        assert load_faults(path) == (Fault("drop", 1.0, 2.0, camera="camera1"),)
        return
    with pytest.raises(InputError, match=message) as error:
        load_faults(path)
    assert "faults.toml" in str(error.value)
    with pytest.raises(InputError, match="no fault file"):
        load_faults(tmp_path / "missing.toml")
