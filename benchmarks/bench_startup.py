"""Start-up of ``bsc-qp``: whole-process wall time from the process start to the first simulated tick.

"Process start" of ``bsc-qp run`` is defined as the wall time from spawning a new Python process to the end of
the episode's first control tick (interpreter start-up, imports, argument parsing, scenario loading, world,
agent and controller set-up, one tick). It is measured with no option added to the product: the child is
``python bench_startup.py --probe ARGS...``, which wraps :meth:`bsc_qp.sim.episode.Episode.tick` so that the
first tick prints the monotonic clock and the heavy modules loaded so far, then exits; the parent reads the same
system-wide monotonic clock just before it spawns the child. The rest of the child is ``bsc_qp.cli.main(ARGS)``,
what the ``bsc-qp`` console script runs.

Cases, each a fresh process:

* ``python -c pass``: the interpreter's own floor (site, the editable-install finder);
* ``import numpy``: the floor of anything that computes;
* ``bsc-qp run --help``: parser only (``python -m bsc_qp run --help``);
* ``run doorway -> first tick``: ``bsc-qp run --scenario doorway --no-progress`` to its first tick.

Timing: ``--batches`` interleaved batches (every case once per batch, the order rotated), so background load
hits every case alike. Per case: the median over all runs, the quietest batch's value (the batch whose cases sum
to the least), the spread (min and max over batches), and the median CPU time (user + system) of the child, which
a busy machine inflates less than the wall time. ``--compare PYTHON`` adds the same cases under a
second interpreter (e.g. a virtualenv with an older checkout on its path) into the same batches, named
``before`` in the output. Children run in the temporary directory, so each interpreter imports its own bsc_qp.
Writes ``out/benchmarks/startup.json`` (``--out`` to change; the committed numbers the README quotes are
``benchmarks/results/startup.json``) and, with ``--plot``, a bar chart.

    python benchmarks/bench_startup.py [--batches 9] [--compare /path/to/python] [--note TEXT] [--out FILE]
        [--plot PNG]
"""

from __future__ import annotations

# Only what the child (--probe) needs is imported here, so the probe adds nothing bsc-qp would not import itself;
# the parent's modules (argparse, json, statistics, subprocess, ...) are imported inside its functions.
import os
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

OUT = Path(__file__).resolve().parents[1] / "out" / "benchmarks"

#: Modules whose presence at the first tick the probe reports (the lazy-import targets and the solvers).
HEAVY = ("scipy", "matplotlib", "tqdm", "casadi", "osqp", "qpsolvers", "PIL", "pymunk", "daqp")

PROBE_MARK = "FIRST_TICK"

RUN_ARGS = ["run", "--scenario", "doorway", "--no-progress"]



def _neutral_dir() -> str:
    """Where children run, so ``-c`` and ``-m`` (which put the working directory first on sys.path) import the
    interpreter's installed bsc_qp, not a checkout that happens to be the working directory."""
    import tempfile

    return tempfile.gettempdir()


def probe(argv: list[str]) -> int:
    """Child side: run ``bsc_qp.cli.main(argv)`` and exit at the end of the first tick, printing the clock."""
    from bsc_qp.sim.episode import Episode

    tick = Episode.tick

    def first_tick(self: Episode) -> Any:
        out = tick(self)
        t_ns = time.monotonic_ns()
        loaded = sorted({m.partition(".")[0] for m in sys.modules} & set(HEAVY))
        sys.stderr.write(f"{PROBE_MARK} {t_ns} {','.join(loaded)}\n")
        sys.stderr.flush()
        os._exit(0)
        return out  # pragma: no cover

    Episode.tick = first_tick  # type: ignore[method-assign]
    from bsc_qp.cli import main

    main(argv)
    sys.stderr.write("the episode ended without a tick\n")
    return 1


def _children_cpu_s() -> float:
    """User + system seconds of every reaped child so far (the OS's accounting; robust to a busy machine)."""
    import resource

    ru = resource.getrusage(resource.RUSAGE_CHILDREN)
    return ru.ru_utime + ru.ru_stime


def first_tick_s(python: str, argv: list[str]) -> tuple[float, list[str]]:
    """Parent side: seconds from spawning ``python bench_startup.py --probe argv`` to its first tick; modules."""
    import subprocess

    cwd = _neutral_dir()
    t0 = time.monotonic_ns()
    res = subprocess.run([python, __file__, "--probe", *argv], capture_output=True, text=True, timeout=120, cwd=cwd)
    for line in res.stderr.splitlines():
        if line.startswith(PROBE_MARK):
            _, t_ns, mods = (line.split(" ") + [""])[:3]
            return (int(t_ns) - t0) * 1e-9, [m for m in mods.split(",") if m]
    raise RuntimeError(f"probe gave no {PROBE_MARK} line (exit {res.returncode}): {res.stderr[-2000:]}")


def process_s(cmd: list[str]) -> float:
    """Wall seconds of a whole process, from spawn to reap; it must exit 0."""
    import subprocess

    cwd = _neutral_dir()
    t0 = time.perf_counter()
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=120, cwd=cwd)
    dt = time.perf_counter() - t0
    if res.returncode != 0:
        raise RuntimeError(f"{cmd} exited {res.returncode}: {res.stderr[-2000:]}")
    return dt


def _with_cpu(timer: Callable[[], float]) -> Callable[[], tuple[float, float]]:
    """A timer that also returns the child's CPU seconds (user + system)."""

    def run() -> tuple[float, float]:
        c0 = _children_cpu_s()
        wall = timer()
        return wall, _children_cpu_s() - c0

    return run


def cases(python: str) -> dict[str, Callable[[], tuple[float, float]]]:
    """Name -> zero-argument timer (wall s, child CPU s) for one interpreter."""
    return {
        "python -c pass": _with_cpu(lambda: process_s([python, "-c", "pass"])),
        "import numpy": _with_cpu(lambda: process_s([python, "-c", "import numpy"])),
        "bsc-qp run --help": _with_cpu(lambda: process_s([python, "-m", "bsc_qp", "run", "--help"])),
        "run doorway -> first tick": _with_cpu(lambda: first_tick_s(python, RUN_ARGS)[0]),
    }


def measure(batches: int, compare: str | None) -> dict[str, Any]:
    """Interleaved batches of every case (and of the --compare interpreter's cases)."""
    import platform
    import statistics

    Timer = Callable[[], tuple[float, float]]
    timers: dict[tuple[str, str], Timer] = {("after", k): f for k, f in cases(sys.executable).items()}
    if compare:
        timers.update({("before", k): f for k, f in cases(compare).items()})
    keys = list(timers)
    load_start = os.getloadavg()
    runs: dict[tuple[str, str], list[float]] = {k: [] for k in keys}
    cpu: dict[tuple[str, str], list[float]] = {k: [] for k in keys}
    for b in range(batches):
        order = keys[b % len(keys):] + keys[: b % len(keys)]
        for k in order:
            wall, cpu_s = timers[k]()
            runs[k].append(wall)
            cpu[k].append(cpu_s)
        print(f"batch {b + 1}/{batches}: " + "  ".join(f"{k[0]}:{k[1]} {runs[k][-1] * 1e3:.0f} ms" for k in keys),
              file=sys.stderr)
    quiet = min(range(batches), key=lambda i: sum(runs[k][i] for k in keys))
    _, mods_after = first_tick_s(sys.executable, RUN_ARGS)
    result: dict[str, Any] = {
        "what": "wall time of a new process [ms]; 'run doorway -> first tick' = spawn to the end of the first "
                "control tick of bsc-qp " + " ".join(RUN_ARGS) + "; cpu_median_ms = the child's user + system time",
        "machine": {"python": platform.python_version(), "cpus": os.cpu_count(), "platform": platform.platform(),
                    "loadavg_at_start": load_start, "loadavg_at_end": os.getloadavg()},
        "batches": batches,
        "quietest_batch": quiet + 1,
        "heavy_modules_at_first_tick": {"after": mods_after},
        "cases": {},
    }
    if compare:
        result["heavy_modules_at_first_tick"]["before"] = first_tick_s(compare, RUN_ARGS)[1]
    for (side, name), vals in runs.items():
        result["cases"].setdefault(side, {})[name] = {
            "median_ms": round(statistics.median(vals) * 1e3, 1),
            "quietest_batch_ms": round(vals[quiet] * 1e3, 1),
            "min_ms": round(min(vals) * 1e3, 1),
            "max_ms": round(max(vals) * 1e3, 1),
            "cpu_median_ms": round(statistics.median(cpu[(side, name)]) * 1e3, 1),
        }
    if compare:
        ratio = {}
        for name in cases(sys.executable):
            pairs = [a / b for a, b in zip(runs[("after", name)], runs[("before", name)], strict=True)]
            ratio[name] = round(statistics.median(pairs), 3)
        result["median_ratio_after_over_before"] = ratio
    return result


def plot(result: dict[str, Any], path: Path) -> None:
    """Horizontal bars of the medians, min-max whiskers, before and after side by side."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    sides = list(result["cases"])
    names = list(result["cases"][sides[0]])
    fig, ax = plt.subplots(figsize=(7.5, 0.9 + 0.55 * len(names) * len(sides)))
    h = 0.8 / len(sides)
    colors = {"after": "tab:green", "before": "tab:gray"}
    for j, side in enumerate(sides):
        c = result["cases"][side]
        ys = [i + (j - (len(sides) - 1) / 2) * h for i in range(len(names))]
        med = [c[n]["median_ms"] for n in names]
        err = [[c[n]["median_ms"] - c[n]["min_ms"] for n in names], [c[n]["max_ms"] - c[n]["median_ms"] for n in names]]
        ax.barh(ys, med, height=h * 0.9, xerr=err, color=colors.get(side, None), label=f"{side} (median)",
                capsize=3)
        ax.plot([c[n]["quietest_batch_ms"] for n in names], ys, "k|", ms=10, mew=2,
                label="quietest batch" if j == 0 else None)
        for y, n in zip(ys, names, strict=True):
            ax.text(c[n]["max_ms"] + 15, y, f"{c[n]['median_ms']:.0f} ms", va="center", fontsize=8)
    ax.axvline(500, color="tab:red", ls="--", lw=1, label="target 500 ms (first tick)")
    ax.set_yticks(range(len(names)), names)
    ax.invert_yaxis()
    ax.set_xlabel(f"wall time of a new process [ms]\nbars: median of {result['batches']} interleaved batches, "
                  "whiskers: min-max, |: the quietest batch")
    ax.legend(loc="upper right", fontsize=8)
    ax.set_title("bsc-qp start-up", fontsize=10)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main() -> int:
    if len(sys.argv) > 1 and sys.argv[1] == "--probe":
        return probe(sys.argv[2:])
    import argparse
    import json
    import shlex

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--batches", type=int, default=9, help="interleaved batches (each case once per batch)")
    ap.add_argument("--compare", default=None, metavar="PYTHON", help="second interpreter to time alongside")
    ap.add_argument("--out", type=Path, default=OUT / "startup.json", help="JSON result file")
    ap.add_argument("--plot", type=Path, default=None, help="bar chart PNG")
    ap.add_argument("--note", default=None, help="what the --compare interpreter holds, recorded in the result")
    args = ap.parse_args()
    if args.batches < 1:
        ap.error(f"--batches must be >= 1, got {args.batches}")
    command = "python benchmarks/bench_startup.py " + shlex.join(sys.argv[1:])
    result = {"command": command, **({"note": args.note} if args.note else {}), **measure(args.batches, args.compare)}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2) + "\n")
    for side, cs in result["cases"].items():
        for name, c in cs.items():
            print(f"{side:6s} {name:28s} median {c['median_ms']:7.1f} ms  quietest batch {c['quietest_batch_ms']:7.1f}"
                  f"  min-max {c['min_ms']:.0f}-{c['max_ms']:.0f}  cpu median {c['cpu_median_ms']:.0f} ms")
    print(f"heavy modules at the first tick: {result['heavy_modules_at_first_tick']}")
    if "median_ratio_after_over_before" in result:
        print(f"median ratio after/before: {result['median_ratio_after_over_before']}")
    print(f"written to {args.out}")
    if args.plot is not None:
        plot(result, args.plot)
        print(f"plot written to {args.plot}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
