"""The driver stage over real DDS: driver (sim backend, real time) + pose_estimator + controller
(ASMC) + trajectory, one process each, planned exactly as ``positioner run --stage driver``.

The platen takes off to the operating height (2 mm) and holds it; a SIGKILL of the controller
process lands it. Ground truth is ``/positioner/sim/true_state``, published by the driver from
its sim backend's plant: what the platen really does, independent of the estimator that is part
of the loop under test. The driver's state and applied coil power come from
``/positioner/driver/status``, its watchdog from ``/diagnostics``.

Rate and watchdog are the driver stage's defaults (``graph.DRIVER_RATE_HZ`` = 500 Hz,
``graph.DRIVER_WATCHDOG_S`` = 0.2 s), chosen from measurements on this 2-core machine
(docs/driver.md): at 1 kHz the three Python processes answer too few samples to hold the platen;
the 20-period watchdog itself is tested in test_safety.py / test_driver_sim.py.
"""

from __future__ import annotations

import os
import signal
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field

import numpy as np
import pytest

from positioner_bringup.graph import DRIVER_RATE_HZ, DRIVER_WATCHDOG_S, plan_graph
from positioner_bringup.graph_run import ProcessGraph
from positioner_description import load_stage

TRUTH_DECIMATION = 5
TAKEOFF_S = 1.0
SETTLE_S = 1.5
HOLD_WINDOW_S = 1.0
HOLD_TOLERANCE_M = 25e-6
"""Hold band about 2 mm (truth). Lockstep holds to ~1 um; in real time here the command stream
has gaps of tens of ms (the last currents held meanwhile) and measured holds stay within
~6 um. 25 um (the requirement is 50 um or better) still fails a loop that drifts or oscillates."""
LANDED_ABOVE_REST_M = 20e-6
LANDING_TIMEOUT_S = 3.0
"""Wall time from the kill to landed: watchdog 0.2 s + landing ramp 0.5 s + settling, with
slack for a loaded machine (the measured time is printed)."""


@dataclass
class Observer:
    """This process's rclpy node: records truth, driver status and diagnostics (wall stamped)."""

    truth: list[tuple[float, np.ndarray]] = field(default_factory=list)
    status: list[tuple[float, object]] = field(default_factory=list)
    diagnostics: list[tuple[float, dict[str, str]]] = field(default_factory=list)

    def __post_init__(self) -> None:
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.experimental import EventsExecutor
        from rclpy.qos import QoSProfile, ReliabilityPolicy

        from positioner_msgs.msg import DriverStatus, PlatenState

        rclpy.init()
        self.node = rclpy.create_node('driver_graph_observer')
        self.executor = EventsExecutor()
        self.executor.add_node(self.node)
        deep = QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE)
        self.node.create_subscription(
            PlatenState,
            '/positioner/sim/true_state',
            lambda m: self.truth.append((time.monotonic(), np.array(m.pose))),
            deep,
        )
        self.node.create_subscription(
            DriverStatus,
            '/positioner/driver/status',
            lambda m: self.status.append((time.monotonic(), m)),
            deep,
        )
        self.node.create_subscription(
            DiagnosticArray,
            '/diagnostics',
            lambda m: self.diagnostics.append(
                (time.monotonic(), {kv.key: kv.value for kv in m.status[0].values})
            ),
            deep,
        )

    def spin(self, seconds: float, until: Callable[[], bool] | None = None) -> None:
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline and not (until and until()):
            self.executor.spin_once(timeout_sec=0.01)

    def truth_since(self, t0: float) -> tuple[np.ndarray, np.ndarray]:
        rows = [(t, p) for t, p in self.truth if t >= t0]
        return np.array([t for t, _ in rows]), np.array([p for _, p in rows]).reshape(-1, 6)

    def close(self) -> None:
        import rclpy

        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown()


@dataclass
class HeldGraph:
    graph: ProcessGraph
    observer: Observer
    hold_t0: float
    hold_z_m: np.ndarray
    hold_status: list[object]
    hold_diagnostics: list[dict[str, str]]


@pytest.fixture(scope='module')
def held(tmp_path_factory: pytest.TempPathFactory) -> Iterator[HeldGraph]:
    """The graph up, the loop closed, the platen taken off to 2 mm and held for a while."""
    log_dir = tmp_path_factory.mktemp('driver_graph')
    plan = plan_graph(
        trajectory={
            'profile': 'takeoff',
            'params': f'{{"duration_s": {TAKEOFF_S}}}',
            'preset': '',
        },
        duration_s=60.0,
        bag_dir=log_dir / 'bag',
        log_dir=log_dir,
        stage='driver',
        clock='realtime',
        record=False,
        overrides={
            'driver': {
                'status_rate_hz': 100.0,
                'diagnostics_rate_hz': 2.0,
                'true_state_decimation': TRUTH_DECIMATION,
            },
        },
    )
    observer = Observer()
    graph = ProcessGraph(plan)
    try:
        graph.start()  # returns once the driver applies the controller's commands
        observer.spin(TAKEOFF_S + SETTLE_S)
        t0 = time.monotonic()
        observer.spin(HOLD_WINDOW_S)
        _, pose = observer.truth_since(t0)
        yield HeldGraph(
            graph,
            observer,
            t0,
            pose[:, 2],
            [m for t, m in observer.status if t >= t0],
            [d for t, d in observer.diagnostics if t >= t0],
        )
    finally:
        graph.stop()
        observer.close()
        for key, proc in graph.processes.items():
            print(f'\n----- {key} ({proc.log_path}) -----\n{proc.log_tail(15)}')


def test_driver_estimator_and_controller_hold_the_platen_at_2_mm(held: HeldGraph) -> None:
    from positioner_msgs.msg import DriverStatus

    z = held.hold_z_m
    expected = HOLD_WINDOW_S * DRIVER_RATE_HZ / TRUTH_DECIMATION
    assert z.size >= 0.5 * expected, f'{z.size} truth samples in the window'
    error = np.abs(z - load_stage().operating_pose[2])
    commands = {
        key: [d[key] for d in held.hold_diagnostics]
        for key in ('commands', 'command_gap_max_s', 'command_lag_max_periods')
    }
    rms_um = np.sqrt(np.mean(error**2)) * 1e6
    print(
        f'hold: max |z - 2 mm| {error.max() * 1e6:.1f} um, rms {rms_um:.1f}'
        f' um over {HOLD_WINDOW_S} s; driver period max '
        f'{max(s.period_max for s in held.hold_status) * 1e3:.2f} ms, overruns '
        f'{held.hold_status[-1].overruns}; per 0.5 s window: {commands}'
    )
    assert error.max() < HOLD_TOLERANCE_M
    assert all(s.state == DriverStatus.ARMED for s in held.hold_status)


def test_killing_the_controller_mid_flight_lands_the_platen_within_limits(
    held: HeldGraph,
) -> None:
    from positioner_msgs.msg import DriverStatus

    obs, stage = held.observer, load_stage()
    controller = held.graph.processes['controller']
    assert obs.status[-1][1].state == DriverStatus.ARMED, 'not holding before the kill'
    t_kill = time.monotonic()
    os.kill(controller.pid, signal.SIGKILL)
    rest_z = float(stage.travel_lower[2])
    obs.spin(
        LANDING_TIMEOUT_S + 1.0,
        until=lambda: bool(obs.status) and obs.status[-1][1].state == DriverStatus.DISARMED,
    )
    t, pose = obs.truth_since(t_kill)
    landed = np.flatnonzero(pose[:, 2] < rest_z + LANDED_ABOVE_REST_M)
    after = [(ts, m) for ts, m in obs.status if ts >= t_kill]
    states = [m.state for _, m in after]
    trip = [d for ts, d in obs.diagnostics if ts >= t_kill and d['watchdog_trips'] != '0']
    t_trip = next(ts for ts, m in after if m.state == DriverStatus.LANDING) - t_kill
    print(
        f'kill -> LANDING status {t_trip:.2f} s, DISARMED {after[-1][0] - t_kill:.2f} s; '
        f'-> landed (truth z < {LANDED_ABOVE_REST_M * 1e6:g} um above rest) in '
        f'{(t[landed[0]] - t_kill) if landed.size else float("nan"):.2f} s wall; states '
        f'{sorted(set(states))}; power after the kill max '
        f'{max(m.coil_power for _, m in after):.3f} W; diagnostics {trip[-1:] or "none"}'
    )
    # outputs within the limits all along (the applied power the driver reports)
    assert all(m.coil_power <= stage.coils.total_power_limit_w for _, m in after)
    # ARMED (last command held), then the landing ramp, then zero; never a fault
    first_landing = states.index(DriverStatus.LANDING)
    assert set(states[:first_landing]) <= {DriverStatus.ARMED}
    assert DriverStatus.FAULT not in states
    assert states[-1] == DriverStatus.DISARMED and after[-1][1].coil_power == 0.0
    # the watchdog tripped in the first period past its limit, once
    obs.spin(2.0, until=lambda: bool([d for ts, d in obs.diagnostics if ts > after[-1][0]]))
    last = obs.diagnostics[-1][1]
    assert last['watchdog_trips'] == '1'
    periods = held.graph.plan.parameters['driver']['watchdog_periods']
    assert periods == round(DRIVER_WATCHDOG_S * DRIVER_RATE_HZ)
    assert last['landing_reason'] == f'watchdog: no command for {periods} periods'
    # landed, and stays there
    assert landed.size, f'never landed: z min {pose[:, 2].min() * 1e6:.1f} um'
    assert t[landed[0]] - t_kill < LANDING_TIMEOUT_S
    assert np.all(pose[landed[0] :, 2] < rest_z + LANDED_ABOVE_REST_M)
