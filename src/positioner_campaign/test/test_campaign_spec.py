"""Campaign and tuning specs: validation messages and the expansion into runs."""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any

import pytest

from positioner_campaign.errors import SpecError
from positioner_campaign.spec import load_spec, parse_spec
from positioner_campaign.tune import parse_tune_spec
from positioner_control.control.config import CONTROLLER_KINDS

BASE: dict[str, Any] = {
    'name': 'study',
    'seed': 11,
    'runs': 3,
    'experiments': {'hold': {'duration_s': 0.3}, 'y_sine': {'duration_s': 0.4}},
    'controllers': ['asmc', 'pid'],
    'grid': {'mass_scale': [1.0, 1.2]},
    'random': {
        'k_u_scale': {'distribution': 'uniform', 'low': 0.8, 'high': 1.2},
        'noise_rms_m': {'distribution': 'loguniform', 'low': 1e-8, 'high': 1e-6},
        'delay_s': {'distribution': 'choice', 'values': [0.0, 0.001, 0.002]},
    },
    'fixed': {'gain.k_gain.y': 30.0},
}

EXAMPLES = Path(__file__).resolve().parents[1] / 'examples'


def spec_with(path: tuple[str, ...], value: object) -> dict[str, Any]:
    """BASE with the key at ``path`` set to ``value`` (deleted when value is ...)."""
    doc = copy.deepcopy(BASE)
    node = doc
    for key in path[:-1]:
        node = node[key]
    if value is ...:
        del node[path[-1]]
    else:
        node[path[-1]] = value
    return doc


@pytest.mark.parametrize(
    ('path', 'value', 'message'),
    [
        (('colour',), 'red', 'colour: unknown key; allowed'),
        (('experiments',), ..., 'experiments: required'),
        (('experiments',), ['z_spin'], "unknown experiment 'z_spin'; one of ['hold', 'y_sine']"),
        (('experiments', 'hold', 'length_s'), 1.0, 'experiments.hold.length_s: unknown option'),
        (('experiments', 'hold', 'settle_s'), 0.5, 'duration_s must exceed settle_s'),
        (('controllers',), ['lqr'], f"unknown controller 'lqr'; one of {CONTROLLER_KINDS}"),
        (('runs',), 0, 'runs: expected an integer >= 1'),
        (('seed',), -1, 'seed: expected an integer >= 0'),
        (('grid', 'mass_scale'), [], 'grid.mass_scale: expected a non-empty list'),
        (('grid', 'mass_scale'), [1.0, 40.0], 'grid.mass_scale: 40.0 is outside [0.05, 20.0]'),
        (('grid', 'stiffness'), [1.0], "grid.stiffness: unknown parameter 'stiffness'"),
        (('fixed', 'gain.k_gain.w'), 1.0, 'fixed.gain.k_gain.w: unknown parameter'),
        (('fixed', 'gain.k_gain.y'), 'high', 'fixed.gain.k_gain.y: expected a number'),
        (('fixed', 'gain.lambda_gain'), 0.0, 'fixed.gain.lambda_gain: lambda_gain: every entry'),
        (('plant_profile',), 'noisy', "plant_profile: expected one of ('lab', 'ideal')"),
        (('fixed', 'mass_scale'), 1.1, 'mass_scale: set in more than one of grid, random'),
        (
            ('random', 'k_u_scale', 'distribution'),
            'cauchy',
            "random.k_u_scale.distribution: expected one of ['choice', 'integers', 'loguniform'",
        ),
        (('random', 'k_u_scale', 'high'), 0.5, 'random.k_u_scale: low (0.8) must be below high'),
        (('random', 'k_u_scale', 'mean'), 1.0, 'a uniform distribution takes exactly'),
        (('random', 'noise_rms_m', 'low'), 0.0, 'loguniform distribution needs low > 0'),
        (('random', 'delay_s', 'values'), [0.0, 0.5], 'random.delay_s.values: 0.5 is outside'),
    ],
)
def test_a_bad_spec_is_refused_naming_the_key_and_the_allowed_values(
    path: tuple[str, ...], value: object, message: str
) -> None:
    with pytest.raises(SpecError, match=None) as caught:
        parse_spec(spec_with(path, value))
    assert message in str(caught.value)


def test_a_valid_spec_expands_into_every_combination_in_run_id_order() -> None:
    spec = parse_spec(BASE)
    runs = spec.expand()
    assert spec.run_count == len(runs) == 2 * 2 * 2 * 3
    assert [r.run_id for r in runs] == list(range(len(runs)))
    assert spec.varied == ('mass_scale', 'k_u_scale', 'noise_rms_m', 'delay_s')
    first = runs[0]
    assert (first.experiment.name, first.controller, first.sample) == ('hold', 'asmc', 0)
    assert first.experiment.option('duration_s') == 0.3
    assert dict(first.params)['gain.k_gain.y'] == 30.0


def test_every_experiment_controller_and_grid_point_sees_the_same_random_draws() -> None:
    runs = parse_spec(BASE).expand()
    by_sample: dict[int, set[tuple[Any, ...]]] = {}
    for run in runs:
        drawn = tuple((n, v) for n, v in run.params if n not in ('mass_scale',))
        by_sample.setdefault(run.sample, set()).add((run.sim_seed, drawn))
    assert all(len(v) == 1 for v in by_sample.values())
    assert len({next(iter(v)) for v in by_sample.values()}) == 3


@pytest.mark.parametrize('seed', [0, 11, 12345])
def test_the_expansion_depends_only_on_the_spec(seed: int) -> None:
    doc = spec_with(('seed',), seed)
    assert parse_spec(doc).expand() == parse_spec(copy.deepcopy(doc)).expand()
    other = parse_spec(spec_with(('seed',), seed + 1)).expand()
    assert [r.params for r in other] != [r.params for r in parse_spec(doc).expand()]


@pytest.mark.parametrize('profile', [None, 'lab', 'ideal'])
def test_the_plant_profile_is_named_in_the_spec_echo_even_when_left_to_the_default(
    profile: str | None,
) -> None:
    from positioner_sim.config import DEFAULT_PLANT_PROFILE

    doc = copy.deepcopy(BASE) if profile is None else spec_with(('plant_profile',), profile)
    spec = parse_spec(doc)
    expected = DEFAULT_PLANT_PROFILE if profile is None else profile
    assert spec.plant_profile == spec.raw['plant_profile'] == expected
    assert spec.expand()[0].plant_profile == expected


def test_a_spec_file_that_is_not_yaml_is_refused_with_its_path(tmp_path: Path) -> None:
    path = tmp_path / 'broken.yaml'
    path.write_text('experiments: [hold\n', encoding='utf-8')
    with pytest.raises(SpecError, match='broken.yaml: not valid YAML'):
        load_spec(path)


@pytest.mark.parametrize('name', sorted(p.name for p in EXAMPLES.glob('*.yaml')))
def test_the_example_specs_are_valid(name: str) -> None:
    spec = load_spec(EXAMPLES / name)
    assert spec.run_count >= 1
    if 'tune' in spec.raw:
        assert parse_tune_spec(spec.raw).trials >= 1


TUNE = {
    **copy.deepcopy(BASE),
    'controllers': ['asmc'],
    'tune': {
        'objective': {'experiment': 'y_sine', 'metric': 'y_rms_err_m', 'statistic': 'worst'},
        'trials': 4,
        'seed': 1,
        'search': {'gain.k_gain.x': {'low': 5.0, 'high': 50.0, 'log': True}},
    },
}


@pytest.mark.parametrize(
    ('change', 'message'),
    [
        ({'controllers': ['asmc', 'pid']}, 'a tuning spec names one controller'),
        ({'tune': {**TUNE['tune'], 'budget': 3}}, 'tune.budget: unknown key'),
        (
            {
                'tune': {
                    **TUNE['tune'],
                    'objective': {'experiment': 'hold', 'metric': 'speed', 'statistic': 'worst'},
                }
            },
            "tune.objective.metric: 'speed' is not one of",
        ),
        (
            {
                'tune': {
                    **TUNE['tune'],
                    'objective': {
                        'experiment': 'hold',
                        'metric': 'y_rms_err_m',
                        'statistic': 'p42',
                    },
                }
            },
            "tune.objective.statistic: 'p42' is not one of",
        ),
        (
            {'tune': {**TUNE['tune'], 'search': {'mass_scale': {'low': 1.0, 'high': 2.0}}}},
            'only gains (gain.<field>[.<axis>]) can be tuned',
        ),
        (
            {'tune': {**TUNE['tune'], 'search': {'gain.k_gain.y': {'low': 1.0, 'high': 2.0}}}},
            'the campaign sets it already',
        ),
        (
            {
                'tune': {
                    **TUNE['tune'],
                    'search': {'gain.k_gain.x': {'low': 0.0, 'high': 2.0, 'log': True}},
                }
            },
            'need 0 <= low < high (low > 0 with log)',
        ),
    ],
)
def test_a_bad_tuning_spec_is_refused_naming_the_key(change: dict[str, Any], message: str) -> None:
    with pytest.raises(SpecError) as caught:
        parse_tune_spec({**copy.deepcopy(TUNE), **change})
    assert message in str(caught.value)


def test_a_valid_tuning_spec_keeps_its_search_ranges() -> None:
    spec = parse_tune_spec(TUNE)
    assert [(r.name, r.low, r.high, r.log) for r in spec.search] == [
        ('gain.k_gain.x', 5.0, 50.0, True)
    ]
    assert (spec.experiment, spec.metric, spec.statistic) == ('y_sine', 'y_rms_err_m', 'worst')
