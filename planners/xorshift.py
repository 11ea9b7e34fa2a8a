"""Explicit-state random numbers for the kernels: xorshift64 (Marsaglia 2003).

A kernel's draws come from a state it is handed, not from numba's generator,
so one seed gives one plan whatever threads run (the LNS's bands each draw
from their own state).

>>> import numpy as np
>>> state = np.array([1], np.uint64)
>>> int(draw(state)) == int(next_state(np.uint64(1))) == int(state[0])
True
"""

from __future__ import annotations

import numba
import numpy as np

from fleet.planners import kernel_cache

__all__ = ["draw", "next_state", "seeded", "uniform"]


@numba.njit(cache=True)
def next_state(s):
    """The state after ``s`` (a non-zero uint64)."""
    s ^= s << np.uint64(13)
    s ^= s >> np.uint64(7)
    s ^= s << np.uint64(17)
    return s


@numba.njit(cache=True)
def draw(state):
    """Advance ``state[0]`` (a one-element uint64 array) and return it."""
    x = next_state(state[0])
    state[0] = x
    return x


@numba.njit(cache=True)
def uniform(state):
    """A float in [0, 1) from ``draw`` (its top 53 bits)."""
    return float(draw(state) >> np.uint64(11)) * (1.0 / 9007199254740992.0)


@numba.njit(cache=True)
def seeded(seed):
    """A fresh state (a one-element uint64 array) for a non-negative int64 ``seed``."""
    state = np.empty(1, np.uint64)
    state[0] = np.uint64(seed) * np.uint64(0x9E3779B97F4A7C15) + np.uint64(0x2545F4914F6CDD1D)
    if state[0] == 0:
        state[0] = np.uint64(1)
    return state


kernel_cache.refresh(__name__, globals(), [])
