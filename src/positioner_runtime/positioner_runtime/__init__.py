"""positioner_runtime: the plumbing every positioner node shares.

Pure modules (no rclpy): :mod:`~positioner_runtime.parameter_spec` (one parameter row: name,
default, unit, range), :mod:`~positioner_runtime.scheduling` (SCHED_FIFO),
:mod:`~positioner_runtime.affinity` (CPU pinning), :mod:`~positioner_runtime.jit` (guarded
numba). ROS plumbing (named ``*_node.py``, they import rclpy):
:mod:`~positioner_runtime.parameter_node` (descriptors, declaration),
:mod:`~positioner_runtime.qos_node` (QoS profiles from the topic table, match events) and
:mod:`~positioner_runtime.ros_node` (the executor and the spin-until-shutdown loop).
"""
