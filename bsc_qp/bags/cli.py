"""Command-line pieces for bags: ``bsc-qp run --bag FILE`` and ``bsc-qp replay-bag FILE``."""

from __future__ import annotations

import argparse
import contextlib
import sys
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

__all__ = ["episode_bag", "add_replay_bag", "bag_path"]


def bag_path(text: str) -> Path:
    """argparse type of ``--bag``: a ``.mcap`` (ROS 2) or ``.bag`` (ROS 1) path."""
    from .record import bag_format

    try:
        bag_format(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    return Path(text)


@contextlib.contextmanager
def episode_bag(path: Path | None, scenario: str, controller: str = "qp") -> Iterator[list[Callable[[Any], None]]]:
    """Observers for ``run_episode``: a :class:`~bsc_qp.bags.record.BagRecorder` on ``path``, or none.

    The bag carries the scenario's robot and (for ``qp``, ``linear``, ``linear-angular``, which the node
    offers) the controller as node parameters, so ``replay-bag`` replays with the same settings.
    """
    if path is None:
        yield []
        return
    from ..sim.scenarios import load_scenario
    from .record import BagRecorder, bag_format

    bag_format(path)  # a wrong suffix fails before the episode runs
    scen = load_scenario(scenario)
    params: dict[str, Any] = {"robot": {"preset": scen.robot_preset, **dict(scen.robot_overrides)}}
    if controller in ("qp", "linear", "linear-angular"):
        params["controller"] = controller
    with BagRecorder(path, goal=(float(scen.goal[0]), float(scen.goal[1])), params=params) as bag:
        yield [bag]


def add_replay_bag(sub: argparse._SubParsersAction) -> None:
    """Register ``replay-bag``."""
    from .replay import REPLAY_TOPICS

    p = sub.add_parser("replay-bag", help="feed a bag's operator, agent, odometry and scan through the controller; "
                                          "CSV and plot of what it would have commanded")
    p.add_argument("bag", type=Path, help=".mcap file (ROS 2), .bag (ROS 1) or ROS 2 bag directory")
    for role, topic in REPLAY_TOPICS.items():
        p.add_argument(f"--{role.replace('_', '-')}-topic", default=topic,
                       help=f"{role} topic (default {topic}; '' = none)")
    p.add_argument("--config", type=Path, default=None,
                   help="node parameter YAML (controller, robot, alpha, timeouts; as for bsc-qp ros1)")
    p.add_argument("--rate-hz", type=float, default=None, help="tick rate [Hz] (default 20)")
    p.add_argument("--csv", type=Path, default=None, help="tick-by-tick CSV (default: BAG stem + .replay.csv)")
    p.add_argument("--plot", type=Path, default=None, help="plot PNG (default: BAG stem + .replay.png)")
    p.set_defaults(func=_cmd_replay)


def _cmd_replay(args: argparse.Namespace) -> int:
    from ..ros.params import ParameterError
    from .replay import REPLAY_TOPICS, plot_replay, replay_bag

    params: dict[str, Any] | None = None
    if args.config is not None:
        from ..ros.node import load_config_file

        params = load_config_file(args.config)
    topics = {role: getattr(args, f"{role}_topic") for role in REPLAY_TOPICS}
    try:
        res = replay_bag(args.bag, topics=topics, params=params, rate_hz=args.rate_hz)
    except (FileNotFoundError, ValueError, ParameterError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    stem = args.bag.with_suffix("") if args.bag.is_file() else args.bag
    csv_path = args.csv or Path(f"{stem}.replay.csv")
    plot_path = args.plot or Path(f"{stem}.replay.png")
    res.to_csv(csv_path)
    n = len(res.rows)
    fb = sum(1 for r in res.rows if r["fallback"])
    print(f"replayed {n} ticks from {args.bag}; messages: "
          + ", ".join(f"{role} {c}" for role, c in res.counts.items()))
    print(f"fallback on {fb} of {n} ticks; rejected messages: "
          + ", ".join(f"{k} {v}" for k, v in res.rejected.items()))
    print(f"CSV written to {csv_path}")
    try:
        plot_replay(res, plot_path, title=f"{args.bag.name} replayed through bsc_qp ({res.controller})")
    except ImportError as exc:
        print(f"no plot (matplotlib missing: {exc})")
    else:
        print(f"plot written to {plot_path}")
    return 0
