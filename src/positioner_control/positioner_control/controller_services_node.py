"""The controller node's services: adaptation reset / freeze / save / load and the calibration
check's excitation (``~/start_excitation``, docs/calibration.md).

ROS plumbing (a mixin of :class:`~positioner_control.controller_node.ControllerNode`, hence
named like a node module): each service converts its request, calls the controller core and
answers; the node owns the state the handlers read (the core, the last state, whether the
commands are applied).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from std_srvs.srv import SetBool, Trigger

from positioner_control.control.controller import Controller
from positioner_control.control.excitation import ExcitationConfig, excitation_currents
from positioner_control.errors import ControlError
from positioner_msgs.msg import PlatenState
from positioner_msgs.srv import LoadAdaptation, SaveAdaptation


class ControllerServices:
    """The controller's services (``~/reset_adaptation``, ``~/freeze_adaptation``,
    ``~/save_adaptation``, ``~/load_adaptation``, ``~/start_excitation``)."""

    _controller: Controller
    _applied: bool
    _dt_s: float
    _last_state: tuple[int, bool] | None
    _excitation: np.ndarray | None
    _excitation_from: int

    # provided by rclpy's Node
    create_service: Any
    get_logger: Any
    get_parameter: Any
    _param: Any

    def _create_services(self) -> None:
        self.create_service(Trigger, '~/reset_adaptation', self._on_reset)
        self.create_service(SetBool, '~/freeze_adaptation', self._on_freeze)
        self.create_service(SaveAdaptation, '~/save_adaptation', self._on_save)
        self.create_service(LoadAdaptation, '~/load_adaptation', self._on_load)
        self.create_service(Trigger, '~/start_excitation', self._on_start_excitation)

    def _on_start_excitation(
        self, _: Trigger.Request, response: Trigger.Response
    ) -> Trigger.Response:
        """Start the calibration check's excitation from the next state on (docs/calibration.md).

        Refused with the reason unless the platen hovers under control: a valid state, the
        commands applied (the driver ARMED), no excitation running. The message names the
        first and the number of samples, by ``sample_index``.
        """
        reason = ''
        if self._excitation is not None:
            reason = 'an excitation is running'
        elif not self._applied:
            reason = 'the commands are not applied (driver not ARMED): the platen is not hovering'
        elif self._last_state is None or not self._last_state[1]:
            reason = 'no valid state: the platen is not under control'
        if reason:
            response.success, response.message = False, f'excitation refused: {reason}'
            self.get_logger().warning(response.message)
            return response
        assert self._last_state is not None
        config = ExcitationConfig(
            duration_s=float(self._param('excitation_duration_s')),
            seed=int(self._param('excitation_seed')),
        )
        rows = excitation_currents(config, 1.0 / self._dt_s)
        self._excitation, self._excitation_from = rows, self._last_state[0] + 1
        response.success = True
        response.message = (
            f'excitation started: {len(rows)} samples from sample_index {self._excitation_from}'
        )
        self.get_logger().info(response.message)
        return response

    def _excitation_row(self, msg: PlatenState) -> np.ndarray | None:
        """The excitation's currents for this state; ends it after its last row, or early when
        the platen is no longer under control."""
        assert self._excitation is not None
        k = msg.sample_index - self._excitation_from
        if k < 0:
            return None
        if k < len(self._excitation) and self._applied and msg.valid:
            row: np.ndarray = self._excitation[k]
            return row
        if k >= len(self._excitation):
            self.get_logger().info(f'excitation done at sample_index {msg.sample_index}')
        else:
            self.get_logger().error(
                f'excitation stopped at sample_index {msg.sample_index}: the platen is no '
                'longer under control (commands not applied or state invalid)'
            )
        self._excitation = None
        return None

    def _on_reset(self, _: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        self._controller.reset()
        response.success, response.message = True, 'adaptive estimates reset to nominal'
        self.get_logger().info(response.message)
        return response

    def _on_freeze(self, request: SetBool.Request, response: SetBool.Response) -> SetBool.Response:
        self._controller.freeze(bool(request.data))
        response.success = True
        response.message = 'adaptation frozen' if request.data else 'adaptation released'
        return response

    def _file(self, path: str) -> Path:
        return Path(path or str(self.get_parameter('adaptation_path').value))

    def _on_save(
        self, request: SaveAdaptation.Request, response: SaveAdaptation.Response
    ) -> SaveAdaptation.Response:
        path = self._file(request.path)
        try:
            self._controller.save(path)
            response.success, response.message = True, f'saved to {path}'
        except (OSError, ControlError) as error:
            response.success, response.message = False, f'cannot save to {path}: {error}'
        return response

    def _on_load(
        self, request: LoadAdaptation.Request, response: LoadAdaptation.Response
    ) -> LoadAdaptation.Response:
        path = self._file(request.path)
        try:
            self._controller.load(path)
            response.success, response.message = True, f'loaded from {path}'
        except ControlError as error:
            response.success, response.message = False, str(error)
        return response
