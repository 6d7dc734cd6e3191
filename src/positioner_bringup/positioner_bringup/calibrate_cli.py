"""``positioner calibrate``: the sensor calibration check, on the simulated stage or a bag.

Without ``--bag`` it runs the check's excitation on the simulated stage in lockstep
(:mod:`positioner_bringup.calibration_run`; ``--gain-error`` / ``--offset-error`` give the
simulated sensors a calibration error); with ``--bag`` it fits a recorded excitation (the
``/positioner/sensors`` readings and the ``/positioner/coil_currents`` commands answering
them). It prints each sensor's gain and offset with their standard deviations and names the
suspect sensors; ``--write`` corrects the suspects in the driver calibration file
``--calibration`` and keeps the old file beside it.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import numpy as np

from positioner_bringup.calibration_run import (
    ExcitationConfig,
    ExcitationRecord,
    check_at_hover,
    hover_sim_config,
    input_delay_s,
    linear_plant,
    run_excitation,
)
from positioner_bringup.errors import BringupError
from positioner_control.errors import ControlError
from positioner_description import AXIS_NAMES, load_stage
from positioner_description.topics import COIL_CURRENTS, SENSORS
from positioner_driver.calibration import load_calibration
from positioner_driver.calibration_check import CheckConfig, CheckResult
from positioner_driver.calibration_update import corrected_calibration, write_calibration
from positioner_driver.errors import DriverError
from positioner_sim.errors import SimError

FloatArray = Any


def _sensor_values(text: str, names: tuple[str, ...], what: str) -> tuple[float, ...]:
    """``s6=0.05`` (or ``5=0.05``, sensor index 0..5) into six values."""
    values = [0.0] * len(names)
    for item in text.split(','):
        name, sep, value = item.partition('=')
        if not sep:
            raise BringupError(f'{what}: expected NAME=VALUE (e.g. s6=0.05), got {item!r}')
        name = name.strip()
        index = names.index(name) if name in names else -1
        if index < 0 and name.isdigit() and int(name) < len(names):
            index = int(name)
        if index < 0:
            raise BringupError(f'{what}: unknown sensor {name!r}; sensors are {names}')
        try:
            values[index] = float(value)
        except ValueError as error:
            raise BringupError(f'{what}: {name}: expected a number, got {value!r}') from error
    return tuple(values)


def add_calibrate_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``positioner calibrate``."""
    parser.add_argument('--bag', type=Path, help='fit this recorded excitation (default: sim)')
    parser.add_argument(
        '--stage',
        choices=('sim', 'driver'),
        default=None,
        help='run the check through the graph on this stage (default: the batch sim loop)',
    )
    parser.add_argument(
        '--clock',
        choices=('lockstep', 'realtime'),
        default=None,
        help='--stage: the clock (default lockstep on sim, realtime on driver)',
    )
    parser.add_argument(
        '--topology', choices=('processes', 'composed'), default=None, help='--stage: topology'
    )
    parser.add_argument('--backend', default='sim', help='--stage driver: the DAQ backend')
    parser.add_argument('--runs-dir', type=Path, default=Path('runs'), help='--stage: runs')
    parser.add_argument(
        '--calibration',
        type=Path,
        help='driver calibration file to correct with --write (YAML, docs/driver.md)',
    )
    parser.add_argument(
        '--write', action='store_true', help='correct the suspects in --calibration (backup)'
    )
    parser.add_argument(
        '--gain-error', default='', help='sim: sensor gain errors, e.g. s6=0.05 [1]'
    )
    parser.add_argument(
        '--offset-error', default='', help='sim: sensor offset errors, e.g. s3=20e-6 [m]'
    )
    parser.add_argument('--seed', type=int, default=0, help='sim: noise and excitation seed')
    parser.add_argument(
        '--plant', default='lab', choices=('lab', 'ideal'), help='sim: plant profile'
    )
    parser.add_argument(
        '--duration', type=float, default=ExcitationConfig().duration_s, help='excitation [s]'
    )
    parser.add_argument(
        '--record', type=Path, help='sim: also write the excitation as a bag (for --bag)'
    )
    parser.add_argument(
        '--input-delay',
        type=float,
        default=None,
        help='bag: command -> force delay [s] (default: one period + half a period)',
    )


def run_calibrate(args: argparse.Namespace) -> int:
    """Run the check; print the table; write the corrected calibration on request."""
    if args.write and args.calibration is None:
        raise BringupError('--write needs --calibration FILE (the driver calibration to correct)')
    try:
        calibration = load_calibration(args.calibration) if args.calibration else None
        stage = load_stage()
        if calibration is not None:
            calibration.validate_for_stage(stage)
        names = tuple(s.name for s in stage.sensors)
        plant = linear_plant(stage)
        if args.stage is not None and args.bag is not None:
            raise BringupError('--stage runs and records the check; --bag fits a recorded one')
        if args.stage is not None:
            result, note = _check_on_graph(args, plant, names)
        elif args.bag is None:
            result, note = _check_on_sim(args, stage, plant, names)
        else:
            result, note = _check_on_bag(args, plant, names)
    except (ControlError, DriverError, SimError) as error:
        raise BringupError(str(error)) from error
    print(note)
    print(format_result(result))
    print(f'suspect sensors: {", ".join(result.suspects) or "none"}')
    close = yaw_pair_note(result)
    if close:
        print(close)
    if args.write:
        assert calibration is not None and args.calibration is not None
        if not result.suspects:
            print(f'{args.calibration}: unchanged (no suspect sensor)')
            return 0
        fixed = corrected_calibration(calibration, result, plant.readings_m)
        header = (
            f'corrected by positioner calibrate: {", ".join(result.suspects)} '
            f'(gain, offset fitted to the dynamics; docs/calibration.md)'
        )
        try:
            backup = write_calibration(args.calibration, fixed, header)
        except DriverError as error:
            raise BringupError(str(error)) from error
        print(f'wrote {args.calibration} (old file kept as {backup})')
    return 0


def _check_on_sim(
    args: argparse.Namespace, stage: Any, plant: Any, names: tuple[str, ...]
) -> tuple[CheckResult, str]:
    gain = _sensor_values(args.gain_error, names, '--gain-error') if args.gain_error else None
    offset = (
        _sensor_values(args.offset_error, names, '--offset-error') if args.offset_error else None
    )
    sim_config = hover_sim_config(
        stage,
        seed=args.seed,
        gain_error=gain or (0.0,) * 6,
        offset_error_m=offset or (0.0,) * 6,
        plant_profile=args.plant,
    )
    excitation = ExcitationConfig(duration_s=float(args.duration), seed=args.seed)
    record = run_excitation(stage, sim_config, excitation)
    if args.record is not None:
        write_record_bag(args.record, record)
    config = CheckConfig(rate_hz=sim_config.rate_hz, input_delay_s=input_delay_s(sim_config))
    result = check_at_hover(stage, plant, names, record.distances_m, record.currents_a, config)
    span = ', '.join(
        f'{axis} {value * 1e6:.0f} {unit}'
        for axis, value, unit in zip(
            AXIS_NAMES, record.excursion, ('um',) * 3 + ('urad',) * 3, strict=True
        )
    )
    note = (
        f'simulated stage ({args.plant} plant, seed {args.seed}): {excitation.duration_s:g} s '
        f'excitation, coil currents up to {np.abs(record.currents_a).max():.3f} A, excursion '
        f'{span}' + (f'; recorded to {args.record}' if args.record is not None else '')
    )
    return result, note


def _check_on_graph(
    args: argparse.Namespace, plant: Any, names: tuple[str, ...]
) -> tuple[CheckResult, str]:
    from positioner_bringup.calibrate_graph import record_on_graph

    gain = _sensor_values(args.gain_error, names, '--gain-error') if args.gain_error else None
    offset = (
        _sensor_values(args.offset_error, names, '--offset-error') if args.offset_error else None
    )
    record = record_on_graph(args, gain, offset)
    window = (record.first_sample, record.first_sample + record.samples)
    result, note = _check_on_bag(args, plant, names, record.bag, window)
    return result, f'{record.note}\n{note}'


def _check_on_bag(
    args: argparse.Namespace,
    plant: Any,
    names: tuple[str, ...],
    bag: Path | None = None,
    window: tuple[int, int] | None = None,
) -> tuple[CheckResult, str]:
    """Fit ``bag`` (default ``--bag``); ``window``: only its samples [first, end) by index."""
    from positioner_bag.arrays import topic_to_arrays
    from positioner_bag.errors import BagError

    bag = bag or args.bag
    try:
        sensors = topic_to_arrays(
            bag,
            SENSORS.name,
            ('distance', 'sample_index', 'header.stamp.sec', 'header.stamp.nanosec'),
        )
        coils = topic_to_arrays(bag, COIL_CURRENTS.name, ('current', 'sample_index'))
    except BagError as error:
        raise BringupError(f'{bag}: {error}') from error
    distances, currents, period, filled = _aligned(sensors, coils, bag, window)
    if window is not None and len(distances) < MIN_RECORDED * (window[1] - window[0]):
        raise BringupError(
            f"{bag}: {len(distances)} of the excitation's {window[1] - window[0]} samples "
            'recorded unbroken (the run ended early, or samples were lost)'
        )
    rate = 1.0 / period
    delay = 1.5 * period if args.input_delay is None else float(args.input_delay)
    config = CheckConfig(rate_hz=rate, input_delay_s=delay)
    result = check_at_hover(load_stage(), plant, names, distances, currents, config)
    note = f'{bag}: {len(distances)} samples at {rate:g} Hz' + (
        f' ({filled} missing, interpolated)' if filled else ''
    )
    return result, note


MIN_RECORDED = 0.9
"""Share of the excitation's samples a graph run's bag must hold in one stretch [1]."""
MAX_FILLED_GAP_S = 0.025
"""Longest run of samples missing from a bag (lost by the recorder in real time, or overruns)
that the fit bridges, by linear interpolation in ``sample_index`` (half a telegraph level, a
fifth of the fit filter's 8 Hz period); a longer gap breaks the record [s]."""


def _aligned(
    sensors: dict[str, Any],
    coils: dict[str, Any],
    bag: Path,
    window: tuple[int, int] | None = None,
) -> tuple[FloatArray, FloatArray, float, int]:
    """Readings and the commands answering them, over the longest stretch without a gap of
    more than :data:`MAX_FILLED_GAP_S` (within the ``sample_index`` range ``window``
    [first, end) when given), the shorter gaps filled; the period and the samples filled."""
    s_index = np.asarray(sensors['sample_index'], dtype=np.int64)
    c_index = np.asarray(coils['sample_index'], dtype=np.int64)
    common, s_at, c_at = np.intersect1d(s_index, c_index, return_indices=True)
    if window is not None:
        inside = (common >= window[0]) & (common < window[1])
        common, s_at, c_at = common[inside], s_at[inside], c_at[inside]
    if len(common) < 2:
        raise BringupError(f'{bag}: no sample has both sensor readings and coil currents')
    # the samples' own stamps (sim time in lockstep), not the recorder's log time
    stamps = (
        np.asarray(sensors['header.stamp.sec'], dtype=np.float64)
        + np.asarray(sensors['header.stamp.nanosec'], dtype=np.float64) * 1e-9
    )[s_at]
    period = float(np.median(np.diff(stamps) / np.diff(common)))
    if not period > 0.0:
        raise BringupError(f'{bag}: cannot tell the sample period from the sensor stamps')
    gap = max(0, int(MAX_FILLED_GAP_S / period))
    breaks = np.flatnonzero(np.diff(common) > 1 + gap)
    starts = np.concatenate([[0], breaks + 1])
    ends = np.concatenate([breaks + 1, [len(common)]])
    longest = int(np.argmax(common[ends - 1] - common[starts]))
    keep = slice(int(starts[longest]), int(ends[longest]))
    kept = common[keep].astype(np.float64)
    full = np.arange(kept[0], kept[-1] + 1.0)
    distances = np.asarray(sensors['distance'], dtype=np.float64)[s_at[keep]]
    currents = np.asarray(coils['current'], dtype=np.float64)[c_at[keep]]
    filled = len(full) - len(kept)
    if filled:
        distances = np.stack([np.interp(full, kept, d) for d in distances.T], axis=1)
        currents = np.stack([np.interp(full, kept, c) for c in currents.T], axis=1)
    return distances, currents, period, filled


def format_result(result: CheckResult) -> str:
    """The per-sensor table: each sensor fitted alone, gain and offset (at the operating
    distance) with 1-sigma, the share of the residual its fit leaves, the verdict."""
    lines = [
        '| sensor (fitted alone) | gain | +- | offset [um] | +- [um] | residual left | verdict |',
        '|---|---|---|---|---|---|---|',
    ]
    for s in result.sensors:
        verdict = 'SUSPECT' if s.suspect else 'ok'
        lines.append(
            f'| {s.name} | {s.gain:.4f} | {s.gain_sigma:.4f} | {s.offset_m * 1e6:+.2f} | '
            f'{s.offset_sigma_m * 1e6:.2f} | {s.residual_left:.4f} | {verdict} |'
        )
    return '\n'.join(lines)


YAW_PAIR = ('s4', 's5')
"""The lateral sensors whose opposite offsets are a yaw, which the dynamics barely see."""
YAW_MARGIN = 0.05
"""Relative residual margin below which the verdict between s4 and s5 is called close."""


def yaw_pair_note(result: CheckResult) -> str:
    """A note when s4 or s5 is the suspect and the other's fit leaves nearly as little."""
    fits = {s.name: s for s in result.sensors}
    if not set(YAW_PAIR) <= set(fits) or not set(result.suspects) & set(YAW_PAIR):
        return ''
    named = fits[result.suspects[0]]
    other = fits[YAW_PAIR[1] if named.name == YAW_PAIR[0] else YAW_PAIR[0]]
    margin = (other.residual_left - named.residual_left) / max(1.0 - named.residual_left, 1e-12)
    if margin >= YAW_MARGIN:
        return ''
    return (
        f'note: the fit of {other.name} alone leaves nearly as little residual '
        f'({other.residual_left:.4f} against {named.residual_left:.4f}): offsets of s4 and s5 '
        'differ by a yaw, which the dynamics barely see; confirm with another --seed'
    )


def write_record_bag(path: Path, record: ExcitationRecord) -> None:
    """The record as a bag: each sample's readings and the command answering it, on the
    topics and in the messages the driver and controller use (log time = sample time)."""
    from positioner_bag.errors import BagError
    from positioner_bag.writer import BagWriter

    period_ns = int(round(1e9 / record.rate_hz))
    status = np.zeros(6, dtype=np.uint8)
    try:
        with BagWriter(path, description='sensor calibration check excitation') as bag:
            types = bag.typestore.types
            bag.add_topic(SENSORS.name, SENSORS.msg_type)
            bag.add_topic(COIL_CURRENTS.name, COIL_CURRENTS.msg_type)
            for k, (distance, current) in enumerate(
                zip(record.distances_m, record.currents_a, strict=True)
            ):
                stamp_ns = k * period_ns
                time = types['builtin_interfaces/msg/Time'](
                    sec=stamp_ns // 1_000_000_000, nanosec=stamp_ns % 1_000_000_000
                )
                header = types['std_msgs/msg/Header'](stamp=time, frame_id='stator')
                sensors = types[SENSORS.msg_type](
                    header=header, distance=distance, status=status, sample_index=k
                )
                coils = types[COIL_CURRENTS.msg_type](
                    header=header, current=current, sample_index=k
                )
                bag.write(SENSORS.name, sensors, stamp_ns)
                bag.write(COIL_CURRENTS.name, coils, stamp_ns)
    except BagError as error:
        raise BringupError(f'--record: {error}') from error
