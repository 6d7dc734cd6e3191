"""Every ``--param`` checked against the node's declared parameter table, before anything starts.

Pure (no rclpy). :func:`check_node_parameters` takes a node's parameter values (the runner's
and the user's overrides) and returns them as the node declares them: an integer where a
double is declared (``k_gain=[20, 20, ...]``, ``mass_scale=1``) becomes a float, so the node
never sees ``INTEGER_ARRAY, expecting DOUBLE_ARRAY``. An unknown name (with the closest known
one), a wrong type, a value out of range or not among the choices raises :class:`GraphError`
with one line naming the node, the parameter and what to fix. The tables are
:data:`positioner_bringup.parameter_docs.NODE_TABLES` (each package's ``parameters.py``).

Also here: the files named by parameters, loaded once before the run (:func:`check_files`):
any ``stage_path`` and the driver's ``calibration_file``.
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Mapping
from functools import cache
from pathlib import Path

from positioner_bringup.errors import BringupError
from positioner_bringup.processes import ParamValue
from positioner_runtime.parameter_spec import ParameterSpec

STANDARD_PARAMETERS: Mapping[str, bool] = {'use_sim_time': False}
"""Parameters every rclpy node declares itself, with their default (sets their type)."""

PROFILE_PREFIX = 'param.'
"""Trajectory profile parameters (``trajectory.param.<name>``), checked with the profile."""


class ParameterCheckError(BringupError):
    """A parameter value that the node would refuse (the message names node, name and fix)."""


@cache
def node_tables() -> Mapping[str, Mapping[str, ParameterSpec]]:
    """``{node: {name: row}}`` of every node the runner knows (with the standard rows)."""
    from positioner_bringup.parameter_docs import NODE_TABLES

    standard = {
        name: ParameterSpec(name, default, 'rclpy standard parameter')
        for name, default in STANDARD_PARAMETERS.items()
    }
    return {t.node: {**standard, **{s.name: s for s in t.specs}} for t in NODE_TABLES}


def check_node_parameters(node: str, values: Mapping[str, ParamValue]) -> dict[str, ParamValue]:
    """``values`` as ``node`` declares them (ints as floats where a double is declared).

    Raises
    ------
    ParameterCheckError
        An unknown name, a wrong type, a value out of range or not among the choices.
    """
    table = node_tables().get(node)
    if table is None:
        return dict(values)
    out: dict[str, ParamValue] = {}
    for name, value in values.items():
        if node == 'trajectory' and name.startswith(PROFILE_PREFIX):
            out[name] = value  # the profile's own validation checks these
            continue
        spec = table.get(name)
        if spec is None:
            raise ParameterCheckError(_unknown(node, name, table))
        out[name] = check_value(spec, value, f'{node}.{name}')
    return out


def _unknown(node: str, name: str, table: Mapping[str, ParameterSpec]) -> str:
    closest = difflib.get_close_matches(name, list(table), n=1, cutoff=0.0)
    hint = f"the closest is '{closest[0]}'" if closest else 'it has none'
    return f'{node}.{name}: {node} has no such parameter; {hint} (all: docs/parameters.md)'


def _from_text(default: object, value: object) -> object:
    """A number given as text YAML does not read as one (``1e-3``: YAML 1.1 wants ``1.0e-3``)."""
    if not isinstance(value, str) or isinstance(default, (bool, str)):
        return value
    try:
        return int(value) if isinstance(default, int) else float(value)
    except ValueError:
        return value


def check_value(spec: ParameterSpec, value: ParamValue, where: str) -> ParamValue:
    """One value as ``spec`` declares it; :class:`ParameterCheckError` if the node would refuse."""
    if spec.dynamic_typing:
        return value  # the node converts and checks it (e.g. cpu_affinity)
    default = spec.default
    if isinstance(default, tuple):
        return _check_array(spec, value, where)
    converted = _scalar(default, value, where)
    if spec.choices and converted not in spec.choices:
        choices = ', '.join(repr(c) for c in spec.choices)
        raise ParameterCheckError(f'{where}: {value!r} is not one of {choices}')
    if isinstance(converted, (int, float)) and not isinstance(converted, bool):
        _check_range(spec, float(converted), where, value)
    return converted


def _type_name(default: object) -> str:
    if isinstance(default, bool):
        return 'true or false'
    if isinstance(default, int):
        return 'an integer'
    if isinstance(default, float):
        return 'a number'
    return 'text'


def _scalar(default: object, value: object, where: str) -> ParamValue:
    expected = _type_name(default)
    value = _from_text(default, value)
    if isinstance(default, bool):
        if isinstance(value, bool):
            return value
    elif isinstance(default, int):
        if isinstance(value, float) and value.is_integer():
            return int(value)
        if isinstance(value, int) and not isinstance(value, bool):
            return value
    elif isinstance(default, float):
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            return float(value)
    elif isinstance(value, str):
        return value
    raise ParameterCheckError(f'{where}: expected {expected}, got {value!r}')


def _check_range(spec: ParameterSpec, number: float, where: str, shown: object) -> None:
    if not math.isfinite(number):
        raise ParameterCheckError(f'{where}: expected a finite number, got {shown!r}')
    if spec.low is not None and spec.high is not None and not spec.low <= number <= spec.high:
        raise ParameterCheckError(
            f'{where}: {shown!r} is outside [{spec.low:g}, {spec.high:g}]'
            + (f' ({spec.description})' if spec.description else '')
        )


def _check_array(spec: ParameterSpec, value: object, where: str) -> ParamValue:
    default = spec.default
    assert isinstance(default, tuple)
    text = bool(default) and isinstance(default[0], str)
    items = value if isinstance(value, (list, tuple)) else None
    if items is None:
        kind = 'a list of text' if text else 'a list of numbers, e.g. [1.0, 2.0]'
        raise ParameterCheckError(f'{where}: expected {kind}, got {value!r}')
    if text:
        if not all(isinstance(v, str) for v in items):
            raise ParameterCheckError(f'{where}: expected a list of text, got {value!r}')
        return [str(v) for v in items]
    numbers: list[float] = []
    for item in (_from_text(0.0, v) for v in items):
        if isinstance(item, bool) or not isinstance(item, (int, float)):
            raise ParameterCheckError(
                f'{where}: expected a list of numbers, got {item!r} in {value!r}'
            )
        _check_range(spec, float(item), where, item)
        numbers.append(float(item))
    return numbers


def check_files(parameters: Mapping[str, Mapping[str, ParamValue]]) -> None:
    """Load the files the nodes will read once, so a bad one is refused before the run.

    Any non-empty ``stage_path`` (``load_stage``) and the driver's ``calibration_file``
    (``load_calibration``); their errors read ``<file>: <key>: <reason>``.
    """
    from positioner_description import DescriptionError, load_stage

    for node, values in parameters.items():
        stage_path = values.get('stage_path', '')
        if isinstance(stage_path, str) and stage_path:
            try:
                load_stage(Path(stage_path))
            except DescriptionError as error:
                raise ParameterCheckError(f'{node}.stage_path: {error}') from error
    driver = parameters.get('driver')
    if driver is not None:
        _check_calibration(driver)


def _check_calibration(driver: Mapping[str, ParamValue]) -> None:
    from positioner_driver.calibration import default_calibration_path, load_calibration
    from positioner_driver.errors import DriverError

    named = driver.get('calibration_file', '')
    path = Path(named) if isinstance(named, str) and named else None
    if path is None and driver.get('backend', 'sim') not in ('', 'sim'):
        return  # the driver refuses a hardware backend without a file itself
    try:
        load_calibration(path if path is not None else default_calibration_path())
    except DriverError as error:
        raise ParameterCheckError(f'driver.calibration_file: {error}') from error
