"""What the machine itself allows: hypervisor steal time and the gaps of a lone busy loop.

Used by :mod:`bench.bench_realtime`: every realtime measurement reports the steal time of each
vCPU during its loop, and ``python -m bench realtime`` starts with the gaps a busy loop alone on
one vCPU sees (the floor no software on that CPU can go below).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np


def steal_ms() -> list[float]:
    """Time the hypervisor ran something else while each vCPU wanted to run [ms], so far.

    The ``steal`` column of every ``cpuN`` line of ``/proc/stat`` (in USER_HZ ticks, 10 ms
    here); empty where there is no such file.
    """
    tick_ms = 1000.0 / os.sysconf('SC_CLK_TCK')
    try:
        lines = Path('/proc/stat').read_text('utf8').splitlines()
    except OSError:
        return []
    return [
        float(line.split()[8]) * tick_ms
        for line in lines
        if line.startswith('cpu') and line[3:4].isdigit()
    ]


def steal_since(before: list[float]) -> list[float]:
    """Steal time per vCPU [ms] since ``before`` (a :func:`steal_ms` reading)."""
    return [after - was for was, after in zip(before, steal_ms(), strict=True)]


VCPU_GAPS = """
import json, sys, time
seconds = float(sys.argv[1])
gaps = []
start = last = time.perf_counter()
while last - start < seconds:
    now = time.perf_counter()
    if now - last > 0.5e-3:
        gaps.append(now - last)
    last = now
print(json.dumps(gaps))
"""


def measure_vcpu_gaps(cpus: list[int], seconds: float) -> dict[str, Any]:
    """The machine's own floor: a busy loop on each of ``cpus`` at once; its gaps > 0.5 ms.

    A gap is time the loop did not run although it never waits: the vCPU was preempted (by the
    host, or by an interrupt). Nothing on that CPU can answer within a period shorter than the
    longest gap. One CPU alone is what a loop pinned to it faces; all of them at once is what a
    loop spread over them faces when they are all busy.
    """
    steal0 = steal_ms()
    loops = [
        subprocess.Popen(
            ['taskset', '-c', str(cpu), sys.executable, '-c', VCPU_GAPS, str(seconds)],
            stdout=subprocess.PIPE,
            text=True,
        )
        for cpu in cpus
    ]
    gaps_ms: dict[int, list[float]] = {}
    for cpu, loop in zip(cpus, loops, strict=True):
        out, _ = loop.communicate(timeout=seconds + 60)
        gaps = np.array(json.loads(out)) * 1e3
        gaps_ms[cpu] = sorted(gaps.round(2).tolist(), reverse=True)
    return {
        'cpus': list(cpus),
        'seconds': seconds,
        'gaps_ms': gaps_ms,
        'steal_ms': steal_since(steal0),
        'loadavg': os.getloadavg()[0],
    }
