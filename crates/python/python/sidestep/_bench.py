"""``sidestep.bench``: the benchmark report from Python (``sidestep bench``)."""

from typing import List, Optional, Sequence

from . import _sidestep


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
    """Runs the MPC backends and the planners on the test sets and writes
    the report folder ``out`` (``results.json``, ``report.md``,
    ``report.html``, SVG plots, OMPL logs, ``qps/``), as ``sidestep bench``
    does; returns the files written. Bad arguments raise ``InputError``
    naming the field (``backends[1]``, ``planners``)."""
    spec = {"quick": quick, "vectors": vectors}
    for key, value in [
        ("backends", backends),
        ("planners", planners),
        ("horizons", horizons),
        ("matches", matches),
        ("scenes", scenes),
    ]:
        if value is not None:
            spec[key] = list(value) if isinstance(value, (list, tuple)) else value
    args = ", ".join(f"{k}={v!r}" for k, v in spec.items())
    return _sidestep._bench(spec, out, f"sidestep.bench({out!r}, {args})")
