"""Orientations for inserting clumps."""
from __future__ import annotations

import numpy as np

from .. import validation


def random_orientations(count: int, seed: int) -> np.ndarray:
    """``count`` unit quaternions (w, x, y, z) uniformly distributed over the rotations
    (Haar measure): four independent standard normal numbers divided by their norm are
    uniform on the unit 3-sphere, whose antipodal pairs are the rotations (Shoemake,
    "Uniform random rotations", Graphics Gems III, 1992). Reproducible from ``seed``
    (NumPy's default generator, PCG64)."""
    count = validation.integer_at_least("count", count, 0)
    seed = validation.integer_at_least("seed", seed, 0)
    rng = np.random.default_rng(seed)
    quaternions = rng.standard_normal((count, 4))
    norms = np.linalg.norm(quaternions, axis=1)
    while np.any(norms < 1e-12):   # (practically never: a draw at the origin is drawn again)
        again = norms < 1e-12
        quaternions[again] = rng.standard_normal((int(again.sum()), 4))
        norms = np.linalg.norm(quaternions, axis=1)
    return quaternions / norms[:, None]
