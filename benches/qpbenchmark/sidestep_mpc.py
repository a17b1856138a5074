"""sidestep's closed-loop LMPC QPs as a qpbenchmark test set.

`sidestep bench` writes the QPs the linear MPC solves in seeded matches to
`<report folder>/qps/` (one JSON file each: P's upper triangle and A in
CSC, q, and l <= Ax <= u with null for an infinite bound). This module
loads them as qpbenchmark problems, so qpbenchmark's solvers (through
qpsolvers) and sidestep's meet on the same problems:

    sidestep bench --quick --out bench-out
    SIDESTEP_QP_DIR=bench-out/qps qpbenchmark benches/qpbenchmark/sidestep_mpc.py \
        --results-path bench-out/qpbenchmark/sidestep_mpc.csv run --settings default

`SIDESTEP_QP_LIMIT` keeps the first that many problems (all by default).
"""

import json
import os
from pathlib import Path

import numpy as np
import qpbenchmark
import scipy.sparse as sp
from qpbenchmark.tolerance import Tolerance


def _csc(m):
    return sp.csc_matrix(
        (np.array(m["nzval"], dtype=float), np.array(m["rowval"]), np.array(m["colptr"])),
        shape=(m["m"], m["n"]),
    )


def load(path):
    """The QP of one sidestep file as a qpbenchmark.Problem.

    qpsolvers states a QP as min ½xᵀPx + qᵀx s.t. Gx <= h, Ax = b: rows
    with l = u are equalities, each finite side of the others a row of G
    (an upper bound as is, a lower bound negated), rows with neither side
    finite are left out. P is made symmetric from its upper triangle.
    """
    d = json.loads(Path(path).read_text())
    upper = _csc(d["P"])
    P = (upper + sp.triu(upper, k=1).T).tocsc()
    A = _csc(d["A"]).tocsr()
    lo = np.array([np.nan if v is None else v for v in d["l"]], dtype=float)
    hi = np.array([np.nan if v is None else v for v in d["u"]], dtype=float)
    eq = np.isfinite(lo) & np.isfinite(hi) & (lo == hi)
    up = np.isfinite(hi) & ~eq
    low = np.isfinite(lo) & ~eq
    G = sp.vstack([A[up], -A[low]]).tocsc()
    h = np.concatenate([hi[up], -lo[low]])
    return qpbenchmark.Problem(
        P=P,
        q=np.array(d["q"], dtype=float),
        G=G,
        h=h,
        A=A[eq].tocsc(),
        b=lo[eq],
        lb=None,
        ub=None,
        name=d["name"],
    )


class SidestepMpc(qpbenchmark.TestSet):
    """The LMPC QPs of sidestep's closed loop (N = 10 to 100)."""

    @property
    def description(self) -> str:
        return (
            "QPs of sidestep's sparse linear MPC harvested from seeded "
            "closed-loop matches (a humanoid among moving opponents), in "
            "tick order per match"
        )

    @property
    def title(self) -> str:
        return "sidestep closed-loop LMPC test set"

    @property
    def sparse_only(self) -> bool:
        return True

    def define_tolerances(self) -> None:
        # Default: the primal tolerance of `sidestep bench` (1e-6); J is
        # 1e1 to 1e3 here, so a gap of 1e-3 is about 1e-6 of it. The
        # others are qpbenchmark's usual levels. One second a solve.
        self.tolerances = {
            "default": Tolerance(primal=1e-6, dual=1e-4, gap=1e-3, runtime=1.0),
            "high_accuracy": Tolerance(primal=1e-9, dual=1e-9, gap=1e-9, runtime=1.0),
            "low_accuracy": Tolerance(primal=1e-3, dual=1e-3, gap=1e-3, runtime=1.0),
            "mid_accuracy": Tolerance(primal=1e-6, dual=1e-6, gap=1e-6, runtime=1.0),
        }

    def __iter__(self):
        folder = Path(os.environ.get("SIDESTEP_QP_DIR", "bench-out/qps"))
        files = sorted(folder.glob("*.json"))
        limit = os.environ.get("SIDESTEP_QP_LIMIT")
        if limit:
            files = files[: int(limit)]
        for f in files:
            yield load(f)
