"""Report image links are relative to the report file, wherever the run folder and shell are."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from positioner_analysis import RunData
from positioner_analysis.outputs import make_run_dir, write_run_outputs
from positioner_analysis.report import relative_link

MD_IMAGE = re.compile(r'!\[[^\]]*\]\(([^)]+)\)')
HTML_IMAGE = re.compile(r'<img src="([^"]+)"')


def hold_run() -> RunData:
    """Two seconds at the hover pose with a small constant error and currents."""
    t = np.arange(0.0, 2.0, 1e-3)
    sp = np.zeros((t.size, 6))
    sp[:, 2] = 2e-3
    return RunData.from_arrays(
        t, sp + 1e-6, sp, currents=np.full((t.size, 8), 0.05), experiment='hold'
    )


@pytest.mark.parametrize('absolute', [False, True])
@pytest.mark.parametrize('nesting', [('runs',), ('lab', 'runs', 'nested')])
def test_report_images_resolve_from_the_report_not_from_the_working_directory(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, absolute: bool, nesting: tuple[str, ...]
) -> None:
    shell = tmp_path / 'shell' / 'deep'
    shell.mkdir(parents=True)
    monkeypatch.chdir(shell)
    root = Path(tmp_path, *nesting) if absolute else Path('..', '..', *nesting)
    report = write_run_outputs(make_run_dir(root, 'hold'), hold_run(), 'hold', 'asmc')
    markdown = MD_IMAGE.findall(report.read_text('utf8'))
    html = HTML_IMAGE.findall((report.parent / 'report.html').read_text('utf8'))
    assert len(markdown) >= 3 and markdown == html
    for link in markdown:
        assert not Path(link).is_absolute()
        assert (report.parent / link).is_file(), f'{link} does not resolve from {report.parent}'
    assert all(link.startswith('plots/') for link in markdown)


@pytest.mark.parametrize(
    ('target', 'report_dir', 'expected'),
    [
        ('runs/a/plots/p.png', 'runs/a', 'plots/p.png'),
        ('runs/a/b/report.md', 'runs/a', 'b/report.md'),
        ('runs/b/plots/p.png', 'runs/a', '../b/plots/p.png'),
        ('{root}/runs/a/plots/p.png', 'runs/a', 'plots/p.png'),
        ('runs/a/plots/p.png', '{root}/runs/a', 'plots/p.png'),
    ],
)
def test_relative_link_is_relative_to_the_report_folder_for_relative_and_absolute_paths(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, target: str, report_dir: str, expected: str
) -> None:
    monkeypatch.chdir(tmp_path)
    root = str(tmp_path)
    assert relative_link(target.format(root=root), report_dir.format(root=root)) == expected
