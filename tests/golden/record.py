"""Re-record the golden bags of the replay regression (``tests/golden/*/``).

Usage (from the repo root, after ``source ros2_ws/activate``)::

    python tests/golden/record.py            # every golden bag
    python tests/golden/record.py z_ramp_1500ms  # one

Each bag is recorded from the simulated stage by OUR recorder through the graph runner
(``positioner run EXPERIMENT --duration S --seed N --topology composed --clock lockstep``),
then trimmed to :data:`KEPT` and rewritten zstd-compressed. Trimming also puts the messages in
*causal* order: every message by header stamp (sim time), a setpoint before the sensor sample
with the same stamp. In the composed lockstep run the controller's step for sample ``k`` used
the setpoint published at the same ``/clock`` tick, but the recorder saw that setpoint after
the sample; the player replays in file order, so without the reordering a replay would pair
sample ``k`` with setpoint ``k - 1``. Log times are kept (made non-decreasing).

The bag metadata (``custom_data``) carries everything it was recorded with: the runner's own
keys (experiment, controller, seed, duration_s, trajectory, overrides, git_commit, ...) plus
``golden_name``, ``record_command``, ``golden_kept_topics`` and ``params_<node>`` (the
node params files of that commit, as JSON).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import yaml

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent.parent
CONFIG = ROOT / 'src' / 'positioner_bringup' / 'config'
SENSORS = '/positioner/sensors'
SETPOINT = '/positioner/setpoint'
KEPT = (
    SENSORS,
    SETPOINT,
    '/positioner/state',
    '/positioner/coil_currents',
    '/positioner/controller/status',
)
ORDER = {SETPOINT: 0, SENSORS: 1}
"""At equal header stamps: the setpoint, then the sample, then the outputs it caused."""

GOLDEN: dict[str, dict[str, str | float | int]] = {
    'z_ramp_1500ms': {'experiment': 'z_ramp', 'duration_s': 1.5, 'seed': 0, 'controller': 'asmc'},
    'y_sine_1s': {'experiment': 'y_sine', 'duration_s': 1.0, 'seed': 7, 'controller': 'asmc'},
}


def run_command(spec: dict[str, str | float | int], runs_dir: Path) -> list[str]:
    """The ``positioner run`` command line of one golden bag."""
    return [
        'positioner',
        'run',
        str(spec['experiment']),
        '--duration',
        str(spec['duration_s']),
        '--seed',
        str(spec['seed']),
        '--controller',
        str(spec['controller']),
        '--topology',
        'composed',
        '--clock',
        'lockstep',
        '--runs-dir',
        str(runs_dir),
    ]


def _stamp_ns(msg: object) -> int:
    stamp = msg.header.stamp  # type: ignore[attr-defined]
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def trim(source: Path, target: Path, extra: dict[str, str]) -> int:
    """Copy :data:`KEPT` of ``source`` into a zstd bag ``target`` in causal order; count."""
    from positioner_bag import open_bag
    from positioner_bag.writer import BagWriter

    bag = open_bag(source)
    decoded = bag.messages(list(KEPT), decode=True)
    raw = bag.messages(list(KEPT), decode=False)
    items = [
        (_stamp_ns(d.data), ORDER.get(d.topic, 2), i, r.topic, r.stamp_ns, bytes(r.data))
        for i, (d, r) in enumerate(zip(decoded, raw, strict=True))
    ]
    items.sort()
    custom = {**bag.custom_data, **extra}
    description = custom.pop('description', '')
    with BagWriter(target, compression='zstd', description=description, custom_data=custom) as out:
        for topic in KEPT:
            info = bag.topics[topic]
            out.add_topic(topic, info.msgtype, info.qos_profiles)
        log_ns = 0
        for _, _, _, topic, stamp_ns, data in items:
            log_ns = max(log_ns, stamp_ns)
            out.write_serialized(topic, data, log_ns)
        return out.message_count


def record(name: str, work: Path) -> Path:
    """Record one golden bag into ``tests/golden/<name>`` (replacing it); its path."""
    spec = GOLDEN[name]
    command = run_command(spec, work)
    env = dict(os.environ)
    env.setdefault('ROS_DOMAIN_ID', str(150 + os.getpid() % 60))
    result = subprocess.run(
        command, env=env, capture_output=True, text=True, check=False, timeout=600
    )
    if result.returncode != 0:
        raise SystemExit(
            f'{name}: {" ".join(command)} failed ({result.returncode}):\n{result.stderr[-2000:]}'
        )
    run_dir = Path(result.stdout.strip().splitlines()[-1])
    extra = {
        'golden_name': name,
        'record_command': f'python tests/golden/record.py {name}  # runs: '
        + ' '.join(command[:-2]),
        'golden_kept_topics': ','.join(KEPT),
        'golden_order': 'header stamp, setpoint before sensors at equal stamps',
    }
    for path in sorted(CONFIG.glob('*.yaml')):
        extra[f'params_{path.stem}'] = json.dumps(yaml.safe_load(path.read_text('utf8')))
    target = HERE / name
    if target.exists():
        shutil.rmtree(target)
    count = trim(run_dir / 'bag', target, extra)
    size = sum(p.stat().st_size for p in target.iterdir())
    print(f'{name}: {count} messages, {size / 1e6:.2f} MB -> {target}')
    return target


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        'names',
        nargs='*',
        choices=[[], *GOLDEN],
        default=[],
        help=f'golden bags to re-record (default all: {", ".join(GOLDEN)})',
    )
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix='golden-') as work:
        for name in args.names or list(GOLDEN):
            record(name, Path(work))
    return 0


if __name__ == '__main__':
    sys.exit(main())
