"""Export the aligned time series of a run: CSV (always) and a pandas DataFrame (optional)."""

from __future__ import annotations

import importlib
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from positioner_description import Stage, load_stage

from .errors import OptionalDependencyError
from .metrics import coil_powers
from .rundata import AXES, COILS, RunData


def timeseries_columns(
    run: RunData, stage: Stage | None = None
) -> dict[str, npt.NDArray[np.float64]]:
    """The aligned series by column name, SI units in the names' suffixes.

    Columns: ``t_s``, ``valid``, ``sample_index``, ``<axis>`` (estimate), ``sp_<axis>``,
    ``err_<axis>``, ``truth_<axis>`` (if any), ``i_<coil>_a``, ``coil_power_w`` and the scalar
    controller-status fields ``status_<field>``.
    """
    stage = stage or load_stage()
    cols: dict[str, npt.NDArray[np.float64]] = {
        't_s': run.t_s,
        'valid': run.valid.astype(np.float64),
        'sample_index': run.sample_index.astype(np.float64),
    }
    error = run.error('estimate')
    for a, axis in enumerate(AXES):
        cols[axis] = run.pose[:, a]
        cols[f'sp_{axis}'] = run.setpoint_pose[:, a]
        cols[f'err_{axis}'] = error[:, a]
    if run.truth_pose is not None:
        for a, axis in enumerate(AXES):
            cols[f'truth_{axis}'] = run.truth_pose[:, a]
    for c, coil in enumerate(COILS):
        cols[f'i_{coil}_a'] = run.currents[:, c]
    cols['coil_power_w'] = coil_powers(stage, run.currents)
    for name, values in run.status.items():
        if values.ndim == 1:
            cols[f'status_{name}'] = values
    return cols


def write_timeseries_csv(run: RunData, path: Path | str, stage: Stage | None = None) -> Path:
    """Write :func:`timeseries_columns` as CSV (header row, one row per state, NaN as ``nan``)."""
    cols = timeseries_columns(run, stage)
    target = Path(path)
    table = np.column_stack(list(cols.values())) if run.n else np.zeros((0, len(cols)))
    np.savetxt(target, table, fmt='%.12g', delimiter=',', header=','.join(cols), comments='')
    return target


def to_dataframe(run: RunData, stage: Stage | None = None) -> Any:
    """The aligned series as a ``pandas.DataFrame`` indexed by ``t_s`` (typed Any: optional).

    Raises
    ------
    OptionalDependencyError
        pandas is not installed (``pip install pandas``).
    """
    try:
        pd = importlib.import_module('pandas')
    except ImportError as exc:
        raise OptionalDependencyError(
            'to_dataframe needs pandas, which is not installed: pip install pandas '
            '(or use write_timeseries_csv / timeseries_columns)'
        ) from exc
    cols: dict[str, Any] = dict(timeseries_columns(run, stage))
    return pd.DataFrame(cols).set_index('t_s')
