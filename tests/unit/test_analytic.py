"""The report's DH table, K(q) and J(q) against each other, the URDF, and finite differences."""

import numpy as np
import numpy.typing as npt
import pytest

from conftest import random_configurations
from ivr_pin import ArmModel, InputError, analytic
from ivr_pin.analytic import REPORT_DH_TABLE, DHRow, dh_forward

SPHERES_ON_DH_FRAMES = {1: "blue", 2: "blue", 3: "green", 4: "red"}


def test_dh_chain_frames_are_the_urdf_spheres(arm: ArmModel, rng: np.random.Generator) -> None:
    for q in random_configurations(arm, rng, 200):
        frames = dh_forward(q)
        assert frames.shape == (5, 4, 4)
        np.testing.assert_allclose(frames[0], np.eye(4))
        for index, sphere in SPHERES_ON_DH_FRAMES.items():
            np.testing.assert_allclose(
                frames[index, :3, 3], arm.frame_position(q, sphere), atol=1e-12
            )
        for transform in frames:
            rotation = transform[:3, :3]
            np.testing.assert_allclose(rotation @ rotation.T, np.eye(3), atol=1e-12)
            np.testing.assert_allclose(transform[3], [0, 0, 0, 1])


def test_written_out_k_equals_the_dh_chain(arm: ArmModel, rng: np.random.Generator) -> None:
    qs = random_configurations(arm, rng, 1000)
    np.testing.assert_allclose(analytic.fk(qs), dh_forward(qs)[:, -1, :3, 3], atol=1e-12)


def test_written_out_jacobian_is_the_derivative_of_k(
    arm: ArmModel, rng: np.random.Generator
) -> None:
    h = 1e-6
    for q in random_configurations(arm, rng, 200):
        numeric = np.column_stack(
            [(analytic.fk(q + h * e) - analytic.fk(q - h * e)) / (2 * h) for e in np.eye(4)]
        )
        np.testing.assert_allclose(analytic.jacobian(q), numeric, atol=1e-8)


def test_batches_equal_one_by_one(arm: ArmModel, rng: np.random.Generator) -> None:
    qs = random_configurations(arm, rng, 50)
    k, j, frames = analytic.fk(qs), analytic.jacobian(qs), dh_forward(qs)
    assert k.shape == (50, 3) and j.shape == (50, 3, 4) and frames.shape == (50, 5, 4, 4)
    for i, q in enumerate(qs):
        np.testing.assert_array_equal(k[i], analytic.fk(q))
        np.testing.assert_array_equal(j[i], analytic.jacobian(q))
        np.testing.assert_allclose(frames[i], dh_forward(q), atol=1e-15)


def test_stretched_pose_points_straight_up() -> None:
    np.testing.assert_allclose(analytic.fk(np.zeros(4)), [0, 0, 9], atol=1e-15)
    np.testing.assert_allclose(analytic.fk([0, 0, 0, 0]), [0, 0, 9], atol=1e-15)


def test_a_generic_dh_chain() -> None:
    planar = (DHRow(0.0, 0.0, 1.0, 0.0), DHRow(0.0, 0.0, 2.0, 0.0))
    tip = dh_forward(np.array([np.pi / 2, -np.pi / 2]), planar)[-1, :3, 3]
    np.testing.assert_allclose(tip, [2, 1, 0], atol=1e-15)
    assert len(REPORT_DH_TABLE) == 4


@pytest.mark.parametrize(
    ("q", "message"),
    [
        (np.zeros(3), r"shape \(4,\) or \(N, 4\)"),
        (np.zeros((2, 5)), r"shape \(4,\) or \(N, 4\)"),
        (np.zeros((2, 2, 4)), r"shape \(4,\) or \(N, 4\)"),
        (np.array([0.0, np.nan, 0.0, 0.0]), "finite"),
        (np.array([[0.0, 0.0, 0.0, 0.0], [0.0, 0.0, np.inf, 0.0]]), "finite"),
        ("one two three four", "array of joint angles"),
    ],
)
def test_bad_input_is_refused(q: npt.ArrayLike, message: str) -> None:
    for function in (analytic.fk, analytic.jacobian, dh_forward):
        with pytest.raises(InputError, match=message):
            function(q)
