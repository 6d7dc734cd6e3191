"""The compiled per-sample step of the coil-force monitor (``estimation.coil_force_monitor``).

One call per sample: the monitor's own input-aware filter (the compiled step of
``estimation.model_step``), then the windows' smoothing, baselines and spreads and the
per-coil test of the monitor's module docstring (numba, on-disk cache; plain Python when numba
is missing, same results).
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from positioner_control.estimation.model_step import (
    M_STATE,
    MODE_CORRECT,
    MODE_RESET,
    OUT_ROWS,
    model_filter_step,
)
from positioner_control.estimation.sensor_model import FloatArray
from positioner_runtime.jit import njit

AXES = 6
IntArray = npt.NDArray[np.int64]
BoolArray = npt.NDArray[np.bool_]
L_MIN_MISSING, L_MAX_MISSING, L_MAX_MISFIT, L_Z, L_FREEZE, L_CONFIRM, L_SETTLE, L_VERIFY = range(8)
"""Entries of the step's ``limits``."""
LIMITS = 8
C_STARTED, C_ENABLED = range(2)
"""Entries of the step's ``counters``."""
SKIPPED, LEARNING, JUDGED = -1, 0, 1
"""What :func:`coil_force_step` did with the sample."""
SPREAD_FLOOR2 = 1e-24
"""Smallest squared spread per axis: a noiseless simulation divides by it."""


@njit
def _flying(pose: FloatArray, lower: FloatArray, upper: FloatArray) -> bool:
    for i in range(AXES):
        if not (lower[i] <= pose[i] <= upper[i]):  # False for NaN too
            return False
    return True


@njit
def _learn(
    window: int, error: FloatArray, rate: float, base: FloatArray, spread2: FloatArray
) -> None:
    for a in range(AXES):
        e = error[a]
        base[window, a] += rate * e
        spread2[window, a] += rate * (e * e - spread2[window, a])


@njit
def _still_missing(
    k: int, window: FloatArray, spread2: FloatArray, verify_rows: FloatArray, limits: FloatArray
) -> bool:
    """True when, with coil ``k`` left out, the force it was found missing is still missing:
    then an outside force caused it, not the coil (the monitor's module docstring)."""
    ss, es = 0.0, 0.0
    for a in range(AXES):
        weight = 1.0 / max(spread2[a], SPREAD_FLOOR2)
        v = verify_rows[k, a]
        r = window[a] - verify_rows[k, AXES + a]
        ss += weight * v * v
        es += weight * r * v
    if ss <= 0.0:
        return False
    alpha = es / ss
    return bool(alpha >= limits[L_MIN_MISSING] and alpha * np.sqrt(ss) >= 0.5 * limits[L_Z])


@njit
def coil_force_step(
    mem: FloatArray,
    mat: FloatArray,
    par: FloatArray,
    pose: FloatArray,
    usable: bool,
    lower: FloatArray,
    upper: FloatArray,
    current: FloatArray,
    signature: FloatArray,
    keep: FloatArray,
    rate: FloatArray,
    windows: FloatArray,
    base: FloatArray,
    spread2: FloatArray,
    frozen: IntArray,
    count: IntArray,
    failed: BoolArray,
    verify: IntArray,
    verify_rows: FloatArray,
    rise: IntArray,
    counters: IntArray,
    limits: FloatArray,
    missing: FloatArray,
    significance: FloatArray,
    new: BoolArray,
    cleared: BoolArray,
) -> int:
    """One sample; returns :data:`SKIPPED`, :data:`LEARNING` or :data:`JUDGED`.

    ``mem``, ``mat``, ``par``: the filter's (``model_filter_step``); ``pose`` (6,) and
    ``usable`` (valid and applied); ``lower``, ``upper`` (6,) the judged part of the travel;
    ``current`` (coils,) the currents acting (held since the previous sample);
    ``signature`` (6, coils) ``-M^-1 W``; per window ``keep`` and ``rate`` (windows,) the
    smoothing's and the baseline's factors; ``windows`` (windows, 6 + coils) the smoothed
    disturbance and currents; ``base``, ``spread2`` (windows, 6); ``frozen`` (windows,);
    ``count``, ``failed`` (coils,); ``verify`` (coils,) the samples left until a flagged
    coil's check, ``verify_rows`` (coils, 13) its missing force, the last window's baseline
    and its current when it was flagged (a flag is taken back only if the coil was left out,
    its current below a tenth of that); ``rise`` (coils,) the judged samples since the short
    window's significance of each coil's missing force was last below 1 (how long the onset
    of a fault found there has lasted); ``counters`` (:data:`C_STARTED`, :data:`C_ENABLED`);
    ``limits`` (``L_*``). Out: ``missing``, ``significance`` (coils,), ``new`` (the coils
    flagged at this sample) and ``cleared`` (the flags taken back at this sample).
    """
    coils = current.shape[0]
    nwin = keep.shape[0]
    for k in range(coils):
        new[k] = False
        cleared[k] = False
    if not (usable and _flying(pose, lower, upper)):
        counters[C_STARTED] = 0
        counters[C_ENABLED] = 0
        for k in range(coils):  # a pending check waits for the next judged samples
            count[k] = 0
            rise[k] = 0
            missing[k] = 0.0
            significance[k] = 0.0
        for w in range(nwin):
            frozen[w] = 0
            for a in range(AXES):
                base[w, a] = 0.0
                spread2[w, a] = 0.0
        return SKIPPED
    out = np.empty((OUT_ROWS, AXES))
    d = mem[M_STATE, 2 * AXES : 3 * AXES]
    if counters[C_STARTED] == 0:
        model_filter_step(mem, mat, par, pose, 0, MODE_RESET, out)
        counters[C_STARTED] = 1
        for w in range(nwin):
            for a in range(AXES):
                windows[w, a] = 0.0
            for k in range(coils):
                windows[w, AXES + k] = current[k]
    else:
        model_filter_step(mem, mat, par, pose, 1, MODE_CORRECT, out)
    counters[C_ENABLED] += 1
    error = np.empty((nwin, AXES))
    for w in range(nwin):
        f = keep[w]
        for a in range(AXES):
            windows[w, a] = f * windows[w, a] + (1.0 - f) * d[a]
            error[w, a] = windows[w, a] - base[w, a]
        for k in range(coils):
            windows[w, AXES + k] = f * windows[w, AXES + k] + (1.0 - f) * current[k]
    enabled = counters[C_ENABLED]
    if enabled <= limits[L_SETTLE]:
        for w in range(nwin):
            _learn(w, error[w], 1.0 / enabled, base, spread2)
        return LEARNING
    z_min = limits[L_Z]
    for k in range(coils):
        missing[k] = 0.0
        significance[k] = -1.0
    candidate = np.zeros(coils, dtype=np.bool_)
    for w in range(nwin):
        near = False
        ee = 0.0
        for a in range(AXES):
            ee += error[w, a] * error[w, a] / max(spread2[w, a], SPREAD_FLOOR2)
        for k in range(coils):
            ik = windows[w, AXES + k]
            ss, es = 0.0, 0.0
            for a in range(AXES):
                weight = 1.0 / max(spread2[w, a], SPREAD_FLOOR2)
                s = signature[a, k] * ik
                ss += weight * s * s
                es += weight * error[w, a] * s
            alpha = es / ss if ss > 0.0 else 0.0
            explained = alpha * es
            z = np.sqrt(explained) if explained > 0.0 else 0.0
            misfit = (ee - explained) / ee if ee > 0.0 else 1.0
            fits = limits[L_MIN_MISSING] <= alpha <= limits[L_MAX_MISSING]
            fits = fits and misfit <= limits[L_MAX_MISFIT]
            if w == 0:
                rise[k] = rise[k] + 1 if alpha > 0.0 and z >= 1.0 else 0
            if fits and z >= z_min:
                candidate[k] = True
            if fits and z >= 0.5 * z_min:
                near = True
            if (fits and z > significance[k]) or (w == 0 and significance[k] < 0.0):
                missing[k] = alpha
                significance[k] = z if fits else 0.0
        if near and frozen[w] < limits[L_FREEZE]:
            frozen[w] += 1
        else:
            frozen[w] = 0
            _learn(w, error[w], rate[w], base, spread2)
    last = nwin - 1
    for k in range(coils):
        count[k] = count[k] + 1 if candidate[k] else 0
        if count[k] >= limits[L_CONFIRM] and not failed[k]:
            failed[k] = True
            new[k] = True
            verify[k] = int(limits[L_VERIFY])
            for a in range(AXES):
                verify_rows[k, a] = signature[a, k] * windows[0, AXES + k]
                verify_rows[k, AXES + a] = base[last, a]
            verify_rows[k, 2 * AXES] = windows[0, AXES + k]
        elif verify[k] > 0:
            verify[k] -= 1
            left_out = abs(windows[0, AXES + k]) <= 0.1 * abs(verify_rows[k, 2 * AXES])
            if (
                verify[k] == 0
                and left_out
                and _still_missing(k, windows[last], spread2[last], verify_rows, limits)
            ):
                failed[k] = False
                cleared[k] = True
                counters[C_ENABLED] = 0  # learn the baseline again, with the force in it
    return JUDGED
