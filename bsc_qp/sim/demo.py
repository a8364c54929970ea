"""What ``bsc-qp demo`` shows: the doorway under the paper's delay and drift, the recommended recipe first.

The demo runs :data:`DEMO_CONTROLLERS` in order on :data:`DEMO_SCENARIO` with :data:`DEMO_DISTURBANCE`
and prints :func:`format_demo`: one row of metrics per controller, then one reading per controller
(worded from its own metrics, never typed in), then what the columns mean.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from ..recipes import BLENDING
from .metrics import METRIC_NAMES

__all__ = ["DEMO_CONTROLLERS", "DEMO_DISTURBANCE", "DEMO_LEGEND", "DEMO_SCENARIO", "format_demo", "reading"]

#: The demo's controllers in the order shown, each with what it stands for. The first is the recipe the
#: project recommends, ``qp+estimator`` (bsc_qp.recipes): the paper's law as the QP's reference on the drift
#: estimator's corrected pose. The ablation of issue 16 (benchmarks/results/ablation_aids/) credits the estimator
#: with the whole gain of the shipped ``adaptive`` (``qp:adaptive+deflection+estimator``).
DEMO_CONTROLLERS: tuple[tuple[str, str], ...] = (
    ("qp+estimator", "recommended: the paper's law as the QP's reference, on the drift estimator's corrected pose"),
    ("qp", "the paper's law (Enes-Book, Eq. 2) as the QP's reference"),
    ("linear", "the paper's linear blend of the two commands, clipped"),
    ("manual", "the operator alone, no shared control"),
)

#: The demo's scenario (the paper's validation study: a doorway traversal).
DEMO_SCENARIO: str = "doorway"

#: The demo's disturbance: 1 s input delay and 0.3 rad/s odometry drift, the middle of the paper's
#: validation study conditions (Table I: delay 0.5 / 1 / 2 s, drift 0.1 / 0.3 / 0.5 rad/s).
DEMO_DISTURBANCE: Mapping[str, float] = {"delay_s": 1.0, "drift_rad_per_s": 0.3}

#: What the demo table's columns mean (printed under it).
DEMO_LEGEND = """\
columns: success = finished before the time limit; time_s, distance_m = time and path length to the finish;
  collisions / at_fault = contact onsets / those where the robot drove into the contact;
  person_hits = contact onsets where a person walked into the robot (a head-on contact counts in both);
  min_clear_m = smallest gap between the footprint and any surface [m];
  r_min_clr_m / p_min_clr_m = the same while the robot / a person closed in (0.3 = never nearer) [m];
  r_close_s / p_close_s = time closer than 0.05 m while the robot / a person closed in [s];
  mean_alpha = mean agent authority (0 = operator only, 1 = agent only);
  alpha_TV = total variation of alpha (sum of |alpha change| per tick: how often authority moved);
  op_dev = mean gap between the command the operator sent and what the controller received
           (normalised by the robot's limits; latency and the yaw bias make it > 0);
  fallbacks = ticks on which the controller braked instead of blending: for manual these are the
              first {delay:g} s ({ticks} ticks at 20 Hz), before the delayed operator's first command arrives;
  stalled_s = longest stretch in which the robot stayed within 0.1 m for 3 s windows;
  cmd_stall_s = the same while the operator kept commanding >= 0.1 m/s (a stall the operator did not ask for)."""

#: Column heads of the demo table: every metric name fits the 11-character column.
_SHORT = {"robot_at_fault_collisions": "at_fault", "person_approaching_collisions": "person_hits",
          "min_clearance_m": "min_clear_m", "robot_approaching_min_clearance_m": "r_min_clr_m",
          "person_approaching_min_clearance_m": "p_min_clr_m", "robot_approaching_close_s": "r_close_s",
          "person_approaching_close_s": "p_close_s", "alpha_total_variation": "alpha_TV",
          "operator_deviation": "op_dev", "fallback_count": "fallbacks", "commanded_stall_s": "cmd_stall_s"}


def reading(spec: str, role: str, metrics: Mapping[str, Any]) -> str:
    """One line saying what a controller did in the demo, worded from its metrics.

    A stall of the paper's alpha law (a blending controller without ``:adaptive``) points to the README,
    which says why it happens.
    """
    if metrics["success"]:
        outcome = f"reached the goal in {metrics['time_s']:.1f} s ({metrics['distance_m']:.1f} m)"
    else:
        outcome = f"did not reach the goal within {metrics['time_s']:.0f} s"
    faults = int(metrics["robot_at_fault_collisions"])
    contact = "no contact it drove into" if faults == 0 else f"{faults} contact(s) it drove into"
    stall = float(metrics["stalled_s"])
    if stall <= 0.0:
        still = "never stood still"
    else:
        asked = float(metrics["commanded_stall_s"])
        still = f"stood still for {stall:.1f} s" + (f" ({asked:.1f} s of it while the operator drove on)"
                                                     if asked > 0 else "")
        if ":" not in spec and spec in BLENDING:
            still += "; README: why the paper's law stalls"
    return f"{spec}: {role}; {outcome}, {contact}, {still}."


def format_demo(records: Sequence[Any], seed: int) -> str:
    """The demo's text: header, the metrics table, one reading per controller, the legend.

    Args:
        records: Episode records of :data:`DEMO_CONTROLLERS`, in order.
        seed: The seed they ran with.
    """
    roles = dict(DEMO_CONTROLLERS)
    delay = DEMO_DISTURBANCE["delay_s"]
    lines = [f"{DEMO_SCENARIO}, delay {delay:g} s, drift {DEMO_DISTURBANCE['drift_rad_per_s']:g} rad/s, seed {seed}",
             f"{'controller':12s} " + " ".join(f"{_SHORT.get(k, k):>11s}" for k in METRIC_NAMES)]
    for rec in records:
        cells = [f"{str(v):>11s}" if isinstance(v, (bool, int)) else f"{v:11.3f}"
                 for v in (rec.metrics[k] for k in METRIC_NAMES)]
        lines.append(f"{rec.controller:12s} " + " ".join(cells))
    lines.append("readings:")
    lines += [f"  {reading(rec.controller, roles.get(rec.controller, ''), rec.metrics)}" for rec in records]
    lines.append(DEMO_LEGEND.format(delay=delay, ticks=round(delay * 20)))
    return "\n".join(lines)
