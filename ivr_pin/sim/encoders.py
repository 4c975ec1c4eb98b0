"""The arm's own joint sensors: encoders read at the physics rate, with noise and resolution."""

import math
from dataclasses import dataclass

import numpy as np

from ivr_pin.errors import InputError
from ivr_pin.joint_vectors import FloatArray
from ivr_pin.sim.world import World


@dataclass(frozen=True, eq=False)
class JointReading:
    """One reading of the joint encoders.

    Attributes:
        t: when it was taken, s.
        q: ``(n,)`` rad, the joint angles as the encoders count them.
        v: ``(n,)`` rad/s, the joint velocities.
    """

    t: float
    q: FloatArray
    v: FloatArray


class JointEncoders:
    r"""Joint encoders on a :class:`~ivr_pin.sim.World`'s arm.

    An angle reads :math:`\operatorname{round}((q + n_q)/r)\,r`: the true angle with Gaussian
    noise :math:`n_q \sim N(0, \sigma_q^2)`, counted in steps of the resolution :math:`r`
    (:math:`r = 0`: no quantisation). A velocity reads the true one with noise
    :math:`N(0, \sigma_v^2)`, as a drive's velocity estimate would (the encoder's counts
    differenced and filtered; not modelled further). Seeded: the same seed gives the same
    readings of the same motion.

    Args:
        world: the World whose arm they measure.
        angle_noise_std: :math:`\sigma_q`, rad.
        velocity_noise_std: :math:`\sigma_v`, rad/s.
        resolution: :math:`r`, rad per count (e.g. :math:`2\pi/2^{17}` for a 17-bit encoder).
        seed: the noise's seed.

    Raises:
        InputError: a noise or resolution that is not a finite number ≥ 0.
    """

    def __init__(
        self,
        world: World,
        angle_noise_std: float = 0.0,
        velocity_noise_std: float = 0.0,
        resolution: float = 0.0,
        seed: int = 0,
    ) -> None:
        for name, value in (
            ("angle_noise_std", angle_noise_std),
            ("velocity_noise_std", velocity_noise_std),
            ("resolution", resolution),
        ):
            if isinstance(value, bool) or not (
                isinstance(value, int | float) and math.isfinite(value) and value >= 0
            ):
                raise InputError(f"{name} must be a finite number >= 0; got {value!r}")
        self.world = world
        self.angle_noise_std = float(angle_noise_std)
        self.velocity_noise_std = float(velocity_noise_std)
        self.resolution = float(resolution)
        self._rng = np.random.default_rng(seed)

    def read(self) -> JointReading:
        """The encoders' reading now (at the World's :attr:`~ivr_pin.sim.World.t`)."""
        world = self.world
        q = world.joint_position
        v = world.joint_velocity
        n = q.shape[0]
        if self.angle_noise_std > 0:
            q += self._rng.normal(0.0, self.angle_noise_std, n)
        if self.resolution > 0:
            q = np.round(q / self.resolution) * self.resolution
        if self.velocity_noise_std > 0:
            v += self._rng.normal(0.0, self.velocity_noise_std, n)
        return JointReading(world.t, q, v)
