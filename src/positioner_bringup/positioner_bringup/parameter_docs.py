"""Every node's parameter table, and the command that writes ``docs/parameters.md`` from them.

``python -m positioner_bringup.parameter_docs --write`` renders :data:`NODE_TABLES` (one
section per node, :mod:`positioner_runtime.parameter_docs`) into ``docs/parameters.md``;
``--check`` exits 1 when the file differs. Pure (no rclpy).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from positioner_bringup.graph import NODES
from positioner_bringup.parameters import (
    LOOP_PARAMETERS,
    PLAYER_PARAMETERS,
    RECORDER_PARAMETERS,
)
from positioner_control.parameters import (
    CONTROLLER_PARAMETERS,
    POSE_ESTIMATOR_PARAMETERS,
    TRAJECTORY_PARAMETERS,
)
from positioner_driver.parameters import PARAMETERS as DRIVER_PARAMETERS
from positioner_runtime.parameter_docs import NodeTable, render_document
from positioner_runtime.parameter_spec import ParameterSpec
from positioner_sim.parameters import PARAMETERS as SIM_PARAMETERS

DOCS_PATH = Path('docs') / 'parameters.md'
"""The generated page, relative to the repository root."""

STANDARD_PARAMETERS = frozenset({'use_sim_time'})
"""Parameters every rclpy node declares itself (a params file may set them)."""


def _table(
    node: str, summary: str, package: str, name: str, specs: tuple[ParameterSpec, ...]
) -> NodeTable:
    return NodeTable(
        node=node,
        summary=summary,
        table=f'src/{package}/{package}/parameters.py',
        table_name=name,
        params_file=f'src/positioner_bringup/config/{NODES[node].params_file}',
        specs=specs,
    )


NODE_TABLES: tuple[NodeTable, ...] = (
    _table(
        'sim',
        'The simulated stage (plant eq. 1-8 and sensors); all read-only.',
        'positioner_sim',
        'PARAMETERS',
        SIM_PARAMETERS,
    ),
    _table(
        'driver',
        'The DAQ driver and its safety layer (lifecycle node); all read-only.',
        'positioner_driver',
        'PARAMETERS',
        DRIVER_PARAMETERS,
    ),
    _table(
        'pose_estimator',
        'Sensors to pose and velocity (Gauss-Newton inverse of the sensor model, Kalman '
        'filter); all read-only.',
        'positioner_control',
        'POSE_ESTIMATOR_PARAMETERS',
        POSE_ESTIMATOR_PARAMETERS,
    ),
    _table(
        'controller',
        'The adaptive sliding-mode controller (eq. 17-24) and allocation (eq. 9); the gains '
        'and the control law take live changes, each range-checked.',
        'positioner_control',
        'CONTROLLER_PARAMETERS',
        CONTROLLER_PARAMETERS,
    ),
    _table(
        'trajectory',
        'Setpoints from a paper preset or a named profile (docs/setpoints.md); all read '
        'once at start. Profile parameters may also come as `param.<name>`.',
        'positioner_control',
        'TRAJECTORY_PARAMETERS',
        TRAJECTORY_PARAMETERS,
    ),
    _table(
        'recorder',
        'Records topics into an MCAP bag; all read-only.',
        'positioner_bringup',
        'RECORDER_PARAMETERS',
        RECORDER_PARAMETERS,
    ),
    _table(
        'player',
        'Publishes a bag back; all read-only.',
        'positioner_bringup',
        'PLAYER_PARAMETERS',
        PLAYER_PARAMETERS,
    ),
    _table(
        'loop',
        'The loop host (stage, pose_estimator and controller in one loop); all read-only. '
        'Its components read the tables of sim or driver, pose_estimator and controller.',
        'positioner_bringup',
        'LOOP_PARAMETERS',
        LOOP_PARAMETERS,
    ),
)
"""The eight nodes, in the order of the page."""

INTRO = """
Generated from the parameter tables by `python -m positioner_bringup.parameter_docs --write`:
do not edit by hand (a test fails when this page and the tables differ).

Each node declares every row once, with its description, range or choices as the ROS
parameter descriptor (`ros2 param describe <node> <name>` shows the same). Read-only rows are
read once at start; set them in the node's params file, with `--param node.name=value`
(`positioner run`) or `-p name:=value` (`ros2 run`). A unit `1` means dimensionless; a range
given as text is checked by the node itself.
"""


def render() -> str:
    """The whole ``docs/parameters.md``."""
    return render_document(NODE_TABLES, INTRO)


def repository_root() -> Path:
    """The source tree's root (this module lives in ``src/positioner_bringup/...``)."""
    return Path(__file__).resolve().parents[3]


def main(argv: list[str] | None = None) -> int:
    """Write (``--write``) or check (``--check``) ``docs/parameters.md``; else print it."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    action = parser.add_mutually_exclusive_group()
    action.add_argument('--write', action='store_true', help='write docs/parameters.md')
    action.add_argument(
        '--check', action='store_true', help='exit 1 if docs/parameters.md is not up to date'
    )
    parser.add_argument(
        '--output', type=Path, default=None, help='the file (default: docs/parameters.md)'
    )
    args = parser.parse_args(argv)
    path = args.output or repository_root() / DOCS_PATH
    text = render()
    if args.write:
        path.write_text(text, 'utf8')
        print(f'wrote {path}')
    elif args.check:
        if not path.is_file() or path.read_text('utf8') != text:
            print(f'{path} is not up to date: run with --write', file=sys.stderr)
            return 1
    else:
        sys.stdout.write(text)
    return 0


if __name__ == '__main__':
    sys.exit(main())
