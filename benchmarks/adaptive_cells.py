"""Per cell of the control benchmark: qp:adaptive against the fastest baseline with no robot-at-fault collision.

Reads ``control.json`` written by ``bench_control.py`` (median time per cell over its seeds); a baseline counts in a
cell when it had full success and no robot-at-fault collision there. Writes Markdown to ``--out``.

Usage::

    python benchmarks/adaptive_cells.py benchmarks/results/control.json --out docs/results/adaptive_cells.md
"""

from __future__ import annotations

import argparse
import json
from collections import defaultdict
from pathlib import Path

BASELINES = ("qp", "operator-cbf", "linear-stop", "linear", "linear-angular", "manual")


def table(summary: dict, candidate: str = "qp:adaptive") -> str:
    """The Markdown table and its tally."""
    by: dict[tuple, dict] = defaultdict(dict)
    for c in summary["cells"]:
        by[(c["scenario"], c["delay_s"], c["drift_rad_per_s"])][c["controller"]] = c
    lines = [
        "| scenario | delay [s] | drift [rad/s] | candidate time [s] (success, at-fault) | fastest zero-collision "
        "baseline | its time [s] | candidate - baseline [s] |",
        "|---|---|---|---|---|---|---|",
    ]
    tally = {"faster": 0, "equal": 0, "slower": 0}
    for key in sorted(by):
        cell = by[key]
        a = cell[candidate]
        ok = [(cell[b]["time_s_median"], b) for b in BASELINES if b in cell
              and cell[b]["robot_at_fault_collisions_mean"] == 0 and cell[b]["success_rate"] == 1.0]
        if not ok:
            ok = [(cell[b]["time_s_median"], b) for b in BASELINES if b in cell
                  and cell[b]["robot_at_fault_collisions_mean"] == 0]
        t, name = min(ok)
        diff = a["time_s_median"] - t
        tally["faster" if diff < -0.05 else "equal" if diff <= 0.05 else "slower"] += 1
        lines.append(f"| {key[0]} | {key[1]:g} | {key[2]:g} | {a['time_s_median']:.1f} ({a['success_rate']:.0%}, "
                     f"{a['robot_at_fault_collisions_mean']:.2f}) | {name} | {t:.1f} | {diff:+.1f} |")
    lines.append("")
    lines.append(f"{candidate} is faster in {tally['faster']}, equal (within 0.05 s) in {tally['equal']} and slower in "
                 f"{tally['slower']} of {len(by)} cells.")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("control_json", type=Path)
    p.add_argument("--candidate", default="qp:adaptive")
    p.add_argument("--out", type=Path, default=Path("out/benchmarks/adaptive_cells.md"))
    args = p.parse_args(argv)
    summary = json.loads(args.control_json.read_text())
    head = (f"# {args.candidate} against the fastest zero-collision baseline, per cell of the control benchmark\n\n"
            f"From `{args.control_json}` (median time per cell over its seeds; a baseline counts when it had full "
            "success and no robot-at-fault collision in that cell). `python benchmarks/adaptive_cells.py "
            f"{args.control_json} --out {args.out}`.\n\n")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(head + table(summary, args.candidate))
    print(args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
