"""Environmental disturbances and controller imperfections (paper 5.1, 5.2.1), drawn so that
different policies on the same seed meet the same disturbances wherever their histories agree.

Every draw comes from a generator of its own, keyed by the session seed, the disturbance, the
object and which occurrence of that object it is (its k-th grasp, k-th place, k-th pick):

- a drop is drawn once per grasp, as the hold time τ ~ Exp(p) after which the block falls (5.1:
  "a probability p to drop every second when sucked"): it falls on the first control tick whose
  hold time reaches τ. The number of ticks until the drop is geometric with the per-tick
  probability 1 - exp(-p·dt), the same law as a Bernoulli draw every tick, but the draw no longer
  depends on how many ticks other objects were held before, or on when a policy aborted;
- a place offset is drawn once per place of an object, a pick failure once per pick of it.

So DoReMi and Inner Monologue on the same seed drop the red block after the same hold time of
their first grasp of it, and again after the same hold time of their second grasp, although
DoReMi re-picks earlier (docs/design.md "Paired evaluation"). Turning one disturbance on never
changes the draws of another, and a disturbance that is off draws nothing.
"""

import math
import zlib
from collections import defaultdict

import numpy as np

from schemas.tasks import Disturbances

_STREAMS = ("drop", "place_noise", "pick_failure", "obstacle")
_SALT = 0x5EED_D157


def _object_key(obj: str | None) -> int:
    """A stable number for an object name (Python's str hash is salted per process)."""
    return zlib.crc32((obj or "").encode())


class DisturbanceStreams:
    def __init__(self, config: Disturbances, seed: int) -> None:
        self.config = config
        self.seed = seed
        children = np.random.SeedSequence([seed, _SALT]).spawn(len(_STREAMS))
        self._rng = {name: np.random.default_rng(child) for name, child in zip(_STREAMS, children)}
        self._occurrences: dict[tuple[str, str], int] = defaultdict(int)
        self._held: str | None = None  # the object of the current grasp
        self._held_for_s = 0.0
        self._drop_after_s = math.inf

    def rng(self, name: str) -> np.random.Generator:
        """The stream of one disturbance (scenes with their own disturbances, e.g. obstacles)."""
        return self._rng[name]

    def occurrence_rng(self, name: str, obj: str | None) -> np.random.Generator:
        """The generator of the next occurrence of disturbance ``name`` for ``obj``."""
        k = self._occurrences[(name, obj or "")]
        self._occurrences[(name, obj or "")] = k + 1
        index = _STREAMS.index(name)
        return np.random.default_rng(np.random.SeedSequence([self.seed, _SALT, index, _object_key(obj), k]))

    def occurrences(self, name: str, obj: str | None) -> int:
        """How many occurrences of ``name`` for ``obj`` have been drawn so far."""
        return self._occurrences[(name, obj or "")]

    def drops_now(self, dt: float, held: str | None) -> bool:
        """Whether ``held`` drops this control tick (rate p per second while held, 5.1).

        Call it every control tick with what is held (None when nothing is): a hold that begins,
        or a different object held, is a new grasp and draws its own hold time."""
        if held is None:
            self._held, self._held_for_s = None, 0.0
            return False
        p = self.config.drop_p
        if p <= 0.0:
            return False
        if held != self._held:
            self._held, self._held_for_s = held, 0.0
            u = self.occurrence_rng("drop", held).random()
            self._drop_after_s = -math.log1p(-u) / p
        self._held_for_s += dt
        if self._held_for_s >= self._drop_after_s - 1e-12:
            self._held, self._held_for_s = None, 0.0
            return True
        return False

    def place_offset(self, obj: str | None = None) -> np.ndarray:
        """Place positions are offset by a radius uniform in [0, n] cm, in a uniform direction (5.1)."""
        n_cm = self.config.place_noise_cm
        if n_cm <= 0.0:
            return np.zeros(2)
        rng = self.occurrence_rng("place_noise", obj)
        radius = rng.uniform(0.0, n_cm) / 100.0
        angle = rng.uniform(0.0, 2.0 * math.pi)
        return np.array([radius * math.cos(angle), radius * math.sin(angle)])

    def pick_fails(self, obj: str | None = None) -> bool:
        """A pick fails with probability p1 (5.2.1)."""
        p = self.config.pick_failure_p
        if p <= 0.0:
            return False
        return bool(self.occurrence_rng("pick_failure", obj).random() < p)
