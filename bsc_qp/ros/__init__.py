"""ROS adapters for bsc_qp (optional): the ROS 1 shared-control node and plain message conversions.

* :mod:`bsc_qp.ros.convert`: ROS message <-> bsc_qp types, plain functions (no ROS import);
* :mod:`bsc_qp.ros.params`: the node's parameters, validated at start (no ROS import);
* :mod:`bsc_qp.ros.loop`: the node's tick logic - latest inputs, watchdog, controller (no ROS import);
* :mod:`bsc_qp.ros.node`: the rospy node (``bsc-qp ros1``); imports rospy only when run.

The core (``bsc_qp`` outside this package, ``sim`` and ``study``) never imports this package.
"""
