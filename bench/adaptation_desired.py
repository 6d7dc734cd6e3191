"""Experiment: eq. 24's A0 law with the desired velocity as its regressor (emulated, y axis).

The shipped law integrates ``S dX^T`` with the estimated velocity, whose noise S carries too
(S = dE + Lambda E), so the product is biased (docs/control.md, "Adaptation cases"). The
desired-compensation form (Sadegh and Horowitz) puts ``dX_d`` in place of ``dX`` in the model
term of eq. 19 and in eq. 24; the difference ``A0 (dX - dX_d) = A0 dE`` is linear in the error
and is dominated by the ``K S`` term of eq. 19 when K is large against ``|A0|``.

Emulated here without touching the law: the ASMC keeps its shipped laws and nominal A0; an
extra estimate ``dA`` of the y-y entry of A0 adds ``-dA dX_d,y`` to the setpoint acceleration
(eq. 19's bracket: the model term on the desired velocity) and follows
``d(dA)/dt = g (S_y dX_d,y - s dA)`` from ``bench_adaptation.SETTLE_S`` on, with ``g s`` =
:data:`LEAK_1_S` (a 100 s leak) so that explicit Euler's keep factor ``1 - dt g s`` stays
near 1 at every ``g``. ``python -m bench.adaptation_desired`` prints the damping cases of
``bench_adaptation`` at the gains of :data:`GAINS`.
"""

from __future__ import annotations

import copy
from typing import Any

import numpy as np

from bench import bench_adaptation as cases
from positioner_control.control import ControllerConfig, SetpointSample, make_controller
from positioner_description import Stage, load_stage

GAINS = (0.0, 3e7, 1e8, 3e8)
"""The emulated law's gain g [1/m^2]: ``d(dA)/dt`` [1/s^2] per ``S_y dX_d,y`` [m^2/s^2]."""
LEAK_1_S = 1e-2
"""``g s`` of the emulated law's leak [1/s]."""


def run(stage: Stage, case: cases.Case, gain: float, estimator: Any) -> tuple[float, ...]:
    """(y RMS before, peak after, IAE after [um, um s], the y-y entry of A0 at the end [1/s])."""
    from positioner_sim import PlantChange, SimConfig, Simulator, equilibrium_currents

    pose = np.array(stage.operating_pose)
    changes = tuple(PlantChange(p, f, cases.CHANGE_S, r) for p, f, r in case.changes)
    sim = Simulator(
        stage,
        SimConfig(
            seed=cases.SEED,
            initial_pose=tuple(pose),
            initial_currents=tuple(equilibrium_currents(stage, pose)),
            plant_changes=changes,
        ),
    )
    controller = make_controller('asmc', stage, ControllerConfig())
    nominal = float(controller.adaptation.packed[1, 1])
    steps = int(round((cases.CHANGE_S + case.after_s) * cases.RATE_HZ))
    targets = cases._setpoints(stage, case.trajectory, steps)
    first, change = int(cases.SETTLE_S * cases.RATE_HZ), int(cases.CHANGE_S * cases.RATE_HZ)
    errors = np.empty(steps)
    sample, delta = sim.sample(), 0.0
    dt = 1.0 / cases.RATE_HZ
    for k in range(steps):
        est = estimator.update(sample.distance, sample.status, sample.time_s)
        acceleration = targets[k, 2].copy()
        acceleration[1] -= delta * targets[k, 1, 1]
        target = SetpointSample(targets[k, 0], targets[k, 1], acceleration)
        out = controller.step(est.pose, est.velocity, target, est.valid)
        if k >= first and not out.adaptation_frozen:
            drive = out.sliding_surface[1] * targets[k, 1, 1]
            delta += dt * (gain * drive - LEAK_1_S * delta)
        sample = sim.step(out.currents)
        errors[k] = (sim.true_pose - targets[k + 1, 0])[1] * 1e6
    before, after = errors[first:change], errors[change:]
    return (
        float(np.sqrt(np.mean(before**2))),
        float(np.max(np.abs(after))),
        float(np.sum(np.abs(after)) * dt),
        nominal + delta,
    )


def main() -> None:
    """Print the damping cases' table (Markdown)."""
    from positioner_control.estimation import PoseEstimator

    stage = load_stage()
    estimator = PoseEstimator(stage)
    print(
        '| case | g | y RMS before [um] | y peak after [um] | y IAE after [um s] | A0 yy [1/s] |'
    )
    print('|---|---|---|---|---|---|')
    for case in cases.CASES:
        if not case.name.startswith('damping'):
            continue
        for gain in GAINS:
            before, peak, iae, a0 = run(stage, case, gain, copy.deepcopy(estimator))
            print(f'| {case.name} | {gain:g} | {before:.2f} | {peak:.2f} | {iae:.3g} | {a0:.2f} |')


if __name__ == '__main__':
    main()
