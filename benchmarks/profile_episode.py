"""Profile of a simulated episode: per-stage cost per tick and the top functions under cProfile.

Runs ``--episodes`` doorway episodes (qp, no disturbance, seeds 0..N-1, like ``bench_episode.py``)
twice: once plain, for the per-stage wall time per control tick from the episode's own timers
(``Episode.profile``), and once under ``cProfile`` for the functions with the most own time
(cProfile adds its own overhead per call, so its times are inflated and only the ranking matters).
Prints a Markdown section; ``--label`` names it (e.g. ``before`` / ``after``) so that
``benchmarks/results/episode_profile.md`` can hold both.

Usage::

    python benchmarks/profile_episode.py [--episodes 5] [--top 25] [--label after]
"""

from __future__ import annotations

import argparse
import cProfile
import io
import pstats
import statistics
import time

from bsc_qp.sim.runner import run_episode

STAGES = ("dwa", "controller", "scanner", "operator", "physics", "other")


def stage_table(episodes: int, scenario: str, controller: str, repeats: int = 3) -> tuple[dict[str, float], float]:
    """Per-stage us/tick (median over ``repeats`` passes over the episodes) and the median realtime factor."""
    per: dict[str, list[float]] = {k: [] for k in STAGES}
    rtf: list[float] = []
    for _ in range(repeats):
        total = dict.fromkeys((*STAGES, "ticks"), 0.0)
        for seed in range(episodes):
            prof: dict[str, float] = {}
            t0 = time.perf_counter()
            rec = run_episode(scenario, controller, seed=seed, record_series=False, profile=prof)
            rtf.append(rec.metrics["time_s"] / (time.perf_counter() - t0))
            for k in total:
                total[k] += prof[k]
        for k in STAGES:
            per[k].append(total[k] / total["ticks"] * 1e6)
    return {k: statistics.median(v) for k, v in per.items()}, statistics.median(rtf)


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
    args = ap.parse_args(argv)
    run_episode(args.scenario, args.controller, seed=10_000, record_series=False)  # warm-up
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
