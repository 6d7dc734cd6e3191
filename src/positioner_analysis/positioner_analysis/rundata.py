"""One recorded (or simulated) run as aligned numpy arrays: :class:`RunData`.

Everything is aligned to the platen state estimates (``/positioner/state``): row ``k`` of every
per-sample array belongs to state ``k``. Values that could not be matched are NaN. Times are
seconds relative to the first state's stamp (``t0_ns``).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

import numpy as np
import numpy.typing as npt

from positioner_description import AXIS_NAMES, COIL_NAMES

from .errors import AnalysisError, MissingDataError

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]
BoolArray = npt.NDArray[np.bool_]

AXES: tuple[str, ...] = AXIS_NAMES
AXIS_UNITS: tuple[str, ...] = ('m', 'm', 'm', 'rad', 'rad', 'rad')
COILS: tuple[str, ...] = COIL_NAMES
NO_INDEX = -1


@dataclass(frozen=True, eq=False)
class StreamTiming:
    """Stamps of one message stream, for loop timing and latency.

    Attributes
    ----------
    sample_index
        ``sample_index`` of each message (``NO_INDEX`` if unknown), shape ``(m,)``.
    stamp_s
        Header stamps [s] relative to the run's ``t0_ns``.
    receive_s
        Bag receive (log) times [s] relative to the run's ``t0_ns``; NaN if unknown.
    """

    sample_index: IntArray
    stamp_s: FloatArray
    receive_s: FloatArray

    def __post_init__(self) -> None:
        n = self.sample_index.shape
        if self.stamp_s.shape != n or self.receive_s.shape != n or len(n) != 1:
            raise AnalysisError(
                f'StreamTiming arrays must share one shape (m,), got '
                f'{n}, {self.stamp_s.shape}, {self.receive_s.shape}'
            )


def _float(
    values: npt.ArrayLike | None, shape: tuple[int, ...], what: str, fill: float = np.nan
) -> FloatArray:
    if values is None:
        return np.full(shape, fill)
    out = np.array(values, dtype=np.float64)
    if out.shape != shape:
        raise AnalysisError(f'{what} must have shape {shape}, got {out.shape}')
    return out


@dataclass(frozen=True, eq=False)
class RunData:
    """A run aligned to the state estimates; build with :meth:`from_arrays` or ``load_run``.

    Attributes
    ----------
    t_s
        State times [s] relative to ``t0_ns``, shape ``(n,)``, non-decreasing.
    pose, velocity
        Estimated pose [m, rad] and velocity [m/s, rad/s], ``(n, 6)``.
    valid
        Estimate validity, ``(n,)``.
    sample_index
        Sensor sample each state came from (``NO_INDEX`` if unknown), ``(n,)``.
    setpoint_pose, setpoint_velocity, setpoint_acceleration
        Setpoint interpolated at ``t_s`` (NaN outside the setpoint stream), ``(n, 6)``.
    setpoint_t_s, setpoint_path
        The raw setpoint stream (time-sorted): times ``(k,)`` and poses ``(k, 6)``.
    currents
        Commanded coil currents [A] answering each state's sample, ``(n, 8)``.
    truth_pose
        Simulator ground truth at each state's sample, ``(n, 6)``, or None.
    raw_pose
        The pose solved from each state's raw sensor sample alone (no filter; NaN where a
        sensor was not OK), ``(n, 6)``, or None (no sensor readings, or not solved).
    status
        ControllerStatus fields aligned to the states (floats; bools as 0/1), each
        ``(n,)`` or ``(n, k)``; empty if not recorded.
    sensors_timing, commands_timing
        Stamps of the sensor samples and the current commands, or None.
    controller, experiment
        Names ('' if unknown).
    notes
        What could not be loaded or aligned, one sentence each.
    t0_ns
        Absolute time [ns] of ``t_s = 0``.
    source
        Where the data came from (bag path or ``'arrays'``).
    clock
        ``'lockstep'`` (sim time, one sample per step: the sample period is exact),
        ``'realtime'``, or '' if unknown (from the bag's ``custom_data``).
    """

    t_s: FloatArray
    pose: FloatArray
    velocity: FloatArray
    valid: BoolArray
    sample_index: IntArray
    setpoint_pose: FloatArray
    setpoint_velocity: FloatArray
    setpoint_acceleration: FloatArray
    setpoint_t_s: FloatArray
    setpoint_path: FloatArray
    currents: FloatArray
    truth_pose: FloatArray | None = None
    raw_pose: FloatArray | None = None
    status: Mapping[str, FloatArray] = field(default_factory=lambda: MappingProxyType({}))
    sensors_timing: StreamTiming | None = None
    commands_timing: StreamTiming | None = None
    controller: str = ''
    experiment: str = ''
    notes: tuple[str, ...] = ()
    t0_ns: int = 0
    source: str = 'arrays'
    clock: str = ''

    def __post_init__(self) -> None:
        n = self.t_s.shape[0] if self.t_s.ndim == 1 else -1
        if n < 0:
            raise AnalysisError(f't_s must be one-dimensional, got shape {self.t_s.shape}')
        six = (n, 6)
        checks: list[tuple[str, Any, tuple[int, ...]]] = [
            ('pose', self.pose, six),
            ('velocity', self.velocity, six),
            ('valid', self.valid, (n,)),
            ('sample_index', self.sample_index, (n,)),
            ('setpoint_pose', self.setpoint_pose, six),
            ('setpoint_velocity', self.setpoint_velocity, six),
            ('setpoint_acceleration', self.setpoint_acceleration, six),
            ('currents', self.currents, (n, len(COILS))),
            ('setpoint_path', self.setpoint_path, (self.setpoint_t_s.shape[0], 6)),
        ]
        if self.truth_pose is not None:
            checks.append(('truth_pose', self.truth_pose, six))
        if self.raw_pose is not None:
            checks.append(('raw_pose', self.raw_pose, six))
        for name, value, shape in checks:
            if value.shape != shape:
                raise AnalysisError(f'RunData.{name} must have shape {shape}, got {value.shape}')
        for name, value in self.status.items():
            if value.shape[:1] != (n,):
                raise AnalysisError(
                    f'RunData.status[{name!r}] must have {n} rows, got shape {value.shape}'
                )
        if n > 1 and np.any(np.diff(self.t_s) < 0):
            raise AnalysisError('RunData.t_s must be non-decreasing; sort the states first')

    @property
    def n(self) -> int:
        """Number of states."""
        return int(self.t_s.shape[0])

    @property
    def has_truth(self) -> bool:
        """True if ground truth was recorded (simulated runs)."""
        return self.truth_pose is not None and bool(np.isfinite(self.truth_pose).any())

    @property
    def has_raw(self) -> bool:
        """True if a pose was solved from at least one raw sensor sample."""
        return self.raw_pose is not None and bool(np.isfinite(self.raw_pose).any())

    @property
    def has_currents(self) -> bool:
        """True if at least one state has matched coil currents."""
        return bool(np.isfinite(self.currents).all(axis=1).any())

    def error(self, source: str = 'estimate') -> FloatArray:
        """Tracking error pose - setpoint ``(n, 6)`` from the raw sensors, estimate or truth.

        Raises
        ------
        MissingDataError
            ``source='truth'`` without ground truth, ``'raw'`` without solved raw samples.
        """
        return self.actual(source) - self.setpoint_pose

    def actual(self, source: str = 'estimate') -> FloatArray:
        """The pose the metrics use: ``'raw'`` (solved per raw sensor sample), ``'estimate'``
        (the filtered estimate, NaN where invalid) or ``'truth'`` (the simulator's)."""
        if source == 'estimate':
            return np.where(self.valid[:, None], self.pose, np.nan)
        if source == 'raw':
            if self.raw_pose is None:
                raise MissingDataError('no pose solved from raw sensor samples in this run')
            return self.raw_pose
        if source == 'truth':
            if self.truth_pose is None:
                raise MissingDataError('no ground truth (/positioner/sim/true_state) in this run')
            return self.truth_pose
        raise AnalysisError(f"unknown source {source!r}; use 'raw', 'estimate' or 'truth'")

    @classmethod
    def from_arrays(
        cls,
        t_s: npt.ArrayLike,
        pose: npt.ArrayLike,
        setpoint_pose: npt.ArrayLike,
        *,
        velocity: npt.ArrayLike | None = None,
        valid: npt.ArrayLike | None = None,
        sample_index: npt.ArrayLike | None = None,
        setpoint_velocity: npt.ArrayLike | None = None,
        setpoint_acceleration: npt.ArrayLike | None = None,
        currents: npt.ArrayLike | None = None,
        truth_pose: npt.ArrayLike | None = None,
        raw_pose: npt.ArrayLike | None = None,
        status: Mapping[str, npt.ArrayLike] | None = None,
        controller: str = '',
        experiment: str = '',
        notes: tuple[str, ...] = (),
        clock: str = '',
    ) -> RunData:
        """Build a run from arrays already aligned to ``t_s`` (tests, batch simulations).

        The setpoint path is ``setpoint_pose`` itself; missing velocities are zero, missing
        validity is all True, missing currents are NaN.
        """
        t = np.array(t_s, dtype=np.float64)
        n = t.shape[0]
        sp = _float(setpoint_pose, (n, 6), 'setpoint_pose')
        index = (
            np.full(n, NO_INDEX, dtype=np.int64)
            if sample_index is None
            else np.array(sample_index, dtype=np.int64)
        )
        return cls(
            t_s=t,
            pose=_float(pose, (n, 6), 'pose'),
            velocity=_float(velocity, (n, 6), 'velocity', 0.0),
            valid=(np.ones(n, dtype=bool) if valid is None else np.array(valid, dtype=bool)),
            sample_index=index,
            setpoint_pose=sp,
            setpoint_velocity=_float(setpoint_velocity, (n, 6), 'setpoint_velocity', 0.0),
            setpoint_acceleration=_float(
                setpoint_acceleration, (n, 6), 'setpoint_acceleration', 0.0
            ),
            setpoint_t_s=t.copy(),
            setpoint_path=sp.copy(),
            currents=_float(currents, (n, len(COILS)), 'currents'),
            truth_pose=None if truth_pose is None else _float(truth_pose, (n, 6), 'truth_pose'),
            raw_pose=None if raw_pose is None else _float(raw_pose, (n, 6), 'raw_pose'),
            status=MappingProxyType(
                {k: np.array(v, dtype=np.float64) for k, v in (status or {}).items()}
            ),
            controller=controller,
            experiment=experiment,
            notes=notes,
            clock=clock,
        )
