"""Load a recorded run from a rosbag2 bag into :class:`RunData` (the only module reading bags).

Missing, empty, undecodable or differently-defined topics never raise: they become sentences
in :attr:`RunData.notes` saying what is missing and what can therefore not be computed.
Out-of-order stamps are sorted (and noted). Only a path that is not a bag at all raises.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np
import numpy.typing as npt

from positioner_bag import Bag, BagError, open_bag
from positioner_bag.arrays import STAMP_KEY, topic_to_arrays

from .alignment import Matched, interpolate_at, match_by_index, previous_at, time_order
from .errors import MissingDataError
from .rundata import COILS, NO_INDEX, RunData, StreamTiming

STATE_TOPIC = '/positioner/state'
TRUTH_TOPIC = '/positioner/sim/true_state'
SETPOINT_TOPIC = '/positioner/setpoint'
CURRENTS_TOPIC = '/positioner/coil_currents'
SENSORS_TOPIC = '/positioner/sensors'
STATUS_TOPIC = '/positioner/controller/status'

_HEADER = ('header.stamp.sec', 'header.stamp.nanosec')
STATUS_FIELDS: tuple[str, ...] = (
    'tracking_error',
    'sliding_surface',
    'wrench_command',
    'virtual_control',
    'saturated',
    'coil_saturated',
    'saturation_scale',
    'norm_a_hat',
    'norm_bd_hat',
    'norm_bu_hat',
    'norm_wc_hat',
    'adaptation_frozen',
    'coil_power',
    'setpoint_clamped',
)
FIELDS: dict[str, tuple[str, ...]] = {
    STATE_TOPIC: (*_HEADER, 'pose', 'velocity', 'valid', 'sample_index'),
    TRUTH_TOPIC: (*_HEADER, 'pose', 'sample_index'),
    SETPOINT_TOPIC: (*_HEADER, 'pose', 'velocity', 'acceleration'),
    CURRENTS_TOPIC: (*_HEADER, 'current', 'sample_index'),
    SENSORS_TOPIC: (*_HEADER, 'sample_index'),
    STATUS_TOPIC: (*_HEADER, 'sample_index', 'controller', *STATUS_FIELDS),
}
CONSEQUENCE: dict[str, str] = {
    STATE_TOPIC: 'no pose estimate, so no metric from the sensors can be computed',
    TRUTH_TOPIC: 'no ground truth, so no metric against the truth can be computed',
    SETPOINT_TOPIC: 'no setpoint, so no tracking or contour error can be computed',
    CURRENTS_TOPIC: 'no coil currents, so no power, current plot or command latency',
    SENSORS_TOPIC: 'no raw sensor samples, so no metric from the raw sensors (pose solved per '
    'sample); loop timing uses the state stamps instead',
    STATUS_TOPIC: 'no controller status, so no adaptive-estimate norms (saturation is taken '
    'from the currents)',
}

Arrays = dict[str, npt.NDArray[Any]]
RawPoseSolver = Callable[[npt.NDArray[np.float64], npt.NDArray[np.uint8]], npt.NDArray[np.float64]]
"""``poses (m, 6) = solver(distance (m, 6) [m], status (m, 6))``: the pose of each raw sensor
sample solved alone (NaN rows where it cannot be), e.g. ``positioner_control.estimation``'s
``raw_poses`` bound to a stage."""
RAW_FIELDS = (*_HEADER, 'sample_index', 'distance', 'status')


def _read_topic(bag: Bag, topic: str, notes: list[str]) -> Arrays | None:
    """Read one topic's fields, time-sorted by header stamp; None (and a note) if impossible."""
    if topic not in bag.topics:
        notes.append(f'{topic} is not in the bag: {CONSEQUENCE[topic]}.')
        return None
    try:
        data = topic_to_arrays(bag, topic, FIELDS[topic])
    except BagError as exc:
        notes.append(f'{topic} cannot be read ({exc}): {CONSEQUENCE[topic]}.')
        return None
    if data[STAMP_KEY].size == 0:
        notes.append(f'{topic} has no messages: {CONSEQUENCE[topic]}.')
        return None
    stamp = data.pop(_HEADER[0]).astype(np.int64) * 1_000_000_000 + data.pop(_HEADER[1])
    if not np.any(stamp):
        notes.append(f'{topic} has zero header stamps; its receive times are used instead.')
        stamp = data[STAMP_KEY].astype(np.int64)
    order, late = time_order(stamp)
    if late:
        notes.append(f'{topic}: {late} messages had out-of-order stamps; sorted by stamp.')
    out = {name: values[order] for name, values in data.items()}
    out['stamp'] = stamp[order]
    return out


def _seconds(ns: npt.NDArray[Any], t0_ns: int) -> npt.NDArray[np.float64]:
    return np.asarray((ns.astype(np.int64) - t0_ns) * 1e-9, dtype=np.float64)


def _has_indices(*arrays: Arrays | None) -> bool:
    return all(a is not None and 'sample_index' in a and np.any(a['sample_index']) for a in arrays)


def _align(
    topic: str,
    state: Arrays,
    t_s: npt.NDArray[np.float64],
    other: Arrays,
    t0_ns: int,
    values: npt.ArrayLike,
    notes: list[str],
    by_time: str,
) -> Matched:
    """Match ``other`` to the states by sample_index, else by time (``'interp'``/``'hold'``)."""
    if _has_indices(state, other):
        found = match_by_index(state['sample_index'], other['sample_index'], values)
        how = 'sample_index'
    else:
        pick = interpolate_at if by_time == 'interp' else previous_at
        found = pick(t_s, _seconds(other['stamp'], t0_ns), values)
        how = 'time (no sample_index)'
    if found.unmatched:
        notes.append(f'{topic}: {found.unmatched} of {t_s.size} states have no match by {how}.')
    if found.duplicates:
        notes.append(f'{topic}: {found.duplicates} repeated sample_index values ignored.')
    return found


def _timing(data: Arrays | None, t0_ns: int) -> StreamTiming | None:
    if data is None:
        return None
    index = data.get('sample_index', np.full(data['stamp'].size, NO_INDEX))
    return StreamTiming(
        np.asarray(index, dtype=np.int64),
        _seconds(data['stamp'], t0_ns),
        _seconds(data[STAMP_KEY], t0_ns),
    )


def _status(
    state: Arrays,
    t_s: npt.NDArray[np.float64],
    status: Arrays | None,
    t0_ns: int,
    notes: list[str],
) -> tuple[dict[str, npt.NDArray[np.float64]], str]:
    if status is None:
        return {}, ''
    names = Counter(str(c) for c in status['controller'])
    stacked = np.column_stack(
        [
            np.asarray(status[f], dtype=np.float64).reshape(status[f].shape[0], -1)
            for f in STATUS_FIELDS
        ]
    )
    found = _align(STATUS_TOPIC, state, t_s, status, t0_ns, stacked, notes, 'hold').values
    out: dict[str, npt.NDArray[np.float64]] = {}
    col = 0
    for name in STATUS_FIELDS:
        width = int(np.prod(status[name].shape[1:], dtype=np.int64))
        block = found[:, col : col + width]
        out[name] = block if status[name].ndim > 1 else block[:, 0]
        col += width
    return out, names.most_common(1)[0][0] if names else ''


def _raw_pose(
    bag: Bag,
    state: Arrays,
    t_s: npt.NDArray[np.float64],
    t0_ns: int,
    solver: RawPoseSolver,
    notes: list[str],
) -> npt.NDArray[np.float64] | None:
    """The pose solved from each state's raw sensor sample, aligned to the states, or None."""
    topic = SENSORS_TOPIC
    if topic not in bag.topics:
        return None  # _read_topic has noted the missing topic
    try:
        data = topic_to_arrays(bag, topic, RAW_FIELDS)
    except BagError as exc:
        notes.append(f'{topic}: its distances cannot be read ({exc}): no raw sensor metrics.')
        return None
    if data[STAMP_KEY].size == 0 or t_s.size == 0:
        return None
    stamp = data[_HEADER[0]].astype(np.int64) * 1_000_000_000 + data[_HEADER[1]]
    if not np.any(stamp):
        stamp = data[STAMP_KEY].astype(np.int64)
    order, _ = time_order(stamp)
    sensors = {'sample_index': data['sample_index'][order], 'stamp': stamp[order]}
    poses = solver(
        np.asarray(data['distance'][order], dtype=np.float64),
        np.asarray(data['status'][order], dtype=np.uint8),
    )
    found = _align(topic + ' (raw)', state, t_s, sensors, t0_ns, poses, notes, 'hold').values
    result: npt.NDArray[np.float64] = np.asarray(found, dtype=np.float64)
    return result


def load_run(
    bag_path: Path | str,
    experiment: str = '',
    controller: str = '',
    raw_solver: RawPoseSolver | None = None,
) -> RunData:
    """Load a run from a bag: states, setpoints, currents, truth, status, stamps, raw poses.

    Parameters
    ----------
    bag_path
        A rosbag2 directory, its ``metadata.yaml`` or one ``.mcap`` file.
    experiment, controller
        Override the names found in the bag (``custom_data`` / controller status).
    raw_solver
        Solves the raw sensor samples (``/positioner/sensors``) for the pose, one by one
        (:data:`RawPoseSolver`); None: no raw-sensor pose (``RunData.raw_pose`` is None).

    Returns
    -------
    RunData
        Aligned arrays; :attr:`RunData.notes` lists everything that was missing.

    Raises
    ------
    MissingDataError
        The path is not a readable bag.
    """
    try:
        bag = open_bag(bag_path)
    except BagError as exc:
        raise MissingDataError(f'cannot analyse {bag_path}: {exc}') from exc
    notes = [f'bag problem: {p}' for p in bag.problems]
    read = {topic: _read_topic(bag, topic, notes) for topic in FIELDS}
    notes.extend(f'bag problem: {p}' for p in bag.problems if f'bag problem: {p}' not in notes)
    state = read[STATE_TOPIC] or _empty_state()
    t0_ns = int(state['stamp'][0]) if state['stamp'].size else int(bag.start_ns or 0)
    t_s = _seconds(state['stamp'], t0_ns)
    n = t_s.size
    nan6 = np.full((n, 6), np.nan)
    sp, sp_t, sp_path = (nan6, nan6, nan6), np.zeros(0), np.zeros((0, 6))
    if (setpoint := read[SETPOINT_TOPIC]) is not None:
        sp_t, sp_path = _seconds(setpoint['stamp'], t0_ns), setpoint['pose'].astype(np.float64)
        found = interpolate_at(
            t_s,
            sp_t,
            np.hstack([setpoint['pose'], setpoint['velocity'], setpoint['acceleration']]),
        ).values
        sp = (found[:, :6], found[:, 6:12], found[:, 12:])
    currents = np.full((n, len(COILS)), np.nan)
    if (cur := read[CURRENTS_TOPIC]) is not None:
        currents = _align(
            CURRENTS_TOPIC, state, t_s, cur, t0_ns, cur['current'], notes, 'hold'
        ).values
    truth = None
    if (true := read[TRUTH_TOPIC]) is not None:
        truth = _align(TRUTH_TOPIC, state, t_s, true, t0_ns, true['pose'], notes, 'interp').values
    status, status_controller = _status(state, t_s, read[STATUS_TOPIC], t0_ns, notes)
    raw = None
    if raw_solver is not None:
        raw = _raw_pose(bag, state, t_s, t0_ns, raw_solver, notes)
    custom = bag.custom_data
    return RunData(
        t_s=t_s,
        pose=state['pose'].astype(np.float64),
        velocity=state['velocity'].astype(np.float64),
        valid=state['valid'].astype(bool),
        sample_index=state['sample_index'].astype(np.int64),
        setpoint_pose=sp[0],
        setpoint_velocity=sp[1],
        setpoint_acceleration=sp[2],
        setpoint_t_s=sp_t,
        setpoint_path=sp_path,
        currents=currents,
        truth_pose=truth,
        raw_pose=raw,
        status=MappingProxyType(status),
        sensors_timing=_timing(read[SENSORS_TOPIC] or read[STATE_TOPIC], t0_ns),
        commands_timing=_timing(cur, t0_ns),
        controller=controller or custom.get('controller', '') or status_controller,
        experiment=experiment or custom.get('experiment', ''),
        notes=tuple(notes),
        t0_ns=t0_ns,
        source=str(bag_path),
        clock=custom.get('clock', ''),
    )


def _empty_state() -> Arrays:
    return {
        'stamp': np.zeros(0, dtype=np.int64),
        STAMP_KEY: np.zeros(0, dtype=np.int64),
        'pose': np.zeros((0, 6)),
        'velocity': np.zeros((0, 6)),
        'valid': np.zeros(0, dtype=bool),
        'sample_index': np.zeros(0, dtype=np.int64),
    }
