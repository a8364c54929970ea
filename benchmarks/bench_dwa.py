"""Timing of ``DWAAgent.plan`` on changing, realistic scans.

Scene: a 2 m wide corridor closed by a wall with a 0.9 m doorway, two posts
before it and a box after it; a 180-beam, 360 deg, 5 m scanner (ray-cast
against the segments, misses dropped, so 100-180 points per scan). The agent
drives itself through the doorway in closed loop (exact arc integration);
episodes restart from a few seeded start poses until ``--calls`` plans have
been timed. Only ``plan()`` is timed (``time.perf_counter_ns``).

As a reference it also times a PythonRobotics-style DWA (AtsushiSakai/
PythonRobotics, PathPlanning/DynamicWindowApproach, default config: v step
0.01 m/s, yaw-rate step 0.1 deg/s, 3.0 s prediction at 0.1 s: python loops
over samples and Euler steps, a numpy distance matrix per trajectory) on the
same scans, over fewer calls. The three clearance methods ("auto" = the default,
"grid", "points") are timed on a TurtleBot 2 and on a Jackal limited to 1 m/s.

Run: ``python benchmarks/bench_dwa.py [--calls 3000] [--naive-calls 100]``.
Writes ``out/benchmarks/bench_dwa.json`` (``--out`` to change; the committed numbers are
``benchmarks/results/bench_dwa.json``).
"""

from __future__ import annotations

import argparse
import json
import math
import platform
import shlex
import sys
import time
from pathlib import Path

import numpy as np

from bsc_qp.kinematics import DifferentialDrive
from bsc_qp.sim.autonomy import DWAAgent, DWAConfig
from bsc_qp.types import Pose2D, Twist

#: Default output folder (git-ignored); the committed numbers the README quotes are in benchmarks/results/,
#: refreshed only on purpose with --out benchmarks/results/...
OUT = Path(__file__).resolve().parents[1] / "out" / "benchmarks"


def scene_segments() -> np.ndarray:
    """(M, 4) wall segments x0, y0, x1, y1 [m] of the corridor + doorway scene."""
    segs = [
        (-1.0, -1.0, 6.0, -1.0),
        (-1.0, 1.0, 6.0, 1.0),
        (-1.0, -1.0, -1.0, 1.0),
        (3.0, -1.0, 3.0, -0.45),  # doorway wall with a 0.9 m opening
        (3.0, 0.45, 3.0, 1.0),
        (6.0, -1.0, 6.0, 1.0),
    ]
    for cx, cy, r in ((1.2, 0.35, 0.12), (2.0, -0.4, 0.12)):  # posts as octagons
        a = np.linspace(0.0, 2.0 * math.pi, 9)
        px, py = cx + r * np.cos(a), cy + r * np.sin(a)
        segs += [(px[i], py[i], px[i + 1], py[i + 1]) for i in range(8)]
    bx0, by0, bx1, by1 = 4.2, 0.2, 4.6, 0.6  # box
    segs += [(bx0, by0, bx1, by0), (bx1, by0, bx1, by1), (bx1, by1, bx0, by1), (bx0, by1, bx0, by0)]
    return np.array(segs, dtype=float)


def scan(pose: Pose2D, segs: np.ndarray, n_beams: int = 180, range_m: float = 5.0) -> np.ndarray:
    """Vectorised ray cast; returns the hit points in the robot frame, (N, 2)."""
    ang = pose.theta + np.linspace(-math.pi, math.pi, n_beams, endpoint=False)
    dx, dy = np.cos(ang)[:, None], np.sin(ang)[:, None]
    ax, ay = segs[:, 0] - pose.x, segs[:, 1] - pose.y
    ex, ey = segs[:, 2] - segs[:, 0], segs[:, 3] - segs[:, 1]
    den = dx * ey - dy * ex
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (ax * ey - ay * ex) / den  # along the beam
        u = (ax * dy - ay * dx) / den  # along the segment
    t = np.where((np.abs(den) > 1e-12) & (t > 0.0) & (u >= 0.0) & (u <= 1.0), t, np.inf)
    r = t.min(axis=1)
    hit = r < range_m
    rel = ang[hit] - pose.theta
    return np.column_stack((r[hit] * np.cos(rel), r[hit] * np.sin(rel)))


def naive_dwa(v0: float, w0: float, goal_in_robot: np.ndarray, ob: np.ndarray) -> tuple[float, float]:
    """PythonRobotics-style DWA (its default config), robot frame, python loops."""
    max_v, min_v, max_w = 1.0, -0.5, math.radians(40.0)
    acc, dacc = 0.2, math.radians(40.0)
    v_res, w_res, dt, predict = 0.01, math.radians(0.1), 0.1, 3.0
    k_goal, k_speed, k_ob, radius = 0.15, 1.0, 1.0, 1.0
    win = [max(min_v, v0 - acc * dt), min(max_v, v0 + acc * dt)]
    win += [max(-max_w, w0 - dacc * dt), min(max_w, w0 + dacc * dt)]
    best, best_u = math.inf, (0.0, 0.0)
    for v in np.arange(win[0], win[1], v_res):
        for w in np.arange(win[2], win[3], w_res):
            x = np.zeros(5)
            traj = [x.copy()]
            t = 0.0
            while t <= predict:
                x[2] += w * dt
                x[0] += v * math.cos(x[2]) * dt
                x[1] += v * math.sin(x[2]) * dt
                x[3], x[4] = v, w
                traj.append(x.copy())
                t += dt
            traj = np.array(traj)
            err = math.atan2(goal_in_robot[1] - traj[-1, 1], goal_in_robot[0] - traj[-1, 0]) - traj[-1, 2]
            c_goal = k_goal * abs(math.atan2(math.sin(err), math.cos(err)))
            c_speed = k_speed * (max_v - traj[-1, 3])
            if len(ob):
                r = np.hypot(traj[:, 0] - ob[:, 0, None], traj[:, 1] - ob[:, 1, None])
                c_ob = math.inf if np.any(r <= radius) else k_ob / np.min(r)
            else:
                c_ob = 0.0
            cost = c_goal + c_speed + c_ob
            if cost <= best:
                best, best_u = cost, (float(v), float(w))
    return best_u


def run(calls: int, naive_calls: int, method: str, robot: DifferentialDrive) -> dict:
    segs = scene_segments()
    agent = DWAAgent(robot, DWAConfig(clearance_method=method))
    replans = reached = 0
    goal = (5.2, -0.2)
    starts = [Pose2D(-0.5, y, th) for y, th in ((0.0, 0.0), (0.4, -0.3), (-0.5, 0.4), (0.2, 0.2))]
    times_ns: list[int] = []
    n_points: list[int] = []
    scans: list[tuple[Twist, np.ndarray, np.ndarray]] = []
    episodes = 0
    while len(times_ns) < calls:
        replans += agent.replans
        agent.reset()
        pose, cmd = starts[episodes % len(starts)], Twist(0.0, 0.0)
        episodes += 1
        for _ in range(int(30.0 / agent.config.dt)):
            pts = scan(pose, segs)
            t0 = time.perf_counter_ns()
            cmd = agent.plan(pose, goal, pts, cmd)
            times_ns.append(time.perf_counter_ns() - t0)
            n_points.append(len(pts))
            if len(scans) < naive_calls and len(times_ns) % 5 == 0:
                scans.append((cmd, pose.to_local(np.array([goal]))[0], pts))
            pose = robot.integrate(pose, cmd, agent.config.dt)
            if math.hypot(goal[0] - pose.x, goal[1] - pose.y) < 0.15:
                reached += 1
                break
            if len(times_ns) >= calls:
                break
    t_us = np.array(times_ns) / 1e3
    out = {
        "method": method,
        "calls": len(t_us),
        "episodes": episodes,
        "points_per_scan_median": float(np.median(n_points)),
        "points_per_scan_range": [int(min(n_points)), int(max(n_points))],
        "median_us": float(np.median(t_us)),
        "p99_us": float(np.percentile(t_us, 99)),
        "mean_us": float(np.mean(t_us)),
        "episodes_reached_goal": reached,
        "local_planner_runs": replans + agent.replans,
    }
    if naive_calls:
        nt = []
        for cmd, goal_local, pts in scans:
            t0 = time.perf_counter_ns()
            naive_dwa(cmd.v, cmd.w, goal_local, pts)
            nt.append(time.perf_counter_ns() - t0)
        n_us = np.array(nt) / 1e3
        out["naive_calls"] = len(n_us)
        out["naive_median_us"] = float(np.median(n_us))
        out["naive_p99_us"] = float(np.percentile(n_us, 99))
        out["speedup_median"] = out["naive_median_us"] / out["median_us"]
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--calls", type=int, default=3000)
    ap.add_argument("--naive-calls", type=int, default=100)
    ap.add_argument("--out", type=Path, default=OUT / "bench_dwa.json", help="result file")
    args = ap.parse_args()
    robots = {
        "turtlebot2": DifferentialDrive.turtlebot2(),
        "jackal_1ms": DifferentialDrive.jackal(max_linear=1.0, max_linear_accel=2.0, max_angular_accel=3.0),
    }
    results = []
    for rname, robot in robots.items():
        for method in ("auto", "grid", "points"):
            naive = args.naive_calls if (rname == "turtlebot2" and method == "auto") else 0
            r = run(args.calls, naive, method, robot)
            r["robot"] = rname
            results.append(r)
            line = (
                f"{rname:11s} {method:6s} calls={r['calls']} pts~{r['points_per_scan_median']:.0f} "
                f"median={r['median_us']:.0f} us p99={r['p99_us']:.0f} us"
            )
            if naive:
                line += (
                    f" | naive PythonRobotics-style: median={r['naive_median_us']:.0f} us "
                    f"p99={r['naive_p99_us']:.0f} us (x{r['speedup_median']:.0f})"
                )
            print(line, flush=True)
    path = args.out
    path.parent.mkdir(parents=True, exist_ok=True)
    meta = {"python": platform.python_version(), "numpy": np.__version__, "machine": platform.machine()}
    command = "python benchmarks/bench_dwa.py " + shlex.join(sys.argv[1:])
    path.write_text(json.dumps({"command": command, "meta": meta, "results": results}, indent=2))
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
