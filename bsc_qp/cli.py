"""The ``bsc-qp`` command line.

Sub-commands:

* ``bsc-qp run --scenario doorway --controller qp --delay 1.0 --drift 0.3 --seed 0 [--out run.json] [--plot run.png]``
  runs one episode and prints its metrics;
* ``bsc-qp demo [--out DIR]`` runs the doorway under 1 s delay and 0.3 rad/s
  drift with ``qp``, ``linear`` and ``manual``, prints a comparison table and
  writes one PNG per run plus an overlay into DIR (default ``demo_out/``);
* ``bsc-qp study ...`` / ``bsc-qp report ...`` when :mod:`bsc_qp.study` provides them.

Also runs as ``python -m bsc_qp``.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path

__all__ = ["main", "build_parser"]


def _seed(text: str) -> int:
    """argparse type of ``--seed``: an integer >= 0 (numpy's SeedSequence rejects negatives)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--seed must be an integer >= 0, got {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"--seed must be >= 0, got {value}")
    return value


def _add_study_stubs(sub: argparse._SubParsersAction, exc: ImportError) -> None:
    """``study`` / ``report`` that explain why the study package is unavailable (exit code 2)."""
    hint = f"needs the 'sim' extra: pip install -e '.[sim]' (import failed: {exc})"
    for name in ("study", "report"):
        # no option prefix: every argument (even "--x") is swallowed, the stub only prints the hint
        p = sub.add_parser(name, help=f"unavailable: {name} {hint}", add_help=False, prefix_chars="\0")
        p.add_argument("rest", nargs="*")
        p.set_defaults(func=lambda args, name=name: _fail(f"{name} {hint}"))


def _fail(message: str) -> int:
    print(f"error: {message}", file=sys.stderr)
    return 2


def _add_run(sub: argparse._SubParsersAction) -> None:
    from .bags.cli import bag_path
    from .sim.controllers import ALPHA_LAWS
    from .sim.disturbances import DRIFT_MODELS
    from .sim.runner import CONTROLLERS

    p = sub.add_parser("run", help="run one simulated episode and print its metrics")
    p.add_argument("--scenario", default="doorway", help="built-in name (doorway, construction, lab) or a JSON path")
    p.add_argument("--controller", default="qp", choices=CONTROLLERS)
    p.add_argument("--alpha", default=ALPHA_LAWS[0], choices=ALPHA_LAWS,
                   help="alpha law of a blending controller: enes-book (the paper's Eq. 2, default) or adaptive "
                        "(trust from persistent disagreement, latency-weighted, no cancellation standstill)")
    p.add_argument("--delay", type=float, default=0.0, help="fixed operator input latency [s]")
    p.add_argument("--delay-range", type=float, nargs=2, metavar=("MIN", "MAX"), default=None,
                   help="per-message uniform input latency [s] (replaces --delay)")
    p.add_argument("--jitter", type=float, default=0.0, help="extra uniform input latency [0, J] per message [s]")
    p.add_argument("--visual-delay", type=float, default=0.0, help="operator sees the world this late [s]")
    p.add_argument("--drift", type=float, default=0.0, help="paper's odometry drift [rad/s]")
    p.add_argument("--drift-model", choices=DRIFT_MODELS, default=DRIFT_MODELS[0],
                   help="how the odometry drifts: gyro-bias (dead reckoning with a biased gyro, default) "
                        "or frame-rotation (the odometry frame rotates about the start)")
    p.add_argument("--yaw-bias", type=float, default=0.0, help="published code's drift: operator yaw-rate bias [rad/s]")
    p.add_argument("--seed", type=_seed, default=0, help="seed of every random stream (integer >= 0)")
    p.add_argument("--control-hz", type=float, default=20.0)
    p.add_argument("--physics-hz", type=float, default=100.0)
    p.add_argument("--out", type=Path, default=None, help="write the episode record as JSON")
    p.add_argument("--plot", type=Path, default=None, help="write a plot of the episode (PNG)")
    p.add_argument("--bag", type=bag_path, default=None, help="write the episode as a ROS bag: FILE.mcap (ROS 2, MCAP) "
                   "or FILE.bag (ROS 1); needs the 'bag' extra")
    p.set_defaults(func=_cmd_run)


def _add_demo(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("demo", help="doorway with 1 s delay and 0.3 rad/s drift: qp vs linear vs manual")
    p.add_argument("--out", type=Path, default=Path("demo_out"), help="output directory (default demo_out/)")
    p.add_argument("--seed", type=_seed, default=0, help="seed of every random stream (integer >= 0)")
    p.set_defaults(func=_cmd_demo)


def build_parser() -> argparse.ArgumentParser:
    """The top-level parser (``run``, ``demo``, plus ``study``/``report`` when available)."""
    parser = argparse.ArgumentParser(prog="bsc-qp", description="Blended human-robot shared control as a per-tick QP.")
    sub = parser.add_subparsers(dest="command", required=True)
    _add_run(sub)
    _add_demo(sub)
    try:
        from .study import cli as study_cli
    except ImportError as exc:
        _add_study_stubs(sub, exc)
    else:
        study_cli.register(sub)
    from .ros.cli import register as register_ros

    register_ros(sub)  # ros1, ros2, replay-bag
    return parser


def _format_metrics(rec: object) -> str:
    m = rec.metrics  # type: ignore[attr-defined]
    lines = []
    for key, val in m.items():
        if isinstance(val, bool) or isinstance(val, int):
            lines.append(f"  {key:27s} {val}")
        else:
            lines.append(f"  {key:27s} {val:.4g}")
    return "\n".join(lines)


def _cmd_run(args: argparse.Namespace) -> int:
    from .sim.runner import Disturbance, run_episode

    dist = Disturbance(
        delay_s=args.delay,
        delay_range_s=tuple(args.delay_range) if args.delay_range else None,
        jitter_s=args.jitter,
        visual_delay_s=args.visual_delay,
        drift_rad_per_s=args.drift,
        drift_model=args.drift_model,
        yaw_bias_rad_per_s=args.yaw_bias,
    )
    from .bags.cli import episode_bag

    spec = args.controller if args.alpha == "enes-book" else f"{args.controller}:{args.alpha}"
    with episode_bag(args.bag, args.scenario, spec) as observers:
        rec = run_episode(args.scenario, spec, disturbance=dist, seed=args.seed,
                          control_hz=args.control_hz, physics_hz=args.physics_hz, observers=observers)
    print(f"scenario {rec.scenario}  controller {rec.controller}  seed {rec.seed}")
    print(f"delay {dist.delay_s:g} s  delay range {dist.delay_range_s}  jitter {dist.jitter_s:g} s  "
          f"visual delay {dist.visual_delay_s:g} s  drift {dist.drift_rad_per_s:g} rad/s  "
          f"yaw bias {dist.yaw_bias_rad_per_s:g} rad/s")
    print(_format_metrics(rec))
    if args.out is not None:
        rec.to_json(args.out)
        print(f"record written to {args.out}")
    if args.plot is not None:
        from .sim.plotting import plot_episode

        plot_episode(rec, args.plot)
        print(f"plot written to {args.plot}")
    if args.bag is not None:
        print(f"bag written to {args.bag}")
    return 0


def _cmd_demo(args: argparse.Namespace) -> int:
    from .sim.metrics import METRIC_NAMES
    from .sim.plotting import plot_episode, plot_overlay
    from .sim.runner import Disturbance, run_episode

    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    dist = Disturbance(delay_s=1.0, drift_rad_per_s=0.3)
    records = []
    for ctrl in ("qp", "linear", "manual"):
        rec = run_episode("doorway", ctrl, disturbance=dist, seed=args.seed)
        plot_episode(rec, out / f"doorway_{ctrl}.png")
        records.append(rec)
    plot_overlay(records, out / "doorway_overlay.png",
                 title="doorway, 1 s input delay, 0.3 rad/s odometry drift")
    keys = [k for k in METRIC_NAMES]
    short = {"robot_at_fault_collisions": "at_fault", "alpha_total_variation": "alpha_TV",
             "operator_deviation": "op_dev", "min_clearance_m": "min_clear_m", "fallback_count": "fallbacks"}
    header = f"{'controller':10s} " + " ".join(f"{short.get(k, k):>11s}" for k in keys)
    print("doorway, delay 1.0 s, drift 0.3 rad/s, seed", args.seed)
    print(header)
    for rec in records:
        cells = []
        for k in keys:
            v = rec.metrics[k]
            cells.append(f"{str(v):>11s}" if isinstance(v, (bool, int)) else f"{v:11.3f}")
        print(f"{rec.controller:10s} " + " ".join(cells))
    print(f"plots written to {out}/")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``bsc-qp``; returns the process exit code.

    User errors (bad configuration values, missing or malformed files) print one
    ``error: ...`` line to stderr and return 2, like argparse's own usage errors.
    """
    from .exceptions import BscQPError

    parser = build_parser()
    args = parser.parse_args(list(argv) if argv is not None else None)
    try:
        return int(args.func(args) or 0)
    except json.JSONDecodeError as exc:
        return _fail(f"invalid JSON: {exc}")
    except FileNotFoundError as exc:
        return _fail(f"file not found: {exc.filename or exc}")
    except (BscQPError, ValueError) as exc:
        return _fail(str(exc))


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
