"""The numba cache is dropped exactly when a kernel package's sources changed."""

from __future__ import annotations

from pathlib import Path

from positioner_bringup.warm_kernels import drop_stale_cache, sources_digest


def _package(root: Path, name: str) -> Path:
    package = root / name
    (package / '__pycache__').mkdir(parents=True)
    (package / 'kernel.py').write_text('X = 1\n', encoding='utf8')
    return package


def _cache_files(package: Path) -> None:
    for suffix in ('nbi', 'nbc'):
        (package / '__pycache__' / f'kernel.step-1.py311.{suffix}').write_bytes(b'code')
    (package / '__pycache__' / 'kernel.cpython-311.pyc').write_bytes(b'pyc')


def test_first_run_drops_every_cached_kernel_and_keeps_bytecode(tmp_path: Path) -> None:
    packages = [_package(tmp_path, 'a'), _package(tmp_path, 'b')]
    for package in packages:
        _cache_files(package)
    assert drop_stale_cache(packages) == 4
    for package in packages:
        assert sorted(p.suffix for p in (package / '__pycache__').iterdir()) in (
            ['.pyc', '.sha256'],
            ['.pyc'],
        )


def test_unchanged_sources_keep_the_cache(tmp_path: Path) -> None:
    packages = [_package(tmp_path, 'a'), _package(tmp_path, 'b')]
    drop_stale_cache(packages)
    _cache_files(packages[1])
    assert drop_stale_cache(packages) == 0
    assert len(list((packages[1] / '__pycache__').glob('*.nb?'))) == 2


def test_an_edit_in_another_package_drops_the_cache_of_all(tmp_path: Path) -> None:
    packages = [_package(tmp_path, 'a'), _package(tmp_path, 'b')]
    drop_stale_cache(packages)
    _cache_files(packages[0])
    before = sources_digest(packages)
    (packages[1] / 'kernel.py').write_text('X = 2\n', encoding='utf8')
    assert sources_digest(packages) != before
    assert drop_stale_cache(packages) == 2
