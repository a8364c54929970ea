"""Profile of a simulated episode: per-stage cost per tick and the top functions under cProfile.

Runs ``--episodes`` doorway episodes (qp, no disturbance, seeds 0..N-1, like ``bench_episode.py``)
twice: once plain, for the per-stage wall time per control tick from the episode's own timers
(``Episode.profile``), and once under ``cProfile`` for the functions with the most own time
(cProfile adds its own overhead per call, so its times are inflated and only the ranking matters).
Prints a Markdown section; ``--label`` names it (e.g. ``before`` / ``after``) so that
``benchmarks/results/episode_profile.md`` can hold both.

With ``--against DIR`` (another checkout, e.g. a worktree of the commit before a change) the stage
table is measured for both in interleaved passes (this checkout in-process, DIR in a subprocess with
``PYTHONPATH=DIR``), and each side reports its quietest pass (least disturbed by other processes on a
shared machine) with the spread over passes, and the ratio of the quietest totals.

Usage::

    python benchmarks/profile_episode.py [--episodes 5] [--top 25] [--label after] [--against DIR --passes 5]
"""

from __future__ import annotations

import argparse
import cProfile
import io
import json
import os
import pstats
import statistics
import subprocess
import sys
import time
from pathlib import Path

from bsc_qp.sim.runner import run_episode

STAGES = ("dwa", "controller", "scanner", "operator", "physics", "other")


def stage_table(episodes: int, scenario: str, controller: str, repeats: int = 3) -> tuple[dict[str, float], float]:
    """Per-stage us/tick of the quietest of ``repeats`` passes over the episodes (the least total) and the
    median realtime factor over all episodes."""
    passes = [one_pass(episodes, scenario, controller) for _ in range(repeats)]
    best = min(passes, key=lambda r: sum(r[0].values()))
    return best[0], statistics.median(x for r in passes for x in r[1])


def use_cpu_clock() -> None:
    """Make the episode's stage timers read this thread's CPU time instead of the wall clock.

    On a machine shared with other jobs a process waits for a core while others run; its CPU time does not
    count those waits (it still counts the slow-down from sharing caches and cores' hyperthreads). Only the
    timers of ``bsc_qp.sim.episode`` are redirected (its module-level ``time`` name).
    """
    import types

    from bsc_qp.sim import episode

    episode.time = types.SimpleNamespace(perf_counter=time.thread_time)  # type: ignore[assignment]


def one_pass(episodes: int, scenario: str, controller: str, cpu: bool = False) -> tuple[dict[str, float], list[float]]:
    """Per-stage us/tick over one pass of the episodes (seeds 0..N-1) and each episode's realtime factor
    (``cpu``: stage timers and realtime factor on the thread's CPU time, see :func:`use_cpu_clock`)."""
    if cpu:
        use_cpu_clock()
    clock = time.thread_time if cpu else time.perf_counter
    total = dict.fromkeys((*STAGES, "ticks"), 0.0)
    rtf = []
    for seed in range(episodes):
        prof: dict[str, float] = {}
        t0 = clock()
        rec = run_episode(scenario, controller, seed=seed, record_series=False, profile=prof)
        rtf.append(rec.metrics["time_s"] / (clock() - t0))
        for k in total:
            total[k] += prof[k]
    return {k: total[k] / total["ticks"] * 1e6 for k in STAGES}, rtf


def _other_pass(checkout: Path, episodes: int, scenario: str, controller: str,
                cpu: bool = False) -> tuple[dict[str, float], list[float]]:
    """:func:`one_pass` run on another checkout, in a subprocess."""
    code = (f"import json, sys; sys.path.insert(0, {str(Path(__file__).resolve().parent)!r}); "
            f"from profile_episode import one_pass; print(json.dumps(one_pass({episodes}, {scenario!r}, "
            f"{controller!r}, {cpu!r})))")
    env = dict(os.environ, PYTHONPATH=str(checkout))
    out = subprocess.run([sys.executable, "-c", code], cwd=checkout, env=env, capture_output=True, text=True,
                         check=True)
    stages, rtf = json.loads(out.stdout.strip().splitlines()[-1])
    return stages, rtf


def compare(against: Path, passes: int, episodes: int, scenario: str, controller: str, cpu: bool = False,
            plot: Path | None = None) -> str:
    """Interleaved passes here and on ``against``: the quietest pass of each, spreads and ratios (Markdown);
    with ``plot``, the per-stage bars of both quietest passes as a PNG there."""
    _other_pass(against, 1, scenario, controller)  # warm-up of the other side's caches (bytecode)
    here: list[tuple[dict[str, float], list[float]]] = []
    there: list[tuple[dict[str, float], list[float]]] = []
    for _ in range(passes):
        there.append(_other_pass(against, episodes, scenario, controller, cpu))
        here.append(one_pass(episodes, scenario, controller, cpu))

    def quiet(rows: list) -> tuple[dict[str, float], float, float, float]:
        totals = [sum(r[0].values()) for r in rows]
        best = rows[totals.index(min(totals))][0]
        return best, min(totals), max(totals), statistics.median(x for r in rows for x in r[1])

    b, b_lo, b_hi, b_rtf = quiet(there)
    a, a_lo, a_hi, a_rtf = quiet(here)
    what = "CPU time of the episode's thread" if cpu else "wall time"
    lines = [f"Interleaved: {passes} passes of {episodes} episodes on each side, {what}; quietest pass shown "
             f"(spread of the per-tick total over passes in brackets); realtime factors of the ticks alone.", "",
             "| stage | before [us/tick] | after [us/tick] | after / before |", "|---|---|---|---|"]
    lines += [f"| {k} | {b[k]:.0f} | {a[k]:.0f} | {a[k] / b[k]:.2f} |" for k in STAGES]
    lines += [f"| **total** | **{b_lo:.0f}** ({b_lo:.0f}-{b_hi:.0f}) | **{a_lo:.0f}** ({a_lo:.0f}-{a_hi:.0f}) | "
              f"**{a_lo / b_lo:.2f}** |",
              f"| realtime factor of the quietest pass | {50000.0 / b_lo:.0f}x | {50000.0 / a_lo:.0f}x | "
              f"{b_lo / a_lo:.2f}x faster |",
              f"| median realtime factor, all episodes (set-up included) | {b_rtf:.0f}x | {a_rtf:.0f}x | |", ""]
    if plot is not None:
        plot_stages(b, a, plot, "CPU time" if cpu else "wall time", f"{scenario} / {controller}")
    return "\n".join(lines)


def plot_stages(before: dict[str, float], after: dict[str, float], path: Path, clock: str, title: str) -> None:
    """Stacked per-stage cost per tick [us], before and after, as a PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7.0, 2.6))
    colours = plt.get_cmap("tab10").colors
    for row, stages in enumerate((after, before)):
        left = 0.0
        for i, k in enumerate(STAGES):
            ax.barh(row, stages[k], left=left, color=colours[i], label=k if row == 0 else None)
            if stages[k] > 40:
                ax.text(left + stages[k] / 2, row, f"{stages[k]:.0f}", ha="center", va="center", fontsize=8)
            left += stages[k]
        ax.text(left + 8, row, f"{left:.0f} us = {50000.0 / left:.0f}x", va="center", fontsize=9)
    ax.set_yticks([0, 1], ["after", "before"])
    ax.set_xlabel(f"{clock} per 20 Hz control tick [us] (quietest interleaved pass)")
    ax.set_xlim(0, 1.25 * sum(before.values()))
    ax.set_title(f"Episode tick by stage, {title}", fontsize=10)
    ax.legend(ncol=6, fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.35), frameon=False)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)


def top_functions(episodes: int, scenario: str, controller: str, top: int) -> str:
    """cProfile's top functions by own time over the episodes, as text."""
    pr = cProfile.Profile()
    pr.enable()
    for seed in range(episodes):
        run_episode(scenario, controller, seed=seed, record_series=False)
    pr.disable()
    out = io.StringIO()
    st = pstats.Stats(pr, stream=out)
    st.sort_stats("tottime").print_stats(top)
    lines = [ln for ln in out.getvalue().splitlines() if ln.strip()]
    start = next(i for i, ln in enumerate(lines) if ln.lstrip().startswith("ncalls"))
    head = [ln for ln in lines[:start] if "function calls" in ln]
    return "\n".join(head + lines[start:]).replace(str(__file__).rsplit("/benchmarks/", 1)[0] + "/", "")


def main(argv: list[str] | None = None) -> str:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=5)
    ap.add_argument("--scenario", default="doorway")
    ap.add_argument("--controller", default="qp")
    ap.add_argument("--top", type=int, default=25)
    ap.add_argument("--label", default="now")
    ap.add_argument("--against", type=Path, help="another checkout to compare with, in interleaved passes")
    ap.add_argument("--passes", type=int, default=5)
    ap.add_argument("--cpu", action="store_true", help="time the stages on CPU time (shared, loaded machines)")
    ap.add_argument("--plot", type=Path, help="with --against: write the per-stage bars as a PNG here")
    args = ap.parse_args(argv)
    run_episode(args.scenario, args.controller, seed=10_000, record_series=False)  # warm-up
    if args.against is not None:
        out = compare(args.against, args.passes, args.episodes, args.scenario, args.controller, args.cpu, args.plot)
        print(out)
        return out
    stages, rtf = stage_table(args.episodes, args.scenario, args.controller)
    text = [f"## {args.label}: {args.scenario} / {args.controller}, {args.episodes} episodes", "",
            f"Realtime factor (median over episodes x 3 passes): **{rtf:.1f}x**", "",
            "| stage | us / tick |", "|---|---|"]
    text += [f"| {k} | {v:.0f} |" for k, v in stages.items()]
    text += [f"| **total** | **{sum(stages.values()):.0f}** |", "",
             f"cProfile, top {args.top} functions by own time (times inflated by cProfile's per-call overhead):", "",
             "```", top_functions(args.episodes, args.scenario, args.controller, args.top), "```", ""]
    out = "\n".join(text)
    print(out)
    return out


if __name__ == "__main__":
    main()
