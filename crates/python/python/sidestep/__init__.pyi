"""Type stubs of the sidestep package (the extension module sidestep._sidestep)."""

from typing import Any, Literal, Optional, Sequence, Union

import numpy as np
import numpy.typing as npt

PlannerName = Literal["vg", "avg", "davg"]
BackendName = Literal[
    "dense", "clarabel", "osqp", "riccati", "riccati-al", "sqp", "sqp-rti", "sqp-dense",
    "sqp-rti-dense", "sqp-riccati", "sqp-rti-riccati", "sqp-riccati-al", "sqp-rti-riccati-al",
    "panoc", "ipopt"
]
ObstacleRows = Union[Sequence[Sequence[float]], npt.ArrayLike]
"""Rows (x, y, radius) or (x, y, radius, vx, vy); radius not inflated (m, m/s)."""

class InputError(ValueError):
    """Bad input. ``field`` names the field as the CLI does (None for malformed JSON)."""

    field: Optional[str]

class NoPathError(RuntimeError):
    """No collision-free path joins start and goal (the CLI's exit 3)."""

def plan(scenario: dict[str, Any], planner: Optional[PlannerName] = None) -> dict[str, Any]:
    """Plans a SPEC §6 scenario; returns the object of ``sidestep plan --json``."""

def mpc(problem: dict[str, Any], solver: Optional[BackendName] = None) -> dict[str, Any]:
    """Solves a SPEC §6 MPC problem; returns the object of ``sidestep mpc --json``.

    A solver failure is not raised: the object carries its ``status``.
    """

class Path:
    """A planned path."""

    @property
    def points(self) -> npt.NDArray[np.float64]:
        """m × 2 points from start to goal."""
    @property
    def arcs(self) -> list[dict[str, Any]]:
        """Stretches along circles (exact discs, SPEC §2.6): dicts with
        ``from``, ``center``, ``radius``, ``ccw``; ``points[from]`` →
        ``points[from + 1]`` follows that circle. Empty for a polyline."""
    def point_at(self, s: float) -> tuple[float, float]:
        """The point ``s`` metres along the path (arcs followed; clamped)."""
    def heading_at(self, s: float) -> Optional[float]:
        """The direction of travel ``s`` metres along (None: a single point)."""
    def sample(self, step: float) -> npt.NDArray[np.float64]:
        """Points every ``step`` metres along the path, start and goal included."""
    @property
    def length(self) -> float:
        """Length (m), arcs measured along their circles."""
    @property
    def turn(self) -> float: ...
    @property
    def cost(self) -> float: ...
    @property
    def nodes(self) -> int: ...
    @property
    def edges(self) -> int: ...
    def __len__(self) -> int: ...

class Planner:
    """VG, AVG or DAVG (SPEC §2), keeping its buffers between calls."""

    def __init__(
        self,
        kind: PlannerName = "davg",
        *,
        sides: int = 10,
        turn_weight: float = 0.0,
        robot_radius: float = 0.3,
        hysteresis: float = 0.0,
        shape: Literal["polygon", "disc"] = "polygon",
    ) -> None:
        """``shape="disc"`` plans on the inflated discs themselves (SPEC §2.6)."""
    def plan(
        self,
        obstacles: ObstacleRows,
        start: Sequence[float],
        goal: Sequence[float],
        goal_theta: Optional[float] = None,
        field: Optional[tuple[float, float, float, float]] = None,
        margin: float = 0.0,
    ) -> Path:
        """Plans from start (x, y[, theta]) to goal (x, y); raises NoPathError.

        ``field`` (x_min, x_max, y_min, y_max) keeps the robot's centre in the
        field shrunk by its radius and ``margin`` (SPEC §2.5); ``None`` plans
        unbounded. A goal outside it raises InputError with field "goal".
        """
    @property
    def kind(self) -> PlannerName: ...
    @property
    def active_obstacles(self) -> Optional[list[int]]:
        """DAVG's active obstacles of the last plan (0-based); None for VG and AVG."""
    @property
    def zones(self) -> list[list[tuple[float, float]]]:
        """The no-go zones (SPEC §2.5) every plan avoids, counter-clockwise.

        Set it to a list of convex polygons, each a list of (x, y) vertices in
        either orientation (``[]`` removes them); a bad zone raises InputError
        with field ``zones[i]``.
        """
    @zones.setter
    def zones(self, zones: Sequence[Sequence[Sequence[float]]]) -> None: ...
    @property
    def active_zones(self) -> Optional[list[int]]:
        """DAVG's active zones of the last plan (0-based); None for VG and AVG."""
    def forget_previous(self) -> None: ...

class Reference:
    """A timed reference (SPEC §3)."""

    def __init__(self, x: npt.ArrayLike, u: npt.ArrayLike) -> None:
        """From states ((N + 1) × 3) and inputs (N × input dimension)."""
    @property
    def x(self) -> npt.NDArray[np.float64]: ...
    @property
    def u(self) -> npt.NDArray[np.float64]: ...
    @property
    def horizon(self) -> int: ...

def reference(
    path: Path,
    *,
    v_nom: float = 1.0,
    dt: float = 0.25,
    horizon: int = 10,
    model: Literal["humanoid", "unicycle"] = "humanoid",
    theta: Optional[float] = None,
) -> Reference:
    """The SPEC §3 reference along ``path`` (headings unwrapped from ``theta``)."""

class Solution:
    """An MPC solution (SPEC §5)."""

    @property
    def status(self) -> str: ...
    @property
    def success(self) -> bool: ...
    @property
    def objective(self) -> float: ...
    @property
    def iterations(self) -> int: ...
    @property
    def solve_time(self) -> float:
        """Seconds."""
    @property
    def u(self) -> npt.NDArray[np.float64]:
        """N × input dimension."""
    @property
    def x(self) -> npt.NDArray[np.float64]:
        """Predicted states X_1..X_N, N × 3 (headings unwrapped)."""
    @property
    def slack(self) -> npt.NDArray[np.float64]:
        """One slack per input obstacle."""
    @property
    def field_slack(self) -> npt.NDArray[np.float64]:
        """The slacks of F's sides [W, E, S, N] (m; zeros without a field)."""
    @property
    def zone_slack(self) -> npt.NDArray[np.float64]:
        """One slack per zone (m; 0 for zones out of range)."""

class Tracker:
    """cf-MPC, either form, any backend; warm-started between solves."""

    def __init__(
        self,
        backend: BackendName = "dense",
        *,
        model: Literal["humanoid", "unicycle"] = "humanoid",
        radius: Optional[float] = None,
        horizon: int = 10,
        dt: float = 0.25,
        q: tuple[float, float, float] = (10.0, 10.0, 1.0),
        r: Optional[Sequence[float]] = None,
        rho: float = 1000.0,
        u_min: Optional[Sequence[float]] = None,
        u_max: Optional[Sequence[float]] = None,
        obstacle_range: float = 3.0,
        max_obstacles: int = 8,
        warm_start: Union[Literal["shift", "keep", "off"], float] = "shift",
        tolerance: Optional[float] = None,
        max_iter: Optional[int] = None,
        time_limit: Optional[float] = None,
        field: Optional[tuple[float, float, float, float]] = None,
        margin: float = 0.0,
        zones: Optional[Sequence[Sequence[tuple[float, float]]]] = None,
    ) -> None:
        """A tracker of ``backend``'s preset (SPEC §6 names) for ``model``.

        ``field`` ``(x_min, x_max, y_min, y_max)`` and ``zones`` (convex
        polygons) keep the prediction in the field shrunk by the robot's
        radius and ``margin`` and out of the zones (SPEC §5.1), each side
        and zone with a slack of its own.

        ``warm_start``: the last solution shifted one step (a loop that
        solves every ``dt``), moved forward by a number of seconds (a loop
        that solves more often: ``0.02`` at 50 Hz, interpolated between
        steps), kept (re-solving one tick) or none. ``tolerance``, ``max_iter`` and
        ``time_limit`` (s) replace the backend's solver settings (QP
        tolerances and iterations for the LMPC, outer iterations for the NMPC).
        """
    def solve(self, x0: Sequence[float], reference: Reference, obstacles: ObstacleRows) -> Solution:
        """One tick; a solver failure is a status, not an exception."""
    def forget_warm_start(self) -> None: ...
    @property
    def form(self) -> Literal["linear", "nonlinear"]: ...
    @property
    def backend(self) -> BackendName: ...

PlannerOrNone = Literal["vg", "avg", "davg", "none"]
StackSettings = dict[str, Any]
"""Any of shape, sides, turn_weight, hysteresis, margin, track_gain, v_nom,
memory, outrun, outrun_factor, outrun_max_speed (the default stack's when absent)."""

class Records(list[dict[str, Any]]):
    """Episode records in seed order (one block per stack when comparing)."""

    compare: bool
    ran: int
    """Episodes this call simulated (a resumed sweep: only the missing ones)."""
    def table(self) -> str:
        """The summary table ``sidestep sim`` prints for these episodes."""

def run_episode(
    seed: int = 1,
    *,
    opponents: int = 4,
    planner: PlannerOrNone = "davg",
    backend: Optional[BackendName] = None,
    fast: bool = False,
    stopper: bool = False,
    ambush: bool = False,
    stack: Optional[StackSettings] = None,
) -> dict[str, Any]:
    """One seeded random match of ``sidestep sim``, as a record (``backend``:
    the simulator's stack's, ``sqp-rti-dense``, when ``None``)."""

def monte_carlo(
    episodes: int = 100,
    seed: int = 1,
    *,
    opponents: int = 4,
    planner: PlannerOrNone = "davg",
    backend: Optional[BackendName] = None,
    fast: bool = False,
    stopper: bool = False,
    ambush: bool = False,
    stack: Optional[StackSettings] = None,
    threads: Optional[int] = None,
) -> Records:
    """Random matches of seeds seed..seed + episodes, in parallel; records for pandas."""

def compare(
    episodes: int = 100,
    seed: int = 1,
    *,
    opponents: int = 4,
    planner: PlannerOrNone = "davg",
    backend: Optional[BackendName] = None,
    fast: bool = False,
    stopper: bool = False,
    ambush: bool = False,
    stack: Optional[StackSettings] = None,
    threads: Optional[int] = None,
) -> Records:
    """``sidestep sim --compare``: the stack and its ablations on the same episodes."""

def bench(
    out: str = "bench-out",
    *,
    quick: bool = False,
    backends: Optional[Sequence[str]] = None,
    planners: Optional[Sequence[str]] = None,
    horizons: Optional[Sequence[int]] = None,
    vectors: Optional[str] = "tests/data/vectors/mpc",
    matches: Optional[int] = None,
    scenes: Optional[int] = None,
) -> List[str]:
    """The benchmark report of ``sidestep bench``, written to ``out``;
    returns the files written."""
