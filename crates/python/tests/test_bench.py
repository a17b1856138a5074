"""The benchmark report from Python, read by the tools it is written for:
OMPL's own log parser (the ``ompl`` package's ``readBenchmarkLog``) and
qpbenchmark running its solvers on the exported QPs. Those two are
skipped when their packages are missing, unless SIDESTEP_REQUIRE_BENCH is
set (CI), where their absence fails."""

import csv
import json
import os
import pathlib
import sqlite3
import subprocess
import sys

import pytest

import sidestep

ROOT = pathlib.Path(__file__).resolve().parents[3]


def need(module):
    try:
        return __import__(module, fromlist=["_"])
    except ImportError:
        if os.environ.get("SIDESTEP_REQUIRE_BENCH"):
            raise
        pytest.skip(f"{module} is not installed")


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    out = tmp_path_factory.mktemp("bench")
    files = sidestep.bench(
        str(out),
        quick=True,
        backends=["dense", "clarabel", "sqp-rti-dense"],
        planners=["vg", "davg"],
        horizons=[10],
        vectors=str(ROOT / "tests" / "data" / "vectors" / "mpc"),
        scenes=3,
    )
    assert str(out / "results.json") in files
    return out


def test_the_python_call_writes_the_cli_report(report):
    results = json.loads((report / "results.json").read_text())
    assert {r["backend"] for r in results["mpc"]} == {"dense", "clarabel", "sqp-rti-dense"}
    assert {r["planner"] for r in results["planners"]} == {"vg", "davg"}
    assert results["command"].startswith("sidestep.bench(")
    # The dense LMPC is exact on every problem it solves: its J is the best.
    dense = [r for r in results["mpc"] if r["backend"] == "dense" and r["success"]]
    assert dense and all(r["j_rel"] <= 1e-6 for r in dense)
    # Python's allocator is its own: allocations are not counted here.
    assert all(r["allocations"] is None for r in results["mpc"])
    html = (report / "report.html").read_text()
    assert html.count("<svg") >= 4


def test_bad_arguments_name_the_field(tmp_path):
    with pytest.raises(sidestep.InputError) as e:
        sidestep.bench(str(tmp_path), backends=["dense", "fastest"])
    assert e.value.field == "backends[1]"
    with pytest.raises(sidestep.InputError) as e:
        sidestep.bench(str(tmp_path), planners=[])
    assert e.value.field == "planners"


def test_ompls_parser_reads_the_planner_logs(report, tmp_path):
    tools = need("ompl._benchmark_statistics")
    logs = sorted(report.glob("planners-*.log"))
    assert [l.name for l in logs] == ["planners-paper8.log", "planners-random16.log"]
    db = tmp_path / "benchmark.db"
    tools.readBenchmarkLog(str(db), [str(l) for l in logs], False)
    con = sqlite3.connect(db)
    assert con.execute("select count(*) from experiments").fetchone()[0] == 2
    names = {n for (n,) in con.execute("select name from plannerConfigs")}
    # 2 planners × (polygon 8, polygon 16, disc) × (free, bounded)
    assert len(names) == 12 and "davg_disc_bounded" in names, names
    runs = con.execute("select count(*), sum(solved) from runs").fetchone()
    assert runs == (2 * 12 * 3, 2 * 12 * 3), runs
    # A polygon path is never shorter than the exact-disc one.
    (least,) = con.execute("select min(length_excess) from runs").fetchone()
    assert least > -1e-9
    version = con.execute("select version from experiments").fetchone()[0]
    assert version.startswith("sidestep ")


def test_qpbenchmark_runs_its_solvers_on_the_exported_qps(report):
    need("qpbenchmark")
    out = report / "qpbenchmark"
    out.mkdir(exist_ok=True)
    env = dict(os.environ, SIDESTEP_QP_DIR=str(report / "qps"), SIDESTEP_QP_LIMIT="4")
    cmd = [
        sys.executable, "-m", "qpbenchmark.benchmark",
        str(ROOT / "benches" / "qpbenchmark" / "sidestep_mpc.py"),
        "--results-path", str(out / "sidestep_mpc.csv"),
        "run", "--author", "sidestep",
    ]
    done = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]
    rows = list(csv.DictReader((out / "sidestep_mpc.csv").open()))
    solvers = {r["solver"] for r in rows}
    assert {"clarabel", "osqp"} <= solvers, solvers
    high = [r for r in rows if r["settings"] == "high_accuracy"]
    assert len(high) == 4 * len(solvers) and all(r["found"] == "True" for r in high)
    assert (out / "sidestep_mpc.md").exists()
