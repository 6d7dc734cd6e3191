"""positioner_runtime: the plumbing every positioner node shares.

Pure modules (no rclpy): :mod:`~positioner_runtime.parameter_spec` (one parameter row: name,
default, unit, range), :mod:`~positioner_runtime.scheduling` (SCHED_FIFO),
:mod:`~positioner_runtime.affinity` (CPU pinning), :mod:`~positioner_runtime.jit` (guarded
numba). ROS plumbing (named ``*_node.py``, they import rclpy):
:mod:`~positioner_runtime.parameter_node` (descriptors, declaration),
:mod:`~positioner_runtime.qos_node` (QoS profiles from the topic table, match events),
:mod:`~positioner_runtime.executor_node` (the executor, the spin loops and the one
spin-until-shutdown of every node's ``main()``) and :mod:`~positioner_runtime.ros_node`
(the scheduling parameters' declaration; re-exports the other two).
"""
