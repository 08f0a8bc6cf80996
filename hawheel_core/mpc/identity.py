"""Who is who between steps: a persistent id for each person the controller sees.

With ``mpc.person_memory: id`` the controller's memory of a person (committed passing
side, relative-motion frame, threat stint, QP slot and warm start:
``mpc.passing.PassingState``, ``mpc.slots``) is keyed by this id, not by the row of the
detector's arrays: those hold whoever is seen, so a row changes owner whenever someone
listed before it comes or goes. With ``Obstacles.ped_ids`` (a tracker's ids, the world's
person index) those are the ids; without, each person is matched to the last step's
people moved on at their velocity (``predict.associate``: mutual nearest neighbours
within ``ASSOC_SPEED tau + ASSOC_SLACK_M``), the unmatched get new ids, in row order.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from hawheel_core.mpc.predict import ASSOC_SLACK_M, ASSOC_SPEED, associate


@dataclass
class Identities:
    """The last step's people and their ids (the controller workspace keeps one)."""

    pos: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    """Their positions (m, 2) [m] (NaN: not seen)."""
    vel: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    """Their velocities (m, 2) [m/s] (NaN read as standing)."""
    ids: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    """Their ids (m,)."""
    next_id: int = 0
    """The id a new person gets (associated ids only)."""


def given_ids(ids: np.ndarray, m: int) -> np.ndarray:
    """``Obstacles.ped_ids`` as int64 (m,); ValueError when their shape or values are not
    one distinct integer per person."""
    a = np.asarray(ids)
    if a.shape != (m,):
        raise ValueError(f"Obstacles.ped_ids has shape {a.shape}; expected ({m},), one per "
                         "person of ped_pos")
    if m and not np.issubdtype(a.dtype, np.integer):
        raise ValueError(f"Obstacles.ped_ids must be integers, got dtype {a.dtype}")
    a = a.astype(np.int64)
    if len(np.unique(a)) != m:
        raise ValueError("Obstacles.ped_ids repeats an id: each person needs their own")
    return a


def person_ids(state: Identities, ped_pos: np.ndarray, ped_vel: np.ndarray,
               given: np.ndarray | None, tau: float) -> np.ndarray:
    """This step's id of each person (m,) (module docstring); ``state`` is updated."""
    pos = np.asarray(ped_pos, float).reshape(-1, 2)
    vel = np.asarray(ped_vel, float).reshape(-1, 2)
    m = len(pos)
    if given is not None:
        ids = given_ids(given, m)
        if m:  # associated ids, should they follow, stay clear of these
            state.next_id = max(state.next_id, int(ids.max()) + 1)
    else:
        moved = state.pos + tau * np.nan_to_num(state.vel)
        j = associate(pos, moved, ASSOC_SPEED * tau + ASSOC_SLACK_M)
        ids = np.empty(m, dtype=np.int64)
        ids[j >= 0] = state.ids[j[j >= 0]]
        new = np.flatnonzero(j < 0)
        ids[new] = state.next_id + np.arange(len(new))
        state.next_id += len(new)
    state.pos, state.vel, state.ids = pos.copy(), vel.copy(), ids
    return ids
