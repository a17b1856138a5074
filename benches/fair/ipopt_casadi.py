"""The `ipopt` backend against IPOPT through CasADi on the same NMPC problems.

    python benches/fair/ipopt_casadi.py REPORT_DIR SIDESTEP_BIN [PER_HORIZON]

REPORT_DIR is a `sidestep bench` report folder; its `problems/` holds
closed-loop ticks as SPEC §6 MPC files. For each nonlinear one (at most
PER_HORIZON per horizon, default 10) this states SPEC §5's NMPC (with §5.1's
field and zones) in CasADi, solves it with CasADi's IPOPT from the
reference (as the backend starts a cold solve), and runs `SIDESTEP_BIN mpc
FILE --solver ipopt --json` (a build with the `ipopt` feature). Both use
IPOPT's defaults with tol 1e-8 and at most 3000 iterations; each side is
timed five times in one process, the median kept: ours the backend's
solve (`sidestep mpc --repeat 5`, a fresh tracker each, setup excluded),
CasADi's the call of its `nlpsol` (built once, not timed). The J of both must agree (the same problem, the
same local optimum).

Two IPOPT builds meet here: the one the backend links (the system's
libipopt) and the one CasADi bundles (a newer IPOPT with its own MUMPS and
OpenBLAS). So ours runs twice: on the system's library, and on CasADi's —
the backend's C calls are IPOPT's stable C interface, so the binary runs on
CasADi's libipopt through a soname link (LD_LIBRARY_PATH), and that row
compares the wrappers alone, on one IPOPT build. The rows go into
`results.json`'s `fair` list, a section of `report.md` and `report.html`,
and `fair-ipopt.json`.
"""

import json
import math
import os
import pathlib
import re
import tempfile
import statistics
import subprocess
import sys
import time

import casadi as ca


def unwrap(theta, prev):
    return theta + 2 * math.pi * round((prev - theta) / (2 * math.pi))


def zone_normals(vertices):
    """Edges (a_e, outward unit n_e) of a convex zone in file order."""
    area = sum(
        vertices[i][0] * vertices[(i + 1) % len(vertices)][1]
        - vertices[(i + 1) % len(vertices)][0] * vertices[i][1]
        for i in range(len(vertices))
    )
    out = []
    for i, a in enumerate(vertices):
        b = vertices[(i + 1) % len(vertices)]
        ex, ey = b[0] - a[0], b[1] - a[1]
        n = (ey, -ex) if area > 0 else (-ey, ex)
        norm = math.hypot(*n)
        out.append((a, (n[0] / norm, n[1] / norm)))
    return out


def zone_distance(vertices, p):
    """Euclidean distance from p to the closed convex polygon (0 inside)."""
    edges = zone_normals(vertices)
    if all((p[0] - a[0]) * n[0] + (p[1] - a[1]) * n[1] <= 0 for a, n in edges):
        return 0.0
    best = math.inf
    for i, a in enumerate(vertices):
        b = vertices[(i + 1) % len(vertices)]
        ex, ey = b[0] - a[0], b[1] - a[1]
        t = max(0.0, min(1.0, ((p[0] - a[0]) * ex + (p[1] - a[1]) * ey) / (ex * ex + ey * ey)))
        best = min(best, math.hypot(p[0] - a[0] - t * ex, p[1] - a[1] - t * ey))
    return best


def nlp(doc):
    """SPEC §5's NMPC of an MPC file as a CasADi NLP: (solver, args)."""
    robot = doc.get("robot") or {}
    model = robot.get("model", "humanoid")
    radius = robot.get("radius", 0.3)
    dt, x0 = doc["dt"], doc["x0"]
    xr = [list(s) for s in doc["reference"]["x"]]
    ur = doc["reference"]["u"]
    n, m = len(ur), len(ur[0])
    prev = x0[2]
    for s in xr:
        s[2] = unwrap(s[2], prev)
        prev = s[2]
    q, r, rho = doc["q"], doc["r"], doc["rho"]
    rng = doc.get("obstacle_range", 3.0)
    X = ca.SX.sym("X", 3, n)
    U = ca.SX.sym("U", m, n)
    obstacles = []
    for o in doc.get("obstacles") or []:
        R = o["radius"] + radius
        c = lambda k, o=o: (o["x"] + o.get("vx", 0) * k * dt, o["y"] + o.get("vy", 0) * k * dt)
        if any(math.hypot(xr[k][0] - c(k)[0], xr[k][1] - c(k)[1]) - R <= rng for k in range(n + 1)):
            obstacles.append((R, c))
    field = doc.get("field")
    zones = [
        z["vertices"]
        for z in doc.get("zones") or []
        if any(zone_distance(z["vertices"], xr[k]) <= rng for k in range(n + 1))
    ]
    k_slack = len(obstacles) + (4 if field else 0) + len(zones)
    D = ca.SX.sym("D", k_slack)
    g, lbg, ubg = [], [], []
    state = ca.DM(x0)
    for k in range(n):
        th = state[2]
        if model == "humanoid":
            step = ca.vertcat(
                ca.cos(th) * U[0, k] - ca.sin(th) * U[1, k],
                ca.sin(th) * U[0, k] + ca.cos(th) * U[1, k],
                U[2, k],
            )
        else:
            step = ca.vertcat(ca.cos(th) * U[0, k], ca.sin(th) * U[0, k], U[1, k])
        g.append(X[:, k] - (state + dt * step))
        lbg += [0, 0, 0]
        ubg += [0, 0, 0]
        state = X[:, k]
    for k in range(1, n + 1):
        p = X[:2, k - 1]
        for j, (R, c) in enumerate(obstacles):
            cx, cy = c(k)
            g.append((p[0] - cx) ** 2 + (p[1] - cy) ** 2 + D[j] - R * R)
            lbg.append(0)
            ubg.append(ca.inf)
        at = len(obstacles)
        if field:
            shrink = radius + (field.get("margin") or 0.0)
            lo_x, hi_x = field["x_min"] + shrink, field["x_max"] - shrink
            lo_y, hi_y = field["y_min"] + shrink, field["y_max"] - shrink
            g += [p[0] - lo_x + D[at], hi_x - p[0] + D[at + 1], p[1] - lo_y + D[at + 2], hi_y - p[1] + D[at + 3]]
            lbg += [0] * 4
            ubg += [ca.inf] * 4
            at += 4
        for z, vertices in enumerate(zones):
            edges = zone_normals(vertices)
            dist = [(xr[k][0] - a[0]) * nn[0] + (xr[k][1] - a[1]) * nn[1] for a, nn in edges]
            a, nn = edges[dist.index(max(dist))]
            g.append((p[0] - a[0]) * nn[0] + (p[1] - a[1]) * nn[1] + D[at + z])
            lbg.append(0)
            ubg.append(ca.inf)
    J = 0
    for k in range(1, n + 1):
        for i in range(3):
            J += q[i] * (X[i, k - 1] - xr[k][i]) ** 2
    for k in range(n):
        for i in range(m):
            J += r[i] * U[i, k] ** 2
    J += rho * ca.sumsqr(D)
    z = ca.vertcat(ca.vec(X), ca.vec(U), D)
    u_min = doc.get("u_min") or ([-0.5, -0.3, -1.5] if model == "humanoid" else [-0.5, -1.5])
    u_max = doc.get("u_max") or ([2.0, 0.3, 1.5] if model == "humanoid" else [2.0, 1.5])
    lbz = [-ca.inf] * (3 * n) + [u_min[i] for _ in range(n) for i in range(m)] + [0] * k_slack
    ubz = [ca.inf] * (3 * n) + [u_max[i] for _ in range(n) for i in range(m)] + [ca.inf] * k_slack
    guess = [xr[k][i] for k in range(1, n + 1) for i in range(3)]
    guess += [ur[k][i] for k in range(n) for i in range(m)] + [0] * k_slack
    solver = ca.nlpsol(
        "nmpc", "ipopt", {"x": z, "f": J, "g": ca.vertcat(*g)},
        {"ipopt": {"tol": 1e-8, "max_iter": 3000, "print_level": 0, "sb": "yes"}, "print_time": False},
    )
    return solver, dict(x0=guess, lbx=lbz, ubx=ubz, lbg=lbg, ubg=ubg), n


def ipopt_version(binary, problem, env):
    """The IPOPT version `binary` runs with (its banner, via an ipopt.opt)."""
    with tempfile.TemporaryDirectory() as d:
        pathlib.Path(d, "ipopt.opt").write_text("print_level 5\n")
        out = subprocess.run(
            [binary, "mpc", str(problem), "--solver", "ipopt"],
            capture_output=True, text=True, cwd=d, env=env, check=False,
        ).stdout
    m = re.search(r"Ipopt version ([0-9.]+)", out)
    return m.group(1) if m else "unknown"


def casadi_ipopt_env():
    """An environment whose loader finds CasADi's libipopt under the
    backend's soname."""
    lib = pathlib.Path(ca.__file__).parent
    links = pathlib.Path(tempfile.mkdtemp())
    (links / "libipopt.so.1").symlink_to((lib / "libipopt.so.3").resolve())
    env = dict(os.environ)
    env["LD_LIBRARY_PATH"] = f"{links}:{lib}:" + env.get("LD_LIBRARY_PATH", "")
    full = sorted(p.name for p in lib.glob("libipopt.so.3.*"))
    version = re.search(r"libipopt\.so\.([0-9.]+)$", full[-1]) if full else None
    return env, version.group(1) if version else "unknown"


def ours(binary, f, env):
    """The backend's median of 5 cold solves in one process (as CasADi's
    side runs in one): `sidestep mpc --repeat 5`."""
    out = subprocess.run(
        [binary, "mpc", str(f), "--solver", "ipopt", "--json", "--repeat", "5"],
        capture_output=True, text=True, check=False, env=env,
    )
    res = json.loads(out.stdout)
    return res["solve_time_us"], res["objective"]


def main():
    report = pathlib.Path(sys.argv[1])
    # Absolute: the version probe runs the binary in a folder of its own.
    binary = str(pathlib.Path(sys.argv[2]).resolve())
    per = int(sys.argv[3]) if len(sys.argv) > 3 else 10
    by_n = {}
    for f in sorted((report / "problems").glob("*-nonlinear.json")):
        doc = json.loads(f.read_text())
        by_n.setdefault(len(doc["reference"]["u"]), []).append((f, doc))
    if not by_n:
        sys.exit(f"no nonlinear problems in {report / 'problems'}")
    shared_env, casadi_ipopt = casadi_ipopt_env()
    first = next(iter(by_n.values()))[0][0]
    system = ipopt_version(binary, first, dict(os.environ))
    sides = [
        (f"system IPOPT {system}", dict(os.environ)),
        (f"CasADi's IPOPT {casadi_ipopt}", shared_env),
    ]
    rows = []
    for n, files in sorted(by_n.items()):
        stats = {label: ([], [], 0) for label, _ in sides}
        for f, doc in files[:per]:
            solver, args, _ = nlp(doc)
            t, J = [], None
            for _ in range(5):
                t0 = time.perf_counter()
                sol = solver(**args)
                t.append((time.perf_counter() - t0) * 1e6)
                J = float(sol["f"])
            mt = statistics.median(t)
            for label, env in sides:
                mo, Jo = ours(binary, f, env)
                o, r, agree = stats[label]
                o.append(mo)
                r.append(mt)
                stats[label] = (o, r, agree + (abs(Jo - J) <= 1e-6 * max(1.0, abs(J))))
        for label, _ in sides:
            o, r, agree = stats[label]
            ratios = [a / b for a, b in zip(o, r)]
            rows.append({
                "backend": f"ipopt ({label})",
                "reference": f"IPOPT {casadi_ipopt} through CasADi {ca.__version__} (nlpsol call)",
                "horizon": n,
                "problems": len(ratios),
                "ours_us": statistics.median(o),
                "reference_us": statistics.median(r),
                "ratio": statistics.median(ratios),
                "same_j": agree / len(ratios),
            })
            print(f"{rows[-1]['backend']} N = {n}: ours / CasADi = {rows[-1]['ratio']:.2f}, "
                  f"J agrees on {agree}/{len(ratios)}")
    (report / "fair-ipopt.json").write_text(json.dumps(rows, indent=1))
    results = json.loads((report / "results.json").read_text())
    # A second run replaces the first's rows.
    results["fair"] = [r for r in results["fair"] if not r["backend"].startswith("ipopt")] + rows
    (report / "results.json").write_text(json.dumps(results, indent=1))
    head = "| backend | reference | N | problems | ours (median) | reference (median) | ours / reference | same J |"
    md = ["", "## Fair wrappers: IPOPT", "", head, "|---|---|---|---|---|---|---|---|"]
    html = ["<h2>Fair wrappers: IPOPT</h2><table><thead><tr>"
            + "".join(f"<th>{h.strip()}</th>" for h in head.strip("|").split("|")) + "</tr></thead><tbody>"]
    for r in rows:
        cells = [r["backend"], r["reference"], r["horizon"], r["problems"],
                 f"{r['ours_us']:.0f} µs", f"{r['reference_us']:.0f} µs", f"{r['ratio']:.2f}",
                 f"{100 * r['same_j']:.0f} %"]
        md.append("| " + " | ".join(str(c) for c in cells) + " |")
        html.append("<tr>" + "".join(f"<td>{c}</td>" for c in cells) + "</tr>")
    html.append("</tbody></table>")
    with (report / "report.md").open("a") as fh:
        fh.write("\n".join(md) + "\n")
    page = (report / "report.html").read_text()
    (report / "report.html").write_text(page.replace("</body>", "".join(html) + "</body>"))


if __name__ == "__main__":
    main()
