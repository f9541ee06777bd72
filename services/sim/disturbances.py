"""Environmental disturbances and controller imperfections (paper 5.1, 5.2.1), each its own seeded stream.

Every disturbance draws from its own generator, spawned from the session seed, so turning one on
never changes the draws of another, and a disturbance that is off draws nothing.
"""

import math

import numpy as np

from schemas.tasks import Disturbances

_STREAMS = ("drop", "place_noise", "pick_failure", "obstacle")


class DisturbanceStreams:
    def __init__(self, config: Disturbances, seed: int) -> None:
        self.config = config
        children = np.random.SeedSequence([seed, 0x5EED_D157]).spawn(len(_STREAMS))
        self._rng = {name: np.random.default_rng(child) for name, child in zip(_STREAMS, children)}

    def rng(self, name: str) -> np.random.Generator:
        """The stream of one disturbance (scenes with their own disturbances, e.g. obstacles)."""
        return self._rng[name]

    def drops_now(self, dt: float) -> bool:
        """A held object drops with rate p per second: per tick 1 - exp(-p·dt) (5.1)."""
        p = self.config.drop_p
        if p <= 0.0:
            return False
        return bool(self._rng["drop"].random() < 1.0 - math.exp(-p * dt))

    def place_offset(self) -> np.ndarray:
        """Place positions are offset by a radius uniform in [0, n] cm, in a uniform direction (5.1)."""
        n_cm = self.config.place_noise_cm
        if n_cm <= 0.0:
            return np.zeros(2)
        rng = self._rng["place_noise"]
        radius = rng.uniform(0.0, n_cm) / 100.0
        angle = rng.uniform(0.0, 2.0 * math.pi)
        return np.array([radius * math.cos(angle), radius * math.sin(angle)])

    def pick_fails(self) -> bool:
        """A pick fails with probability p1 (5.2.1)."""
        p = self.config.pick_failure_p
        if p <= 0.0:
            return False
        return bool(self._rng["pick_failure"].random() < p)
