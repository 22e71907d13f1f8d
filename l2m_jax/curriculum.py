"""The training curriculum: reward stages and task difficulty, as data in the environment state.

A *level* is one row of the table in the config (``curriculum.levels``): the reward stage
(1: distance + success + timeout; 2: + wrong contact; 3: + activation + jerk, the paper's
three stages), the contact tolerance added to the button radius, the pitch of the grid that
target centres are drawn from, and the range of button diameters. The ladder follows the
reference training routine (arXiv 2508.16581): tolerance 25 mm -> 0, target grid 40 mm ->
1.25 mm, buttons shrinking, moving up when success over a window reaches 0.92.

The current level is an int32 in ``state.info['level']``: moving on changes data, not code, so
nothing retraces or recompiles. :func:`advance` is the switch rule, a pure function.
"""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp
import numpy as np

from l2m_jax.config import DEFAULT_LEVELS  # noqa: F401,E402  (the default ladder)


class Difficulty(NamedTuple):
    stage: jnp.ndarray
    tolerance_mm: jnp.ndarray
    grid_mm: jnp.ndarray
    width_min_mm: jnp.ndarray
    width_max_mm: jnp.ndarray


def level_table(levels) -> np.ndarray:
    table = np.asarray(levels, dtype=np.float32)
    if table.ndim != 2 or table.shape[1] != 5:
        raise ValueError("curriculum levels must be rows of (stage, tolerance_mm, grid_mm, "
                         f"width_min_mm, width_max_mm); got shape {table.shape}")
    if not np.all(np.isin(table[:, 0], (1, 2, 3))):
        raise ValueError("curriculum stages must be 1, 2 or 3")
    return table


def difficulty(table, level) -> Difficulty:
    """The difficulty of ``level`` (clipped into the table), gathered from the table."""
    row = jnp.asarray(table)[jnp.clip(level, 0, table.shape[0] - 1)]
    return Difficulty(stage=row[0].astype(jnp.int32), tolerance_mm=row[1], grid_mm=row[2],
                      width_min_mm=row[3], width_max_mm=row[4])


def advance(level, successes, episodes, n_levels, threshold=0.92, min_episodes=256):
    """The switch rule: move up one level when the success rate over the window
    (``successes / episodes``) reaches ``threshold`` on at least ``min_episodes`` episodes.
    Returns ``(new_level, moved)``; never moves past the last level."""
    rate = successes / jnp.maximum(episodes, 1)
    moved = (episodes >= min_episodes) & (rate >= threshold) & (level < n_levels - 1)
    return jnp.where(moved, level + 1, level), moved
