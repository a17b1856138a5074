"""sidestep: real-time path planning (DAVG) and cf-MPC tracking among moving opponents.

The file-level functions of SPEC §7 (``plan``, ``mpc``) take the SPEC §6
objects as parsed JSON and return exactly what ``sidestep plan --json`` and
``sidestep mpc --json`` print. The object API (``Planner``, ``reference``,
``Tracker``) keeps its buffers and warm starts between calls, for loops.
Bad input raises ``InputError`` (a ``ValueError``) whose ``field`` names the
field; no path raises ``NoPathError``.
"""

from ._sidestep import (
    InputError,
    NoPathError,
    Path,
    Planner,
    Reference,
    Solution,
    Tracker,
    monte_carlo,
    mpc,
    plan,
    reference,
    run_episode,
)

__all__ = [
    "InputError",
    "NoPathError",
    "Path",
    "Planner",
    "Reference",
    "Solution",
    "Tracker",
    "monte_carlo",
    "mpc",
    "plan",
    "reference",
    "run_episode",
]
