"""The cost of the Python boundary: the same warm calls from Python and from Rust.

    python crates/python/bench/boundary.py target/release/examples/boundary

Both sides time 30 batches of 1000 calls after 1000 warm-up calls and report
the median batch's mean per call; the Rust side is the `boundary` example of
the benches crate, run from here so that both numbers come from one run.
"""

import json
import pathlib
import subprocess
import sys
import time

import sidestep

ROOT = pathlib.Path(__file__).resolve().parents[3]
PLAN = ROOT / "tests/data/vectors/plan/paper_n8_s10_00.json"
MPC = ROOT / "tests/data/vectors/mpc/mpc_humanoid_lin_N10_dt025_00.json"


def median_batch(call):
    for _ in range(1000):
        call()
    means = []
    for _ in range(30):
        t0 = time.perf_counter_ns()
        for _ in range(1000):
            call()
        means.append((time.perf_counter_ns() - t0) / 1000)
    return sorted(means)[len(means) // 2]


def python_plan():
    s = json.loads(PLAN.read_text())
    p = s.get("planner", {})
    planner = sidestep.Planner(p.get("kind", "davg"), sides=p.get("sides", 10), turn_weight=p.get("turn_weight", 0.0))
    rows = [(o["x"], o["y"], o["radius"], o.get("vx", 0.0), o.get("vy", 0.0)) for o in s["obstacles"]]
    start = (s["start"]["x"], s["start"]["y"], s["start"].get("theta") or 0.0)
    goal = (s["goal"]["x"], s["goal"]["y"])
    theta = s["goal"].get("theta")
    return median_batch(lambda: planner.plan(rows, start, goal, theta))


def python_mpc():
    d = json.loads(MPC.read_text())
    robot = d.get("robot", {})
    tracker = sidestep.Tracker(
        "dense", model=robot.get("model", "humanoid"), radius=robot.get("radius"),
        horizon=len(d["reference"]["u"]), dt=d["dt"], q=tuple(d["q"]), r=d["r"], rho=d["rho"],
        u_min=d.get("u_min"), u_max=d.get("u_max"), obstacle_range=d.get("obstacle_range", 3.0),
        max_obstacles=max(8, len(d["obstacles"])),
    )
    ref = sidestep.Reference(d["reference"]["x"], d["reference"]["u"])
    rows = [(o["x"], o["y"], o["radius"], o.get("vx", 0.0), o.get("vy", 0.0)) for o in d["obstacles"]]
    x0 = d["x0"]
    return median_batch(lambda: tracker.solve(x0, ref, rows))


def rust(binary, what, path):
    return float(subprocess.run([binary, what, str(path)], check=True, capture_output=True, text=True).stdout)


def main():
    binary = sys.argv[1] if len(sys.argv) > 1 else str(ROOT / "target/release/examples/boundary")
    rows = [
        ("plan, paper 8 × 10 (DAVG)", rust(binary, "plan", PLAN), python_plan()),
        ("LMPC solve, humanoid N = 10 (dense)", rust(binary, "mpc", MPC), python_mpc()),
    ]
    print(f"{'call':<38} {'Rust (µs)':>10} {'Python (µs)':>12} {'boundary (µs)':>14}")
    for name, r, p in rows:
        print(f"{name:<38} {r / 1000:>10.2f} {p / 1000:>12.2f} {(p - r) / 1000:>14.2f}")


if __name__ == "__main__":
    main()
