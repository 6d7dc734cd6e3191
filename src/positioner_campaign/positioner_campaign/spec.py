"""Campaign specs: the YAML study, validated on load, and its expansion into runs.

A spec names experiments, controllers, a ``grid`` (Cartesian product of values), ``random``
distributions and ``fixed`` values of the run parameters (:data:`PARAMETERS` and the
controller gains ``gain.<field>`` / ``gain.<field>.<axis>``), the number of random ``runs`` per
grid point and the campaign ``seed``. Run ``i`` of the expansion depends only on the spec and
``i``: random draw ``r`` comes from ``numpy.random.default_rng([seed, r])`` (common random
numbers: every experiment, controller and grid point sees the same draws and sensor seeds).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from positioner_campaign.errors import SpecError
from positioner_control.control import ControllerConfig
from positioner_control.control.config import CONTROLLER_KINDS
from positioner_control.errors import ControlError
from positioner_control.trajectory import AXES
from positioner_sim.config import DEFAULT_PLANT_PROFILE, PLANT_PROFILES

ParamValue = float | int
Params = tuple[tuple[str, ParamValue], ...]

PARAMETERS: Mapping[str, tuple[str, float, float]] = {
    'mass_scale': ('plant mass and inertia / description [1]', 0.05, 20.0),
    'damping_scale': ('plant damping / description [1]', 0.05, 20.0),
    'k_u_scale': ('coil current gain / description [1]', 0.05, 20.0),
    'noise_rms_m': ('white sensor noise [m RMS]', 0.0, 1e-3),
    'delay_s': ('sensor latency, rounded to whole samples [s]', 0.0, 0.1),
    'disturbance_fx_n': ('constant external force along x [N]', -100.0, 100.0),
    'disturbance_fy_n': ('constant external force along y [N]', -100.0, 100.0),
    'disturbance_fz_n': ('constant external force along z [N]', -100.0, 100.0),
    'actuation_delay_s': ('sample -> actuation delay of the plant profile [s]', 0.0, 0.1),
    'floor_velocity_rms_m_s': ('floor vibration per third-octave band [m/s RMS]', 0.0, 1e-3),
    'current_noise_rms_a': ('coil amplifier current noise [A RMS]', 0.0, 0.1),
    'force_ripple_fraction': ('coil force ripple [1 RMS]', 0.0, 0.2),
    'seed': ('sensor noise seed (default: drawn from the campaign seed) [1]', 0.0, 2.0**31),
    'change_mass_factor': ('plant mass and inertia after the change / before [1]', 0.05, 20.0),
    'change_k_u_factor': ('coil current gain after the change / before [1]', 0.05, 20.0),
    'change_viscous_damping_factor': ('viscous damping after the change / before [1]', 0.05, 20.0),
    'change_start_s': ('time the plant changes begin [s]', 0.0, 1e4),
    'change_ramp_s': ('duration of the plant changes, 0: a step [s]', 0.0, 1e4),
    'filter_corner_hz': ('kinematic pose filter corner, every DOF; 0: default [Hz]', 0.0, 99.0),
    'model_corner_hz': (
        "input-aware pose filter ('model') at this corner, every DOF; 0: kinematic [Hz]",
        0.0,
        99.0,
    ),
}
"""Run parameters other than gains: name -> (meaning [unit], lowest, highest)."""

GAIN_FIELDS: tuple[str, ...] = tuple(
    f.name for f in fields(ControllerConfig) if isinstance(f.default, tuple)
)
"""ControllerConfig 6-vector fields that ``gain.<field>`` may set."""

DISTRIBUTIONS: Mapping[str, tuple[str, ...]] = {
    'uniform': ('low', 'high'),
    'loguniform': ('low', 'high'),
    'normal': ('mean', 'std'),
    'choice': ('values',),
    'integers': ('low', 'high'),
}
"""Random distributions and their keys (``integers``: low inclusive, high exclusive)."""

TOP_KEYS = (
    'name',
    'seed',
    'plant_profile',
    'runs',
    'experiments',
    'controllers',
    'grid',
    'random',
    'fixed',
    'tune',
)

EXPERIMENTS: Mapping[str, Mapping[str, float]] = {
    'hold': {'duration_s': 5.0, 'settle_s': 0.0},
    'y_sine': {
        'duration_s': 4.0,
        'settle_s': 0.0,
        'amplitude_m': 1.0e-3,
        'frequency_hz': 0.25,
        'fade_s': 0.0,
    },
}
"""Experiments of a campaign and their options with defaults. Both start levitated at the
operating pose (the takeoff is left out): ``hold`` holds it, ``y_sine`` runs
``y = A sin(2 pi f t)`` about it (a fade of ``fade_s`` at both ends when > 0; 0: the sine
starts at once). Metrics cover ``[settle_s, duration_s]``."""


@dataclass(frozen=True)
class Experiment:
    """One experiment with its options (see :data:`EXPERIMENTS`)."""

    name: str
    options: tuple[tuple[str, float], ...]

    def option(self, key: str) -> float:
        """The value of option ``key``."""
        return dict(self.options)[key]


@dataclass(frozen=True)
class Distribution:
    """A random distribution of one parameter (see :data:`DISTRIBUTIONS`)."""

    kind: str
    args: tuple[tuple[str, Any], ...]

    def draw(self, rng: np.random.Generator) -> ParamValue:
        """One value drawn from ``rng``."""
        a = dict(self.args)
        if self.kind == 'uniform':
            return float(rng.uniform(a['low'], a['high']))
        if self.kind == 'loguniform':
            return float(np.exp(rng.uniform(math.log(a['low']), math.log(a['high']))))
        if self.kind == 'normal':
            return float(rng.normal(a['mean'], a['std']))
        if self.kind == 'integers':
            return int(rng.integers(a['low'], a['high']))
        values = a['values']
        return values[int(rng.integers(0, len(values)))]  # type: ignore[no-any-return]


@dataclass(frozen=True)
class RunSpec:
    """One closed-loop run: everything it needs, picklable, independent of any worker."""

    run_id: int
    experiment: Experiment
    controller: str
    sample: int
    sim_seed: int
    params: Params
    plant_profile: str = DEFAULT_PLANT_PROFILE

    def param(self, name: str, default: ParamValue) -> ParamValue:
        """The run's value of parameter ``name`` (``default`` when not given)."""
        return dict(self.params).get(name, default)


@dataclass(frozen=True)
class CampaignSpec:
    """A validated campaign spec (see the module docstring)."""

    name: str
    seed: int
    plant_profile: str
    runs: int
    experiments: tuple[Experiment, ...]
    controllers: tuple[str, ...]
    grid: tuple[tuple[str, tuple[ParamValue, ...]], ...]
    random: tuple[tuple[str, Distribution], ...]
    fixed: Params
    raw: Mapping[str, Any]

    @property
    def varied(self) -> tuple[str, ...]:
        """Names of the parameters that vary between runs (grid, then random)."""
        return tuple(n for n, _ in self.grid) + tuple(n for n, _ in self.random)

    @property
    def parameter_names(self) -> tuple[str, ...]:
        """Every parameter the spec sets, in column order."""
        return self.varied + tuple(n for n, _ in self.fixed)

    @property
    def run_count(self) -> int:
        """Number of runs of the campaign."""
        points = math.prod(len(values) for _, values in self.grid)
        return len(self.experiments) * len(self.controllers) * points * self.runs

    def expand(self) -> list[RunSpec]:
        """Every run, ``run_id`` 0.. in the order experiment, controller, grid point, draw."""
        draws = [self._draw(r) for r in range(self.runs)]
        names = [n for n, _ in self.grid]
        points = list(itertools.product(*(values for _, values in self.grid)))
        result: list[RunSpec] = []
        combos = itertools.product(self.experiments, self.controllers, points, range(self.runs))
        for run_id, (experiment, controller, point, r) in enumerate(combos):
            sim_seed, drawn = draws[r]
            params = tuple(zip(names, point, strict=True)) + drawn + self.fixed
            seed = int(dict(params).get('seed', sim_seed))
            result.append(
                RunSpec(run_id, experiment, controller, r, seed, params, self.plant_profile)
            )
        return result

    def _draw(self, sample: int) -> tuple[int, Params]:
        rng = np.random.default_rng([self.seed, sample])
        sim_seed = int(rng.integers(0, 2**31))
        return sim_seed, tuple((name, dist.draw(rng)) for name, dist in self.random)

    def with_fixed(self, extra: Mapping[str, ParamValue]) -> CampaignSpec:
        """The same campaign with ``extra`` fixed parameters (replacing any of those names)."""
        for name, value in extra.items():
            check_value(name, value, f'fixed.{name}')
        kept = tuple((n, v) for n, v in self.fixed if n not in extra)
        varied = set(self.varied) & set(extra)
        if varied:
            raise SpecError(f'fixed: {sorted(varied)} are varied by the spec already')
        return CampaignSpec(
            self.name,
            self.seed,
            self.plant_profile,
            self.runs,
            self.experiments,
            self.controllers,
            self.grid,
            self.random,
            kept + tuple(sorted(extra.items())),
            self.raw,
        )


def parameter_help() -> str:
    """The allowed parameter names, for error messages."""
    return (
        f'{sorted(PARAMETERS)}, gain.<field> or gain.<field>.<axis> with field one of '
        f'{list(GAIN_FIELDS)} and axis one of {list(AXES)}'
    )


def check_name(name: str, where: str) -> None:
    """Raise SpecError unless ``name`` is a run parameter."""
    if name in PARAMETERS:
        return
    parts = name.split('.')
    if parts[0] == 'gain' and len(parts) in (2, 3) and parts[1] in GAIN_FIELDS:
        if len(parts) == 2 or parts[2] in AXES:
            return
    raise SpecError(f'{where}: unknown parameter {name!r}; allowed: {parameter_help()}')


def check_value(name: str, value: object, where: str) -> None:
    """Raise SpecError unless ``value`` is a valid value of parameter ``name``."""
    check_name(name, where)
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise SpecError(f'{where}: expected a number, got {value!r}')
    if not math.isfinite(value):
        raise SpecError(f'{where}: expected a finite number, got {value!r}')
    if name in PARAMETERS:
        _, low, high = PARAMETERS[name]
        if not low <= value <= high:
            raise SpecError(f'{where}: {value!r} is outside [{low}, {high}]')
        if name == 'seed' and not isinstance(value, int):
            raise SpecError(f'{where}: seed must be an integer, got {value!r}')
    elif value < 0.0:
        raise SpecError(f'{where}: a gain must be >= 0, got {value!r}')
    else:
        _check_gain(name, float(value), where)


def _check_gain(name: str, value: float, where: str) -> None:
    """Raise SpecError when the controller's config refuses ``value`` for gain ``name``."""
    parts = name.split('.')
    config = ControllerConfig()
    vector = [value] * 6 if len(parts) == 2 else list(getattr(config, parts[1]))
    if len(parts) == 3:
        vector[AXES.index(parts[2])] = value
    try:
        config.replaced(**{parts[1]: tuple(vector)})
    except ControlError as error:
        raise SpecError(f'{where}: {error}') from error


def _mapping(raw: object, where: str) -> Mapping[str, Any]:
    if raw is None:
        return {}
    if not isinstance(raw, Mapping):
        raise SpecError(f'{where}: expected a mapping, got {raw!r}')
    return raw


def _int(raw: object, where: str, low: int) -> int:
    if isinstance(raw, bool) or not isinstance(raw, int) or raw < low:
        raise SpecError(f'{where}: expected an integer >= {low}, got {raw!r}')
    return raw


def _experiments(raw: object) -> tuple[Experiment, ...]:
    items: dict[str, Any]
    if isinstance(raw, str):
        items = {raw: {}}
    elif isinstance(raw, list) and raw and all(isinstance(e, str) for e in raw):
        items = {e: {} for e in raw}
    elif isinstance(raw, Mapping) and raw:
        items = dict(raw)
    else:
        raise SpecError(
            f'experiments: expected a name, a list of names or a mapping name -> options, '
            f'with names from {sorted(EXPERIMENTS)}; got {raw!r}'
        )
    result = []
    for name, options in items.items():
        if name not in EXPERIMENTS:
            raise SpecError(
                f'experiments: unknown experiment {name!r}; one of {sorted(EXPERIMENTS)}'
            )
        merged = dict(EXPERIMENTS[name])
        for key, value in _mapping(options, f'experiments.{name}').items():
            if key not in merged:
                raise SpecError(
                    f'experiments.{name}.{key}: unknown option; allowed: {sorted(merged)}'
                )
            if isinstance(value, bool) or not isinstance(value, int | float) or value < 0:
                raise SpecError(f'experiments.{name}.{key}: expected a number >= 0, got {value!r}')
            merged[key] = float(value)
        if merged['duration_s'] <= merged['settle_s']:
            raise SpecError(f'experiments.{name}: duration_s must exceed settle_s')
        if name == 'y_sine' and merged['frequency_hz'] <= 0.0:
            raise SpecError('experiments.y_sine.frequency_hz: must be > 0')
        result.append(Experiment(name, tuple(sorted(merged.items()))))
    return tuple(result)


def _controllers(raw: object) -> tuple[str, ...]:
    names = [raw] if isinstance(raw, str) else raw
    if not isinstance(names, list) or not names:
        raise SpecError(f'controllers: expected a list of {CONTROLLER_KINDS}, got {raw!r}')
    for name in names:
        if name not in CONTROLLER_KINDS:
            raise SpecError(f'controllers: unknown controller {name!r}; one of {CONTROLLER_KINDS}')
    return tuple(names)


def _distribution(name: str, raw: object) -> Distribution:
    where = f'random.{name}'
    spec = dict(_mapping(raw, where))
    kind = spec.pop('distribution', None)
    if kind not in DISTRIBUTIONS:
        raise SpecError(
            f'{where}.distribution: expected one of {sorted(DISTRIBUTIONS)}, got {kind!r}'
        )
    wanted = DISTRIBUTIONS[kind]
    if set(spec) != set(wanted):
        raise SpecError(
            f'{where}: a {kind} distribution takes exactly {list(wanted)}, got {sorted(spec)}'
        )
    if kind == 'choice':
        values = spec['values']
        if not isinstance(values, list) or not values:
            raise SpecError(f'{where}.values: expected a non-empty list, got {values!r}')
        for value in values:
            check_value(name, value, f'{where}.values')
        return Distribution(kind, (('values', tuple(values)),))
    for key in wanted:
        value = spec[key]
        if (
            isinstance(value, bool)
            or not isinstance(value, int | float)
            or not math.isfinite(value)
        ):
            raise SpecError(f'{where}.{key}: expected a finite number, got {value!r}')
    if kind == 'normal':
        if spec['std'] < 0:
            raise SpecError(f'{where}.std: must be >= 0, got {spec["std"]!r}')
        check_value(name, spec['mean'], f'{where}.mean')
    else:
        if not spec['low'] < spec['high']:
            raise SpecError(f'{where}: low ({spec["low"]}) must be below high ({spec["high"]})')
        if kind == 'loguniform' and spec['low'] <= 0:
            raise SpecError(f'{where}.low: a loguniform distribution needs low > 0')
        if kind == 'integers' and not all(isinstance(spec[k], int) for k in wanted):
            raise SpecError(f'{where}: an integers distribution needs integer low and high')
        check_value(name, spec['low'], f'{where}.low')
        top = spec['high'] - 1 if kind == 'integers' else spec['high']
        check_value(name, top, f'{where}.high')
    return Distribution(kind, tuple((k, spec[k]) for k in wanted))


def parse_spec(raw: object, default_name: str = 'campaign') -> CampaignSpec:
    """A validated :class:`CampaignSpec` from a parsed YAML document; SpecError if invalid."""
    doc = _mapping(raw, 'spec')
    unknown = sorted(set(doc) - set(TOP_KEYS))
    if unknown:
        raise SpecError(f'{unknown[0]}: unknown key; allowed: {list(TOP_KEYS)}')
    for key in ('experiments', 'controllers'):
        if key not in doc:
            raise SpecError(f'{key}: required')
    name = doc.get('name', default_name)
    if not isinstance(name, str) or not name or '/' in name:
        raise SpecError(f'name: expected a non-empty name without "/", got {name!r}')
    grid = []
    for key, values in _mapping(doc.get('grid'), 'grid').items():
        if not isinstance(values, list) or not values:
            raise SpecError(f'grid.{key}: expected a non-empty list of values, got {values!r}')
        for value in values:
            check_value(key, value, f'grid.{key}')
        grid.append((key, tuple(values)))
    random = []
    for key, dist in _mapping(doc.get('random'), 'random').items():
        check_name(key, f'random.{key}')
        random.append((key, _distribution(key, dist)))
    fixed = []
    for key, value in _mapping(doc.get('fixed'), 'fixed').items():
        check_value(key, value, f'fixed.{key}')
        fixed.append((key, value))
    names = [n for n, _ in grid] + [n for n, _ in random] + [n for n, _ in fixed]
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        raise SpecError(f'{twice[0]}: set in more than one of grid, random, fixed')
    profile = doc.get('plant_profile', DEFAULT_PLANT_PROFILE)
    if profile not in PLANT_PROFILES:
        raise SpecError(f'plant_profile: expected one of {PLANT_PROFILES}, got {profile!r}')
    return CampaignSpec(
        name=name,
        seed=_int(doc.get('seed', 0), 'seed', 0),
        plant_profile=str(profile),
        runs=_int(doc.get('runs', 1), 'runs', 1),
        experiments=_experiments(doc['experiments']),
        controllers=_controllers(doc['controllers']),
        grid=tuple(grid),
        random=tuple(random),
        fixed=tuple(fixed),
        # the profile is named in the spec's echo (spec.yaml) even when the simulator's default
        raw={**doc, 'plant_profile': str(profile)},
    )


def read_spec_file(path: Path) -> Any:
    """The YAML document of the spec file ``path`` (SpecError naming the file if unreadable)."""
    try:
        return yaml.safe_load(Path(path).read_text(encoding='utf-8'))
    except OSError as error:
        raise SpecError(f'{path}: cannot read the spec ({error.strerror})') from error
    except yaml.YAMLError as error:
        raise SpecError(f'{path}: not valid YAML ({error})') from error


def load_spec(path: Path) -> CampaignSpec:
    """Read and validate the spec file ``path``."""
    return parse_spec(read_spec_file(path), Path(path).stem)
