"""The numpy oracles: the formulations the compiled kernels are tested against (pure, no rclpy).

None of this runs in the graph. The code that runs is
:func:`positioner_control.control.control_law.control_law_step` (each control period) and
:func:`positioner_control.estimation.pose_update.pose_update_step` (each sensor sample); the
tests hold them to these oracles and ``bench/`` times both side by side.

* :mod:`~positioner_control.reference.controller_oracle`: :class:`ControllerOracle`, the
  numpy control step (law, allocation, limiting, eq. 24);
* :mod:`~positioner_control.reference.sliding_oracle`: eq. 16-20 one function each;
* :mod:`~positioner_control.reference.allocation_oracle`: eq. 9 allocation and eq. 13 limiting;
* :mod:`~positioner_control.reference.estimator_oracle`: :class:`PoseEstimatorOracle`, the
  numpy pose estimator.
"""

from positioner_control.reference.allocation_oracle import (
    AllocationResult,
    allocate_currents,
    limit_currents,
)
from positioner_control.reference.controller_oracle import ControllerOracle
from positioner_control.reference.estimator_oracle import PoseEstimatorOracle
from positioner_control.reference.sliding_oracle import (
    boundary_layer_saturation,
    sliding_mode_acceleration,
    sliding_mode_control,
    sliding_surface,
    tracking_error,
)

__all__ = [
    'AllocationResult',
    'ControllerOracle',
    'PoseEstimatorOracle',
    'allocate_currents',
    'boundary_layer_saturation',
    'limit_currents',
    'sliding_mode_acceleration',
    'sliding_mode_control',
    'sliding_surface',
    'tracking_error',
]
