"""ROS bags of simulated episodes and replay of bags through the controller (needs the ``bag`` extra).

* :class:`~bsc_qp.bags.record.BagRecorder`: a ``run_episode`` observer writing ROS 2 MCAP or ROS 1 bags;
* :func:`~bsc_qp.bags.replay.replay_bag`: feeds a bag's operator, agent, odometry and scan topics through
  the shared-control node's tick logic (:class:`~bsc_qp.ros.loop.SharedControlLoop`) and reports what it
  would have commanded.

Imports ``rosbags`` only when used, so ``import bsc_qp.bags`` works without it.
"""

from .record import TOPICS, BagRecorder, bag_format

__all__ = ["BagRecorder", "TOPICS", "bag_format"]
