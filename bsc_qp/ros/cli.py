"""Command-line pieces for ROS: ``bsc-qp ros1`` / ``ros2`` (the nodes), ``replay-bag`` (from :mod:`bsc_qp.bags`)."""

from __future__ import annotations

import argparse
from pathlib import Path

__all__ = ["register"]


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``ros1``, ``ros2`` and ``replay-bag`` to the ``bsc-qp`` sub-commands."""
    p = sub.add_parser("ros1", help="run the ROS 1 shared-control node (needs rospy)",
                       description="ROS 1 shared-control node. Extra arguments are ROS arguments: "
                                   "topic remaps (from:=to), private parameters (_name:=value), __name:=node.")
    p.add_argument("--config", type=Path, default=None,
                   help="YAML file of node parameters (private ROS parameters override it)")
    p.add_argument("--package-path", action="store_true",
                   help="print the directory to add to ROS_PACKAGE_PATH (rosrun/roslaunch package bsc_qp) and exit")
    p.add_argument("ros_args", nargs="*", help="ROS arguments, e.g. /scan:=/front/scan _rate_hz:=30")
    p.set_defaults(func=_cmd_ros1)
    p2 = sub.add_parser("ros2", help="run the shared-control node for ROS 2 over DDS (needs the 'ros2' extra)",
                        description="ROS 2 shared-control node speaking ROS 2's wire format over Cyclone DDS.")
    p2.add_argument("--config", type=Path, default=None, help="YAML file of node parameters")
    p2.add_argument("--domain", type=int, default=None, help="DDS domain id (default $ROS_DOMAIN_ID, else 0)")
    p2.set_defaults(func=_cmd_ros2)
    from ..bags.cli import add_replay_bag

    add_replay_bag(sub)


def _cmd_ros2(args: argparse.Namespace) -> int:
    from .node2 import run_dds_node

    return run_dds_node(args.config, args.domain)


def _cmd_ros1(args: argparse.Namespace) -> int:
    from .node import package_path, run_node

    if args.package_path:
        print(package_path())
        return 0
    return run_node(args.config, args.ros_args)
