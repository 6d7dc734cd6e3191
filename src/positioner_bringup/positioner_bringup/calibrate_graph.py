"""``positioner calibrate --stage sim|driver``: the calibration check through the real graph.

The runner's own plan and processes (:func:`positioner_bringup.experiment.prepare`, the
``hold`` profile at the operating pose, :class:`positioner_bringup.graph_run.ProcessGraph`):
the graph starts, the platen hovers, the controller's ``~/start_excitation`` is called (again
until it accepts: it refuses while the platen is not hovering under control, e.g. the driver
not ARMED), the recorder records ``/positioner/sensors`` and ``/positioner/coil_currents``
(the currents actually commanded), the graph stops once the excitation is over, and the
samples of the excitation (by ``sample_index``, from the service's answer) are fitted as
``--bag`` fits a bag.
"""

from __future__ import annotations

import argparse
import re
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from positioner_bringup.errors import BringupError

HOVER_S = {'sim': 1.0, 'driver': 4.0}
"""Time after the start (sim stage: levitated at the operating pose; driver: from the
closed loop on, the take-off included) before the excitation is asked for [s]."""
TAIL_S = 3.0
"""Run time past the hover and the excitation, for the excitation's late start [s]."""
SERVICE = '/controller/start_excitation'
STARTED = re.compile(r'(\d+) samples from sample_index (\d+)')
"""The controller's answer once it accepted (``ControllerNode._on_start_excitation``)."""


@dataclass
class GraphRecord:
    """The bag the graph recorded and the excitation's samples in it (by ``sample_index``)."""

    bag: Path
    first_sample: int
    samples: int
    note: str


class ExcitationTrigger:
    """Calls ``~/start_excitation`` from the runner's progress callback once the hover is due,
    again at each callback until the controller accepts."""

    def __init__(self, hover_s: float) -> None:
        import rclpy
        from rclpy.signals import SignalHandlerOptions
        from rclpy.utilities import ok
        from std_srvs.srv import Trigger

        if not ok():
            rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
        self._node: Any = rclpy.create_node('positioner_calibrate')
        self._client = self._node.create_client(Trigger, SERVICE)
        self._request = Trigger.Request()
        self.hover_s = hover_s
        self.answer = ''
        self.started: tuple[int, int] | None = None

    def progress(self, time_s: float, _duration_s: float) -> None:
        """The runner's progress callback: ask for the excitation once the hover is due."""
        import rclpy

        if self.started is not None or time_s < self.hover_s:
            return
        if not self._client.wait_for_service(timeout_sec=2.0):
            self.answer = f'{SERVICE} not available'
            return
        future: Any = self._client.call_async(self._request)
        deadline = time.monotonic() + 5.0
        while not future.done() and time.monotonic() < deadline:
            rclpy.spin_once(self._node, timeout_sec=0.05)
        if not future.done():
            self.answer = f'{SERVICE}: no answer within 5 s'
            return
        response: Any = future.result()
        self.answer = str(response.message)
        found = STARTED.search(self.answer)
        if response.success and found:
            self.started = (int(found.group(2)), int(found.group(1)))
            print(f'positioner calibrate: {self.answer} (t = {time_s:.2f} s)', flush=True)

    def close(self) -> None:
        """Destroy the node (the runner's monitor shuts the context down)."""
        self._node.destroy_node()


def record_on_graph(
    args: argparse.Namespace, gain: tuple[float, ...] | None, offset: tuple[float, ...] | None
) -> GraphRecord:
    """Run the graph of ``args`` (stage, clock, topology, backend), excite, record; the bag.

    Raises
    ------
    BringupError
        A node failed, the controller never accepted the excitation (its last answer), or the
        run ended before the excitation did.
    """
    from positioner_bringup.experiment import ExperimentRequest, prepare
    from positioner_bringup.graph import default_topology
    from positioner_bringup.graph_run import ProcessGraph
    from positioner_description import load_stage
    from positioner_sim import equilibrium_currents

    stage_kind: str = args.stage
    clock = args.clock or ('lockstep' if stage_kind == 'sim' else 'realtime')
    hover = HOVER_S[stage_kind]
    overrides: dict[str, dict[str, Any]] = {
        'controller': {
            'excitation_duration_s': float(args.duration),
            'excitation_seed': int(args.seed),
        }
    }
    if stage_kind == 'sim':
        stage = load_stage()
        pose = np.array(stage.operating_pose, dtype=np.float64)
        overrides['sim'] = {
            'initial_pose': [float(v) for v in pose],
            'initial_currents': [float(v) for v in equilibrium_currents(stage, pose)],
            'sensor_gain_error': list(gain or (0.0,) * 6),
            'sensor_offset_error_m': list(offset or (0.0,) * 6),
            'plant_profile': args.plant,
        }
    elif gain or offset:
        raise BringupError('--gain-error / --offset-error: the simulated stage only')
    request = ExperimentRequest(
        name='hold',
        controller='asmc',
        topology=args.topology or default_topology(clock, stage_kind),
        clock=clock,
        stage=stage_kind,
        duration_s=hover + float(args.duration) + TAIL_S,
        seed=int(args.seed),
        backend=args.backend,
        calibration_file=str(args.calibration or '') if stage_kind == 'driver' else '',
        overrides=overrides,
        runs_dir=args.runs_dir,
    )
    plan, _, run_dir = prepare(request)
    graph = ProcessGraph(plan)
    trigger = ExcitationTrigger(hover)
    try:
        graph.start()
        graph.run(trigger.progress)
    finally:
        trigger.close()
        graph.stop()
    if trigger.started is None:
        raise BringupError(
            f'the controller did not start the excitation: {trigger.answer or "not asked"} '
            f'(logs in {run_dir / "logs"})'
        )
    first, samples = trigger.started
    note = (
        f'{stage_kind} stage through the graph ({clock}, {request.topology}): '
        f'{args.duration:g} s excitation from sample_index {first}; bag {run_dir / "bag"}'
    )
    return GraphRecord(run_dir / 'bag', first, samples, note)
