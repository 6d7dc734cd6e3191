"""The campaign folder: results table (Parquet + CSV, written atomically), spec copy, versions.

``results.parquet`` / ``results.csv`` hold one row per finished run, sorted by ``run_id``;
both are rewritten through a temporary file and ``os.replace`` as runs finish, so an
interrupted campaign leaves a complete table of the runs it finished, which a rerun with the
same folder skips (:meth:`ResultsStore.done_ids`).
"""

from __future__ import annotations

import json
import os
import platform
import sys
from collections.abc import Iterable
from importlib import metadata
from pathlib import Path
from typing import Any

import pandas as pd
import yaml

from positioner_campaign.errors import ResumeError

RESULTS_PARQUET = 'results.parquet'
RESULTS_CSV = 'results.csv'
SPEC_COPY = 'spec.yaml'
VERSIONS = 'versions.json'

VERSION_PACKAGES = (
    'numpy',
    'scipy',
    'numba',
    'pandas',
    'pyarrow',
    'dask',
    'distributed',
    'optuna',
    'matplotlib',
)
POSITIONER_PACKAGES = (
    'positioner_description',
    'positioner_sim',
    'positioner_control',
    'positioner_campaign',
)


def _version(name: str) -> str:
    try:
        return metadata.version(name)
    except metadata.PackageNotFoundError:
        return 'not installed'


def versions() -> dict[str, Any]:
    """Python, the numeric and Dask packages and our packages, by installed version."""
    return {
        'python': platform.python_version(),
        'implementation': sys.implementation.name,
        'machine': platform.machine(),
        'packages': {name: _version(name) for name in VERSION_PACKAGES + POSITIONER_PACKAGES},
    }


def _replace_text(path: Path, text: str) -> None:
    tmp = path.with_name(f'.{path.name}.tmp')
    tmp.write_text(text, encoding='utf-8')
    os.replace(tmp, path)


class ResultsStore:
    """The results of one campaign folder ``out``; ``spec_raw`` is the campaign's spec.

    Opening a folder that holds another spec's results raises ResumeError.
    """

    def __init__(self, out: Path, spec_raw: dict[str, Any]) -> None:
        self.out = Path(out)
        self.out.mkdir(parents=True, exist_ok=True)
        self._rows: dict[int, dict[str, Any]] = {}
        copy = self.out / SPEC_COPY
        if copy.exists():
            previous = yaml.safe_load(copy.read_text(encoding='utf-8'))
            if previous != spec_raw:
                raise ResumeError(
                    f'{self.out} holds the results of another spec ({copy} differs); '
                    'use another --out folder'
                )
        else:
            _replace_text(copy, yaml.safe_dump(spec_raw, sort_keys=False))
        parquet = self.out / RESULTS_PARQUET
        if parquet.exists():
            try:
                table = pd.read_parquet(parquet)
            except Exception as error:  # pyarrow raises its own error types
                raise ResumeError(f'{parquet}: cannot read the results ({error})') from error
            for row in table.to_dict('records'):
                self._rows[int(row['run_id'])] = {str(k): v for k, v in row.items()}
        _replace_text(self.out / VERSIONS, json.dumps(versions(), indent=2) + '\n')

    def done_ids(self) -> set[int]:
        """The run ids with a row already."""
        return set(self._rows)

    def add(self, rows: Iterable[dict[str, Any]]) -> None:
        """Keep ``rows`` (not yet written: see :meth:`flush`)."""
        for row in rows:
            self._rows[int(row['run_id'])] = row

    def frame(self) -> pd.DataFrame:
        """Every row, sorted by run id."""
        return pd.DataFrame([self._rows[k] for k in sorted(self._rows)])

    def flush(self) -> None:
        """Write both tables atomically (no-op without rows)."""
        if not self._rows:
            return
        frame = self.frame()
        parquet = self.out / RESULTS_PARQUET
        tmp = parquet.with_name(f'.{parquet.name}.tmp')
        frame.to_parquet(tmp, index=False, engine='pyarrow')
        os.replace(tmp, parquet)
        _replace_text(self.out / RESULTS_CSV, frame.to_csv(index=False, float_format='%.17g'))


def read_results(out: Path) -> pd.DataFrame:
    """The results table of a campaign folder."""
    path = Path(out) / RESULTS_PARQUET
    if not path.exists():
        raise ResumeError(f'{path}: no results (run the campaign first)')
    return pd.read_parquet(path)
