"""Does the OSQP backend agree with DAQP on ordinary ticks? Fallbacks and largest difference, 20,000 ticks.

Both controllers get the same ticks (random poses, commands, 0-40 obstacle points
with some inside the safety margin, dt 10-200 ms, a TurtleBot 2 and a Jackal);
after every tick the OSQP controller is reset to DAQP's command, so each tick is
compared from the same state. Writes ``out/benchmarks/bench_osqp.json`` (``--out`` to change;
the committed numbers are ``benchmarks/results/bench_osqp.json``).

    python benchmarks/bench_osqp.py [--ticks 20000] [--out FILE]
"""

from __future__ import annotations

import argparse
import collections
import json
import math
import platform
import shlex
import sys
import time
from pathlib import Path

import numpy as np

from bsc_qp import BlendedQPController, DifferentialDrive, Pose2D

OUT = Path(__file__).resolve().parents[1] / "out" / "benchmarks"  # default (git-ignored)


def random_tick(rng: np.random.Generator, robot: DifferentialDrive) -> tuple:
    """One ordinary tick: pose, operator, agent, goal, obstacles, previous command, dt."""
    vb = robot.velocity_bounds()
    pose = Pose2D(*rng.uniform(-10, 10, 2), float(rng.uniform(-math.pi, math.pi)))
    op = robot.u_to_twist(rng.uniform(-1.5, 1.5, robot.n_u) * vb)
    ag = robot.u_to_twist(rng.uniform(-1.5, 1.5, robot.n_u) * vb)
    n = int(rng.integers(0, 40))
    r = rng.uniform(robot.radius * 0.8, 3.0, n)
    a = rng.uniform(-math.pi, math.pi, n)
    prev = robot.u_to_twist(robot.clamp_to_velocity_limits(rng.uniform(-1, 1, robot.n_u) * vb))
    return pose, op, ag, tuple(rng.uniform(-10, 10, 2)), np.column_stack((r * np.cos(a), r * np.sin(a))), prev, \
        float(rng.uniform(0.01, 0.2))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ticks", type=int, default=20000)
    ap.add_argument("--out", type=Path, default=OUT / "bench_osqp.json", help="result file")
    args = ap.parse_args()
    rng = np.random.default_rng(2024)
    stats: collections.Counter[str] = collections.Counter()
    worst = 0.0
    t0 = time.perf_counter()
    for robot in (DifferentialDrive.turtlebot2(), DifferentialDrive.jackal()):
        ref, osqp = BlendedQPController(robot, backend="daqp"), BlendedQPController(robot, backend="osqp")
        for k in range(args.ticks // 2):
            pose, op, ag, goal, obs, prev, dt = random_tick(rng, robot)
            if k % 2 == 0:  # every other tick starts from a random previous command
                ref.reset(prev)
                osqp.reset(prev)
            ra, rb = ref.step(pose, op, ag, goal, obs, dt), osqp.step(pose, op, ag, goal, obs, dt)
            stats["ticks"] += 1
            if ra.fallback:
                stats["daqp_fallbacks"] += 1
            elif rb.fallback:
                stats["osqp_fallbacks"] += 1
                stats[f"osqp: {rb.reason}"] += 1
            else:
                d = float(np.max(np.abs(robot.twist_to_u(ra.command) - robot.twist_to_u(rb.command))))
                worst = max(worst, d)
                stats["osqp_retries"] += "retry" in rb.status
            osqp.reset(ref.last_command)
        print(f"{robot.max_linear} m/s robot done, {time.perf_counter() - t0:.0f} s", flush=True)
    out = {"command": "python benchmarks/bench_osqp.py " + shlex.join(sys.argv[1:]),
           "meta": {"python": platform.python_version(), "ticks": args.ticks},
           "results": {**stats, "max_command_difference": worst}}
    print(json.dumps(out["results"], indent=1))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(out, indent=2) + "\n")


if __name__ == "__main__":
    main()
