"""Gain tuning: search controller gains that minimise an objective over a campaign's envelope.

The spec is a campaign spec (one controller) with a ``tune`` section::

    tune:
      objective: {experiment: y_sine, metric: y_rms_err_m, statistic: worst}
      trials: 30
      seed: 0
      search:
        gain.k_gain.y: {low: 5.0, high: 200.0, log: true}

Each trial runs the whole campaign (the same runs: same draws and sensor seeds) with the
trial's gains fixed, on Dask, and scores it by the ``statistic`` (``worst``, ``p50``, ``p95``,
``p99``, ``mean``) of ``metric`` over the runs of ``experiment``; a run that failed or diverged
scores :data:`FAILED_SCORE`. Optuna's TPE sampler with the tuning seed chooses the trials.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TextIO

import pandas as pd
import yaml

from positioner_campaign.closed_loop import METRICS, controller_config
from positioner_campaign.errors import SpecError
from positioner_campaign.execute import Progress, run_all
from positioner_campaign.report import STATISTICS, statistic
from positioner_campaign.spec import (
    CampaignSpec,
    RunSpec,
    check_name,
    parse_spec,
    read_spec_file,
)

FAILED_SCORE = 1.0
"""Objective of a trial with a failed or diverged run [the metric's unit]: far above any
working loop's error."""

TUNE_KEYS = ('objective', 'trials', 'seed', 'search')
OBJECTIVE_KEYS = ('experiment', 'metric', 'statistic')


@dataclass(frozen=True)
class SearchRange:
    """The range of one searched gain parameter."""

    name: str
    low: float
    high: float
    log: bool


@dataclass(frozen=True)
class TuneSpec:
    """A validated tuning spec: the campaign (the envelope) and the search."""

    campaign: CampaignSpec
    experiment: str
    metric: str
    statistic: str
    trials: int
    seed: int
    search: tuple[SearchRange, ...]


def _number(value: object, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise SpecError(f'{where}: expected a finite number, got {value!r}')
    return float(value)


def parse_tune_spec(raw: object, default_name: str = 'tune') -> TuneSpec:
    """A validated :class:`TuneSpec` from a parsed YAML document."""
    campaign = parse_spec(raw, default_name)
    tune = campaign.raw.get('tune')
    if not isinstance(tune, Mapping):
        raise SpecError(f'tune: required, a mapping with keys {list(TUNE_KEYS)}')
    unknown = sorted(set(tune) - set(TUNE_KEYS))
    if unknown:
        raise SpecError(f'tune.{unknown[0]}: unknown key; allowed: {list(TUNE_KEYS)}')
    if len(campaign.controllers) != 1:
        raise SpecError(
            f'controllers: a tuning spec names one controller, got {campaign.controllers}'
        )
    objective = tune.get('objective')
    if not isinstance(objective, Mapping) or set(objective) != set(OBJECTIVE_KEYS):
        raise SpecError(f'tune.objective: expected a mapping with exactly {list(OBJECTIVE_KEYS)}')
    experiments = [e.name for e in campaign.experiments]
    if objective['experiment'] not in experiments:
        raise SpecError(
            f'tune.objective.experiment: {objective["experiment"]!r} is not one of the '
            f"spec's experiments {experiments}"
        )
    if objective['metric'] not in METRICS:
        raise SpecError(
            f'tune.objective.metric: {objective["metric"]!r} is not one of {list(METRICS)}'
        )
    if objective['statistic'] not in STATISTICS:
        raise SpecError(
            f'tune.objective.statistic: {objective["statistic"]!r} is not one of '
            f'{list(STATISTICS)}'
        )
    trials, seed = tune.get('trials', 20), tune.get('seed', 0)
    for key, value, least in (('trials', trials, 1), ('seed', seed, 0)):
        if isinstance(value, bool) or not isinstance(value, int) or value < least:
            raise SpecError(f'tune.{key}: expected an integer >= {least}, got {value!r}')
    search_raw = tune.get('search')
    if not isinstance(search_raw, Mapping) or not search_raw:
        raise SpecError(
            'tune.search: expected a mapping gain.<field>[.<axis>] -> {low, high, log}'
        )
    search = []
    for name, rng in search_raw.items():
        where = f'tune.search.{name}'
        check_name(name, where)
        if not name.startswith('gain.'):
            raise SpecError(f'{where}: only gains (gain.<field>[.<axis>]) can be tuned')
        if name in campaign.parameter_names:
            raise SpecError(f'{where}: the campaign sets it already (grid, random or fixed)')
        if not isinstance(rng, Mapping) or not {'low', 'high'} <= set(rng) <= {
            'low',
            'high',
            'log',
        }:
            raise SpecError(f'{where}: expected {{low, high}} and optionally log, got {rng!r}')
        low, high = _number(rng['low'], f'{where}.low'), _number(rng['high'], f'{where}.high')
        log = rng.get('log', False)
        if not isinstance(log, bool):
            raise SpecError(f'{where}.log: expected true or false, got {log!r}')
        if not 0.0 <= low < high or (log and low <= 0.0):
            raise SpecError(f'{where}: need 0 <= low < high (low > 0 with log), got {low}, {high}')
        search.append(SearchRange(name, low, high, log))
    return TuneSpec(
        campaign,
        str(objective['experiment']),
        str(objective['metric']),
        str(objective['statistic']),
        trials,
        seed,
        tuple(search),
    )


def load_tune_spec(path: Path) -> TuneSpec:
    """Read and validate the tuning spec file ``path``."""
    return parse_tune_spec(read_spec_file(path), Path(path).stem)


def score(spec: TuneSpec, rows: pd.DataFrame) -> float:
    """The objective of one evaluation's rows."""
    mine = rows[rows['experiment'] == spec.experiment]
    if (mine['status'] != 'ok').any():
        return FAILED_SCORE
    return statistic(mine[spec.metric].to_numpy(dtype=float), spec.statistic)


def evaluate(
    spec: TuneSpec, client: Any, gains: Mapping[str, float], label: str, stream: TextIO
) -> pd.DataFrame:
    """Every run of the campaign with ``gains`` fixed, as a table sorted by run id."""
    campaign = spec.campaign.with_fixed(gains)
    rows: list[dict[str, Any]] = []
    progress = Progress(campaign.run_count, stream, every_s=30.0, label=label)

    def keep(row: dict[str, Any]) -> None:
        rows.append(row)
        progress.update(row)

    run_all(client, campaign.expand(), f'{campaign.name}-{label}', keep)
    ordered: list[dict[str, Any]] = sorted(rows, key=_run_id)
    return pd.DataFrame(ordered)


def _run_id(row: dict[str, Any]) -> int:
    return int(row['run_id'])


def tuned_vectors(gains: Mapping[str, float]) -> dict[str, list[float]]:
    """The full 6-vectors of every gain field ``gains`` touches (defaults elsewhere)."""
    from positioner_campaign.spec import Experiment

    run = RunSpec(0, Experiment('hold', ()), 'asmc', 0, 0, tuple(gains.items()))
    config = controller_config(run)
    fields = sorted({name.split('.')[1] for name in gains})
    return {name: [float(v) for v in getattr(config, name)] for name in fields}


def params_yaml(controller: str, gains: Mapping[str, float]) -> str:
    """A ROS params file of the controller node with the tuned gains."""
    params: dict[str, Any] = {'controller': controller, **tuned_vectors(gains)}
    doc = {'controller': {'ros__parameters': params}}
    return yaml.safe_dump(doc, sort_keys=False, default_flow_style=None)


def comparison(spec: TuneSpec, before: pd.DataFrame, after: pd.DataFrame) -> pd.DataFrame:
    """Default vs tuned: each statistic of the primary metrics over the same envelope."""
    rows = []
    for experiment in sorted(set(before['experiment'])):
        for metric in dict.fromkeys((spec.metric, 'y_rms_err_m', 'xy_max_err_m', 'z_rms_err_m')):
            values = []
            for table in (before, after):
                mine = table[(table['experiment'] == experiment) & (table['status'] == 'ok')]
                values.append(mine[metric].to_numpy(dtype=float))
            for name in STATISTICS:
                a, b = statistic(values[0], name), statistic(values[1], name)
                rows.append(
                    {
                        'experiment': experiment,
                        'metric': metric,
                        'statistic': name,
                        'default': a,
                        'tuned': b,
                        'tuned / default': b / a if a > 0 else math.nan,
                    }
                )
    return pd.DataFrame(rows)


@dataclass(frozen=True)
class TuneOutcome:
    """The tuning result: best gains, objectives and the folder's files."""

    best: dict[str, float]
    default_score: float
    best_score: float
    table: pd.DataFrame
    params_path: Path
    report_path: Path


def tune(spec: TuneSpec, client: Any, out: Path, stream: TextIO = sys.stderr) -> TuneOutcome:
    """Run the search on ``client``; write ``tuned_params.yaml``, ``tune.md``, ``trials.csv``."""
    import optuna

    from positioner_campaign.report import markdown_table
    from positioner_campaign.results import SPEC_COPY, VERSIONS, versions

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    (out / SPEC_COPY).write_text(yaml.safe_dump(dict(spec.campaign.raw), sort_keys=False))
    (out / VERSIONS).write_text(yaml.safe_dump(versions()))
    before = evaluate(spec, client, {}, 'default', stream)
    default_score = score(spec, before)
    stream.write(f'tune: default gains: {spec.statistic} {spec.metric} = {default_score:.4g}\n')
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    study = optuna.create_study(
        direction='minimize', sampler=optuna.samplers.TPESampler(seed=spec.seed)
    )
    tables: dict[int, pd.DataFrame] = {}
    for number in range(spec.trials):
        trial = study.ask()
        gains = {
            r.name: trial.suggest_float(r.name, r.low, r.high, log=r.log) for r in spec.search
        }
        rows = evaluate(spec, client, gains, f'trial-{number}', stream)
        value = score(spec, rows)
        study.tell(trial, value)
        tables[number] = rows
        stream.write(
            f'tune: trial {number + 1}/{spec.trials}: {value:.4g} (best {study.best_value:.4g})\n'
        )
    best_trial = study.best_trial
    best = {k: float(v) for k, v in best_trial.params.items()}
    after = tables[best_trial.number]
    table = comparison(spec, before, after)
    params_path = out / 'tuned_params.yaml'
    controller = spec.campaign.controllers[0]
    params_path.write_text(params_yaml(controller, best), encoding='utf-8')
    trials = study.trials_dataframe(attrs=('number', 'value', 'params'))
    trials.to_csv(out / 'trials.csv', index=False)
    report = [
        f'# Tuning {spec.campaign.name}',
        '',
        f'Controller {controller}; objective: {spec.statistic} of {spec.metric} over the '
        f'{spec.experiment} runs of the campaign ({spec.campaign.run_count} runs a trial, '
        f'varied: {", ".join(spec.campaign.varied) or "nothing"}); {spec.trials} trials of '
        f'Optuna TPE, seed {spec.seed}. SI units.',
        '',
        f'Objective: default {default_score:.4g}, tuned {study.best_value:.4g} '
        f'(trial {best_trial.number}).',
        '',
        '## Tuned gains',
        '',
        *(f'* {name} = {value:.6g}' for name, value in best.items()),
        '',
        f'Params file: `{params_path.name}` (`--params-file` of the controller node).',
        '',
        '## Default vs tuned (same envelope)',
        '',
        markdown_table(table),
    ]
    report_path = out / 'tune.md'
    report_path.write_text('\n'.join(report) + '\n', encoding='utf-8')
    return TuneOutcome(
        best, default_score, float(study.best_value), table, params_path, report_path
    )
