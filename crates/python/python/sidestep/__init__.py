"""sidestep: real-time path planning (DAVG) and cf-MPC tracking among moving opponents.

The file-level functions of SPEC §7 (``plan``, ``mpc``) take the SPEC §6
objects as parsed JSON and return exactly what ``sidestep plan --json`` and
``sidestep mpc --json`` print. The object API (``Planner``, ``reference``,
``Tracker``) keeps its buffers and warm starts between calls, for loops.
Bad input raises ``InputError`` (a ``ValueError``) whose ``field`` names the
field; no path raises ``NoPathError``. ``monte_carlo``, ``compare`` and
``run_episode`` run the simulator's seeded matches (``sidestep sim``) and
return records; ``sidestep.sweep`` runs them on a Ray cluster
(``pip install sidestep[ray]``). ``bench`` writes the benchmark report
of ``sidestep bench``.
"""

from ._sidestep import (
    InputError,
    NoPathError,
    Path,
    Planner,
    Reference,
    Solution,
    Tracker,
    mpc,
    plan,
    reference,
)
from ._runs import Records, compare, monte_carlo, run_episode
from ._bench import bench

__all__ = [
    "InputError",
    "NoPathError",
    "Path",
    "Planner",
    "Reference",
    "Solution",
    "Tracker",
    "Records",
    "bench",
    "compare",
    "monte_carlo",
    "mpc",
    "plan",
    "reference",
    "run_episode",
]
