"""The real-time path at 1 kHz: the loop host beside the 3-process topology, in one run.

``run()`` returns rows ``{'name', 'value', 'unit', 'target', 'note'}`` (``python -m bench
loop_host``). Each measurement is a real graph on Fast DDS with a private ``ROS_DOMAIN_ID``
(the runner's plan without the trajectory, :class:`positioner_bringup.graph_run.ProcessGraph`):
the stage (sim, or the driver with its sim backend), pose_estimator and controller, either in
the loop host (``composed``) or as three processes, the recorder, and an outside setpoint node
publishing the operating pose at 500 Hz (default QoS, unstamped); optionally a CPU hog (one
busy Python process per CPU, normal priority). The runner's real-time default puts the loop
under SCHED_FIFO 50 (an rtprio limit or root); the cases marked normal scheduling need nothing.

All figures come from the recorded bag, the same way for both topologies: a sample is
*answered* when a command with its ``sample_index`` is stamped less than one period after the
sample's own stamp (both wall clock), out of every index from the first command's to the last
sample's (a sample lost before the bag counts as not answered);
the latency is that stamp difference (p50 / p99); the hold error is the largest true x / y
deviation (``sim/true_state``) from the setpoint over the second half of the run, and the run
says whether the platen was kept (driver ARMED to the end,
or the sim's truth within 0.1 mm of the setpoint) or landed by the driver.

The tracking cases (:data:`TRACKING_CASES`) replace the hold by an outside node's own
trajectory: a plain rclpy node (default QoS, 500 Hz, stamped with its own clock, pose +
velocity + acceleration) publishing the paper's 1 mm 0.25 Hz y sine; the figure is the true x /
y RMS error against the recorded setpoints over the full-amplitude periods, and the part of the
y error that is a time lag of the reference. ``python -m bench.bench_loop_host tracking`` runs
only those.

Environment: ``BENCH_LOOP_S`` (wall seconds per measurement, default 10).
"""

from __future__ import annotations

import dataclasses
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

LOOP_S = float(os.environ.get('BENCH_LOOP_S', '10'))
RATE_HZ = 1000.0
SETPOINT_HZ = 500.0
STOP_LANDING_S = 1.5
"""The end of a driver-stage run in which a landing is the stop's, not a loss [s]."""
LOST_M = 1e-4
"""A true x / y deviation beyond this [m] counts as the platen lost."""

_SETPOINT_NODE = """
import sys, rclpy
from positioner_description import load_stage
from positioner_msgs.msg import Setpoint
rclpy.init()
node = rclpy.create_node('bench_setpoints')
pub = node.create_publisher(Setpoint, '/positioner/setpoint', 10)
msg = Setpoint()
msg.pose = [float(v) for v in load_stage().operating_pose]
node.create_timer(1.0 / float(sys.argv[1]), lambda: pub.publish(msg))
try:
    rclpy.spin(node)
except (KeyboardInterrupt, Exception):
    pass
"""

TRAJECTORY_AMPLITUDE_M = 1.0e-3
TRAJECTORY_FREQUENCY_HZ = 0.25
TRAJECTORY_FADE_S = 4.0
TRAJECTORY_FULL_S = 8.0
"""The outside node's own y sine (the paper's sec. 5.2 wave, two full periods): it holds the
operating pose, fades the 1 mm 0.25 Hz sine in over 4 s, runs 8 s at full amplitude (the metric
window), fades it out over 4 s and holds."""
TRAJECTORY_LEAD_S = 2.0
"""The outside node holds the operating pose this long [s] after its publisher is matched."""

_TRAJECTORY_NODE = """
import math, sys, time, rclpy
from positioner_description import load_stage
from positioner_msgs.msg import Setpoint
amplitude, frequency, fade, full, lead, rate = (float(v) for v in sys.argv[1:7])
rclpy.init()
node = rclpy.create_node('bench_own_trajectory')
pub = node.create_publisher(Setpoint, '/positioner/setpoint', 10)
pose = [float(v) for v in load_stage().operating_pose]
omega = 2.0 * math.pi * frequency
start = [None]


def envelope(t):
    # a quintic smoothstep in and out and its two time derivatives
    for edge, sign in ((0.0, 1.0), (fade + full, -1.0)):
        if edge <= t < edge + fade:
            u = (t - edge) / fade
            e = 10 * u**3 - 15 * u**4 + 6 * u**5
            de = (30 * u**2 - 60 * u**3 + 30 * u**4) / fade
            dde = (60 * u - 180 * u**2 + 120 * u**3) / fade**2
            return (e, de, dde) if sign > 0 else (1.0 - e, -de, -dde)
    return (1.0, 0.0, 0.0) if fade <= t < fade + full else (0.0, 0.0, 0.0)


def tick():
    if start[0] is None:
        if pub.get_subscription_count() == 0:
            return
        start[0] = time.monotonic() + lead
    t = time.monotonic() - start[0]
    e, de, dde = envelope(t) if t >= 0.0 else (0.0, 0.0, 0.0)
    s, c = math.sin(omega * t), math.cos(omega * t)
    msg = Setpoint()
    msg.header.stamp = node.get_clock().now().to_msg()
    msg.pose = list(pose)
    msg.pose[1] += amplitude * e * s
    msg.velocity = [0.0] * 6
    msg.velocity[1] = amplitude * (de * s + e * omega * c)
    msg.acceleration = [0.0] * 6
    msg.acceleration[1] = amplitude * (dde * s + 2 * de * omega * c - e * omega**2 * s)
    pub.publish(msg)


node.create_timer(1.0 / rate, tick)
try:
    rclpy.spin(node)
except (KeyboardInterrupt, Exception):
    pass
"""


def _stamp_ns(arrays: dict[str, Any]) -> Any:
    return arrays['header.stamp.sec'].astype(np.int64) * 1_000_000_000 + arrays[
        'header.stamp.nanosec'
    ].astype(np.int64)


def _figures(bag_dir: Path, stage: str, period_s: float) -> dict[str, Any]:
    """Answered fraction, latency p50 / p99 [ms], hold xy [um] and kept / landed, from the bag."""
    from positioner_bag.arrays import topic_to_arrays
    from positioner_bag.reader import open_bag
    from positioner_description import load_stage

    bag = open_bag(bag_dir)
    fields = ('header.stamp.sec', 'header.stamp.nanosec', 'sample_index')
    sensors = topic_to_arrays(bag, '/positioner/sensors', fields)
    currents = topic_to_arrays(bag, '/positioner/coil_currents', fields)
    sample_ns = dict(
        zip(sensors['sample_index'].tolist(), _stamp_ns(sensors).tolist(), strict=True)
    )
    latency = np.array(
        [
            (stamp - sample_ns[index]) * 1e-9
            for index, stamp in zip(
                currents['sample_index'].tolist(), _stamp_ns(currents).tolist(), strict=True
            )
            if index in sample_ns
        ]
    )
    first = int(currents['sample_index'].min()) if len(latency) else 0
    # every index from the first answered one to the last sample (a sample the loop dropped,
    # due while it was busy, has no command; one lost before the bag was not answered either)
    wanted = max(sample_ns) - first + 1 if sample_ns else 0
    answered = int(np.sum(latency <= period_s))
    out: dict[str, Any] = {
        'samples': wanted,
        'answered': answered / wanted if wanted else 0.0,
        'p50_ms': float(np.percentile(latency, 50) * 1e3) if len(latency) else float('nan'),
        'p99_ms': float(np.percentile(latency, 99) * 1e3) if len(latency) else float('nan'),
    }
    if '/positioner/sim/true_state' in bag.topics:
        truth = topic_to_arrays(bag, '/positioner/sim/true_state', ('pose',))['pose']
        target = np.array(load_stage().operating_pose)[:2]
        half = truth[len(truth) // 2 :, :2]
        error = float(np.abs(half - target).max()) if len(half) else float('nan')
        out['hold_xy_um'] = error * 1e6
        out['kept'] = bool(np.abs(truth[:, :2] - target).max() < LOST_M)
    if stage == 'driver' and '/positioner/driver/status' in bag.topics:
        status = topic_to_arrays(bag, '/positioner/driver/status', (*fields[:2], 'state'))
        # DriverStatus.LANDING before the run was stopped: the stop itself lands the platen
        # (the loop host's stop, or the watchdog of 3 processes) in its last STOP_LANDING_S
        end_ns = int(_stamp_ns(sensors).max()) if len(sensors['sample_index']) else 0
        early = _stamp_ns(status) < end_ns - int(STOP_LANDING_S * 1e9)
        out['landed'] = bool(np.any((status['state'] == 3) & early))
    return out


def _normal_scheduling(stage: str) -> dict[str, dict[str, Any]]:
    """Overrides that turn the real-time runs' SCHED_FIFO default off (normal scheduling)."""
    from positioner_runtime.scheduling import DDS_PRIORITY_PARAMETER, PRIORITY_PARAMETER

    off = {PRIORITY_PARAMETER: 0, DDS_PRIORITY_PARAMETER: 0}
    return {key: dict(off) for key in (stage, 'pose_estimator', 'controller')}


def _overrides(stage: str, fifo: bool, spin_wait: bool) -> dict[str, dict[str, Any]] | None:
    overrides = {} if fifo and not spin_wait else _normal_scheduling(stage)
    if spin_wait:
        overrides.setdefault(stage, {})['spin_wait'] = True
    return overrides or None


def _plan(
    root: Path,
    topology: str,
    stage: str,
    duration_s: float,
    overrides: dict[str, dict[str, Any]] | None,
) -> tuple[dict[str, str], Any]:
    """The environment (a private domain, LOCALHOST discovery; also set here) and the runner's
    real-time plan without its trajectory node, for one measurement in ``root``."""
    from positioner_bringup.graph import plan_graph

    env = dict(os.environ, ROS_DOMAIN_ID=str(170 + os.getpid() % 40))
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    os.environ.update(env)
    plan = plan_graph(
        trajectory={},
        duration_s=duration_s,
        bag_dir=root / 'bag',
        log_dir=root / 'logs',
        topology=topology,
        clock='realtime',
        stage=stage,
        rate_hz=RATE_HZ if stage == 'driver' else None,
        overrides=overrides,
    )
    return env, dataclasses.replace(plan, nodes=tuple(k for k in plan.nodes if k != 'trajectory'))


def measure(
    topology: str, stage: str, hog: bool, fifo: bool = True, spin_wait: bool = False
) -> dict[str, Any]:
    """One graph for :data:`LOOP_S` wall seconds; the figures of :func:`_figures`.

    ``fifo``: the runner's real-time default (SCHED_FIFO 50 on the loop and Fast DDS threads,
    ``graph.LOOP_PRIORITY``); False = normal scheduling, nothing that needs root.
    ``spin_wait``: the sim's loop polls to each deadline instead of sleeping (one CPU busy;
    normal scheduling, since a spinning SCHED_FIFO thread is refused).
    """
    from positioner_bringup.graph_run import ProcessGraph

    hogs: list[subprocess.Popen[bytes]] = []
    with tempfile.TemporaryDirectory(prefix='bench-loop-') as tmp:
        root = Path(tmp)
        env, plan = _plan(root, topology, stage, LOOP_S, _overrides(stage, fifo, spin_wait))
        setpoints = subprocess.Popen(
            [sys.executable, '-c', _SETPOINT_NODE, str(SETPOINT_HZ)],
            env=env,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        try:
            with ProcessGraph(plan) as graph:
                if hog:
                    hogs = [
                        subprocess.Popen([sys.executable, '-c', 'while True: pass'])
                        for _ in range(len(os.sched_getaffinity(0)))
                    ]
                if stage == 'driver':
                    time.sleep(LOOP_S)
                else:
                    graph.run()
        finally:
            for proc in [*hogs, setpoints]:
                proc.terminate()
                proc.wait(timeout=10.0)
        return _figures(root / 'bag', stage, 1.0 / RATE_HZ)


def _tracking_figures(bag_dir: Path) -> dict[str, Any]:
    """True x / y RMS [um] of the outside node's own y sine over its full-amplitude window.

    The reference at each true sample is the recorded setpoint (as the outside node stamped
    it) interpolated at the sample's stamp, so the figure includes what a user's node costs:
    its own timer jitter and the DDS transport, as the lab would see it.
    """
    from positioner_bag.arrays import topic_to_arrays
    from positioner_bag.reader import open_bag
    from positioner_description import load_stage

    bag = open_bag(bag_dir)
    stamps = ('header.stamp.sec', 'header.stamp.nanosec')
    setpoints = topic_to_arrays(bag, '/positioner/setpoint', (*stamps, 'pose', 'velocity'))
    truth = topic_to_arrays(bag, '/positioner/sim/true_state', (*stamps, 'pose'))
    set_s = _stamp_ns(setpoints) * 1e-9
    order = np.argsort(set_s)
    set_s, set_pose = set_s[order], setpoints['pose'][order]
    set_velocity = setpoints['velocity'][order]
    moving = np.flatnonzero(np.abs(set_pose[:, 1] - load_stage().operating_pose[1]) > 1e-9)
    if len(moving) == 0:
        raise RuntimeError("the outside node's sine never reached the bag")
    start = set_s[moving[0]]
    window = (start + TRAJECTORY_FADE_S, start + TRAJECTORY_FADE_S + TRAJECTORY_FULL_S)
    true_s = _stamp_ns(truth) * 1e-9
    inside = (true_s >= window[0]) & (true_s <= window[1])
    out: dict[str, Any] = {'samples': int(inside.sum())}
    for axis, name in ((0, 'x'), (1, 'y')):
        reference = np.interp(true_s[inside], set_s, set_pose[:, axis])
        error = truth['pose'][inside, axis] - reference
        out[f'{name}_rms_um'] = float(np.sqrt(np.mean(error**2)) * 1e6)
    # the part of the y error that is a time shift of the reference: error = -v lag + rest
    velocity = np.interp(true_s[inside], set_s, set_velocity[:, 1])
    error = truth['pose'][inside, 1] - np.interp(true_s[inside], set_s, set_pose[:, 1])
    lag_s = -float(np.dot(error, velocity) / np.dot(velocity, velocity))
    out['y_lag_ms'] = lag_s * 1e3
    out['y_rms_without_lag_um'] = float(np.sqrt(np.mean((error + velocity * lag_s) ** 2)) * 1e6)
    return out


def measure_trajectory(topology: str) -> dict[str, Any]:
    """The sim stage at 1 kHz real time tracking an outside node's own default-QoS y sine."""
    from positioner_bringup.graph_run import ProcessGraph

    duration_s = 6.0 + 2.0 * TRAJECTORY_FADE_S + TRAJECTORY_FULL_S + TRAJECTORY_LEAD_S
    with tempfile.TemporaryDirectory(prefix='bench-track-') as tmp:
        root = Path(tmp)
        env, plan = _plan(root, topology, 'sim', duration_s, None)
        args = (
            TRAJECTORY_AMPLITUDE_M,
            TRAJECTORY_FREQUENCY_HZ,
            TRAJECTORY_FADE_S,
            TRAJECTORY_FULL_S,
            TRAJECTORY_LEAD_S,
            SETPOINT_HZ,
        )
        with ProcessGraph(plan) as graph:
            node = subprocess.Popen(
                [sys.executable, '-c', _TRAJECTORY_NODE, *(repr(v) for v in args)],
                env=env,
                stdout=subprocess.DEVNULL,
                stderr=subprocess.DEVNULL,
            )
            try:
                graph.run()
            finally:
                node.terminate()
                node.wait(timeout=10.0)
        timing = _figures(root / 'bag', 'sim', 1.0 / RATE_HZ)
        return {
            **_tracking_figures(root / 'bag'),
            'answered': timing['answered'],
            'p99_ms': timing['p99_ms'],
        }


def _tracking_rows(label: str, r: dict[str, Any]) -> list[dict[str, Any]]:
    note = (
        f'{r["samples"]} samples of the full-amplitude window, {r["answered"] * 100:.1f} % '
        f'answered, p99 {r["p99_ms"]:.2f} ms; reference = the recorded outside setpoint at '
        f"each true sample's stamp; y lag {r['y_lag_ms']:.2f} ms"
    )
    return [
        {
            'name': f'{label}: {axis} RMS tracking error (true)',
            'value': r[f'{axis}_rms_um'],
            'unit': 'um',
            'target': '<= 5',
            'note': note,
        }
        for axis in ('x', 'y')
    ]


TRACKING_CASES = (
    ('outside y sine (default QoS, 500 Hz), loop host, sim, 1 kHz', 'composed'),
    ('outside y sine (default QoS, 500 Hz), 3 processes, sim, 1 kHz', 'processes'),
)
"""(row label, topology) of each tracking measurement: the runner's real-time defaults."""


def _rows(label: str, r: dict[str, Any]) -> list[dict[str, Any]]:
    kept = 'kept' if r.get('kept', True) and not r.get('landed') else 'landed or lost'
    if r.get('landed'):
        kept = 'landed by the driver'
    elif not r.get('kept', True):
        kept = 'LOST'
    note = f'{r["samples"]} samples; platen {kept}; machine shared and busy: noisy'
    rows = [
        {
            'name': f'{label}: samples answered in the period',
            'value': r['answered'] * 100.0,
            'unit': '%',
            'target': '>= 99.9',
            'note': note,
        },
        {
            'name': f'{label}: sample -> command latency p50',
            'value': r['p50_ms'],
            'unit': 'ms',
            'target': '',
            'note': 'command stamp - sample stamp (bag)',
        },
        {
            'name': f'{label}: sample -> command latency p99',
            'value': r['p99_ms'],
            'unit': 'ms',
            'target': '<= 0.5',
            'note': 'command stamp - sample stamp (bag)',
        },
    ]
    if 'hold_xy_um' in r:
        hold_note = 'max abs(xy - setpoint) of sim/true_state, second half of the run'
        if r.get('landed'):
            hold_note += ' (the driver landed the platen: its landed pose, not a hold)'
        rows.append(
            {
                'name': f'{label}: hold xy error (true)',
                'value': r['hold_xy_um'],
                'unit': 'um',
                'target': '<= 2',
                'note': hold_note,
            }
        )
    return rows


CASES = (
    ('loop host, sim, 1 kHz real time', 'composed', 'sim', False, True, False),
    ('loop host, sim, 1 kHz real time, normal scheduling', 'composed', 'sim', False, False, False),
    (
        'loop host, sim, 1 kHz real time, spin_wait (no root)',
        'composed',
        'sim',
        False,
        False,
        True,
    ),
    ('3 processes, sim, 1 kHz real time', 'processes', 'sim', False, True, False),
    ('loop host, driver (sim backend), 1 kHz', 'composed', 'driver', False, True, False),
    (
        'loop host, driver (sim backend), 1 kHz, normal scheduling',
        'composed',
        'driver',
        False,
        False,
        False,
    ),
    ('3 processes, driver (sim backend), 1 kHz', 'processes', 'driver', False, True, False),
    ('loop host, sim, 1 kHz, CPU hog', 'composed', 'sim', True, True, False),
    ('loop host, sim, 1 kHz, CPU hog, normal scheduling', 'composed', 'sim', True, False, False),
    ('loop host, sim, 1 kHz, CPU hog, spin_wait (no root)', 'composed', 'sim', True, False, True),
    ('loop host, driver (sim backend), 1 kHz, CPU hog', 'composed', 'driver', True, True, False),
    (
        'loop host, driver (sim backend), 1 kHz, CPU hog, normal scheduling',
        'composed',
        'driver',
        True,
        False,
        False,
    ),
)
"""(row label, topology, stage, hog, SCHED_FIFO, spin_wait) of every measurement, in table
order: the runner's real-time default (SCHED_FIFO 50, ``graph.LOOP_PRIORITY``; the machine must
allow it) unless the label says normal scheduling or spin_wait (the sim's loop polls to each
deadline at normal scheduling: nothing that needs root, one CPU kept busy)."""


def run() -> list[dict[str, Any]]:
    """Every case of :data:`CASES` with the recorder and a 500 Hz outside setpoint node."""
    rows: list[dict[str, Any]] = []
    for label, topology, stage, hog, fifo, spin_wait in CASES:
        try:
            rows += _rows(label, measure(topology, stage, hog, fifo, spin_wait))
        except Exception as error:  # noqa: BLE001 - one case failing leaves the others
            note = f'{type(error).__name__}: {error}'[:200]
            rows.append({'name': label, 'value': 'FAILED', 'unit': '', 'target': '', 'note': note})
    for label, topology in TRACKING_CASES:
        try:
            rows += _tracking_rows(label, measure_trajectory(topology))
        except Exception as error:  # noqa: BLE001 - one case failing leaves the others
            note = f'{type(error).__name__}: {error}'[:200]
            rows.append({'name': label, 'value': 'FAILED', 'unit': '', 'target': '', 'note': note})
    return rows


if __name__ == '__main__':
    only = sys.argv[1:]
    if only == ['tracking']:
        for label, topology in TRACKING_CASES:
            print(label, measure_trajectory(topology), flush=True)
        sys.exit(0)
    for label, topology, stage, hog, fifo, spin_wait in CASES:
        if not only or topology in only:
            print(label, measure(topology, stage, hog, fifo, spin_wait), flush=True)
