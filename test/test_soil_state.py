"""
Soil state files that cannot hurt the model: hostile files, atomic saves, round trips.

Every hostile file must raise SoilStateError (never another exception, never a hang)
and leave the loading model byte for byte as it was (issue 12, section 5).
"""

from __future__ import annotations

from collections.abc import Callable
import dataclasses
import errno
import io
import os
from pathlib import Path
import subprocess
import sys
import threading
import tracemalloc
from typing import Any
import zipfile

import numpy as np
import pytest
from terrain_soil.core import soil_state
from terrain_soil.core.grid import SoilGrid, SoilStateError as GridSoilStateError
from terrain_soil.core.model import TerrainModel
from terrain_soil.core.soil_state import (
    MAX_DENSITY_KG_M3,
    read_soil_state,
    remove_stale_temporaries,
    SoilState,
    SoilStateError,
    write_soil_state,
)
from test_model import drive_straight, single_wheel_params

# A guard against a regression that blocks: far longer than any read here takes.
HANG_GUARD_S = 20.0


def _drive(model: TerrainModel, seconds: float = 0.3, **kwargs: Any) -> list:
    states: list = []
    drive_straight(model, seconds=seconds, wheel_states=states, **kwargs)
    return states


@pytest.fixture(scope='module')
def saved(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, bytes]:
    """Save one tire's state after a short drive with a turn; return the file and its bytes."""
    model = TerrainModel(single_wheel_params())
    _drive(model, seconds=0.4, yaw_rate_rad_s=0.2)
    path = tmp_path_factory.mktemp('saved') / 'soil.npz'
    model.save_state(path)
    return path, path.read_bytes()


@pytest.fixture
def model() -> TerrainModel:
    """Build a model with ruts of its own, which a refused load must leave alone."""
    m = TerrainModel(single_wheel_params())
    _drive(m, seconds=0.2, start=(3.0, 1.0))
    return m


def _fingerprint(model: TerrainModel) -> dict[str, Any]:
    grid = model.grid
    n = grid.n_tiles
    result = model.zero_result()
    return {
        'grid': grid,
        'state': grid.state[:n].tobytes(),
        'keys': grid.signature.tobytes() + grid.tile_keys_array().tobytes(),
        'time_s': model.time_s,
        'energy': result.energy_by_mechanism_j.tobytes(),
        'sinkage': result.sinkage_m.tobytes(),
        'stencils': model.stencils,
    }


def _assert_refused(model: TerrainModel, path: Path, match: str | None = None) -> SoilStateError:
    before = _fingerprint(model)
    with pytest.raises(SoilStateError, match=match) as info:
        model.load_state(path)
    message = str(info.value)
    assert '\n' not in message and str(path) in message
    after = _fingerprint(model)
    assert after['grid'] is before['grid'] and after['stencils'] is before['stencils']
    for key in before:
        assert after[key] == before[key], key
    return info.value


def _arrays(path: Path) -> dict[str, np.ndarray]:
    with np.load(path) as data:
        return {k: data[k] for k in data.files}


def _old_file(path: Path, source: Path, *, drop: tuple[str, ...] = (), **changes: Any) -> Path:
    """Write a format-1 file (no digest) from ``source``'s arrays with ``changes``."""
    arrays = _arrays(source)
    arrays['format'] = np.array(1)
    arrays.update(changes)
    for name in drop:
        arrays.pop(name)
    np.savez_compressed(path, **arrays)
    return path


# --- damaged files -----------------------------------------------------------------------------
def _offsets(size: int, count: int) -> list[int]:
    return sorted({int(v) for v in np.linspace(0, size - 1, count)} | {size - 65, size - 64})


def test_truncated_files_are_refused(saved, model, tmp_path):
    _, data = saved
    cuts = [0, 3, 30, 100] + _offsets(len(data), 24)
    for cut in cuts:
        path = tmp_path / f'cut{cut}.npz'
        path.write_bytes(data[:cut])
        _assert_refused(model, path)


def test_one_flipped_byte_anywhere_is_refused(saved, model, tmp_path):
    _, data = saved
    path = tmp_path / 'flipped.npz'
    # Every 37th byte (a few hundred cases) and the ends: headers, data, directory, digest.
    for offset in sorted(set(range(0, len(data), 37)) | set(_offsets(len(data), 8))):
        damaged = bytearray(data)
        damaged[offset] ^= 0x20
        path.write_bytes(bytes(damaged))
        _assert_refused(model, path)


def test_a_flipped_digest_mark_is_refused_not_read_as_old(saved, model, tmp_path):
    _, data = saved
    damaged = bytearray(data)
    damaged[-70] ^= 0x01
    path = tmp_path / 'mark.npz'
    path.write_bytes(bytes(damaged))
    _assert_refused(model, path, 'lost its checksum')


def test_an_npy_and_garbage_are_refused(saved, model, tmp_path):
    npy = tmp_path / 'soil.npz'
    with open(npy, 'wb') as handle:
        np.save(handle, _arrays(saved[0])['density'])
    _assert_refused(model, npy, r'single \.npy array')
    junk = tmp_path / 'junk.npz'
    junk.write_text('not a state')
    _assert_refused(model, junk, 'not a terrain_soil state')
    empty = tmp_path / 'empty.npz'
    empty.write_bytes(b'')
    _assert_refused(model, empty, 'is empty')
    other_zip = tmp_path / 'other.npz'
    with zipfile.ZipFile(other_zip, 'w') as zf:
        zf.writestr('readme.txt', 'hello')
    _assert_refused(model, other_zip, 'not arrays')


# --- wrong contents (format-1 files: no digest, so only the validation stands guard) ---------
def _bad_contents(src: dict[str, np.ndarray]) -> list[tuple[str, dict[str, Any], str]]:
    rho, plastic, stress = src['density'], src['plastic_density'], src['max_stress']
    keys = src['tile_keys']

    def with_value(a: np.ndarray, v: float) -> np.ndarray:
        a = a.copy()
        a[0, 0, 0] = v
        return a

    return [
        ('1-D keys', {'tile_keys': keys.ravel()}, 'tile.keys'),
        ('float keys', {'tile_keys': keys.astype(float)}, 'tile.keys'),
        ('3 columns', {'tile_keys': np.zeros((len(keys), 3), np.int64)}, 'tile.keys'),
        ('duplicate keys', {'tile_keys': np.vstack([keys[:1]] * len(keys))}, 'duplicated'),
        ('huge keys', {'tile_keys': keys + 2**60}, 'range'),
        ('nan density', {'density': with_value(rho, np.nan)}, 'not finite'),
        ('zero density', {'density': with_value(rho, 0.0)}, 'zero or below'),
        ('negative density', {'density': with_value(rho, -1.0)}, 'zero or below'),
        ('dense', {'density': rho * 0 + 2 * MAX_DENSITY_KG_M3}, 'above'),
        ('zero plastic', {'plastic_density': with_value(plastic, 0.0)}, 'zero or below'),
        ('plastic above', {'plastic_density': plastic * 1.01}, 'plastic'),
        ('inf stress', {'max_stress': with_value(stress, np.inf)}, 'not finite'),
        ('negative stress', {'max_stress': with_value(stress, -5.0)}, 'negative'),
        ('other layers', {'density': rho[:, :-1]}, 'density'),
        ('object array', {'density': np.array([None, 'x'], dtype=object)}, 'density'),
        ('float format', {'format': np.array(1.0)}, 'format'),
        ('bad signature', {'signature': src['signature'][:-1]}, 'signature'),
        ('nan signature', {'signature': src['signature'] * np.nan}, 'signature'),
        ('nan time', {'model_time_s': np.array(np.nan)}, 'model time'),
        ('negative time', {'model_time_s': np.array(-1.0)}, 'model time'),
        ('inf energy', {'model_energy_j': src['model_energy_j'] + np.inf}, 'not finite'),
        ('nan sinkage', {'model_sinkage_m': src['model_sinkage_m'] * np.nan}, 'not finite'),
        ('energy shape', {'model_energy_j': src['model_energy_j'][:, :2].T}, 'energies'),
        ('names vs arrays', {'model_wheel_names': np.array(['a', 'b'])}, 'wheels'),
        ('extra array', {'surprise': np.zeros(3)}, 'unknown arrays'),
        ('unknown format', {'format': np.array(7)}, 'format 7'),
        ('digest-less format 2', {'format': np.array(2)}, 'lost its checksum'),
    ]


def test_wrong_contents_are_refused(saved, model, tmp_path):
    src = _arrays(saved[0])
    for label, changes, match in _bad_contents(src):
        path = _old_file(tmp_path / f'{label.replace(" ", "_")}.npz', saved[0], **changes)
        try:
            _assert_refused(model, path, match)
        except AssertionError as err:
            raise AssertionError(f'{label}: {err}') from err


@pytest.mark.parametrize(
    'drop', [('density',), ('format', 'signature'), ('model_energy_j',), ('model_wheel_names',)]
)
def test_missing_arrays_are_refused(saved, model, tmp_path, drop):
    path = _old_file(tmp_path / 'missing.npz', saved[0], drop=drop)
    _assert_refused(model, path, 'lacks')


def _crafted_zip(path: Path, members: dict[str, bytes]) -> Path:
    with zipfile.ZipFile(path, 'w', zipfile.ZIP_DEFLATED) as zf:
        for name, payload in members.items():
            zf.writestr(f'{name}.npy', payload)
    return path


def _npy_header(shape: tuple[int, ...], dtype: str) -> bytes:
    buffer = io.BytesIO()
    np.lib.format.write_array_header_1_0(
        buffer, {'descr': dtype, 'fortran_order': False, 'shape': shape}
    )
    return np.lib.format.magic(1, 0) + buffer.getvalue()


def _npy(value: np.ndarray) -> bytes:
    buffer = io.BytesIO()
    np.save(buffer, value)
    return buffer.getvalue()


def test_a_million_tiles_in_a_crafted_header_allocate_nothing(saved, model, tmp_path):
    src = _arrays(saved[0])
    layers, cells = src['density'].shape[1:]
    big = 10**6
    members = {k: _npy(v) for k, v in src.items()}
    # Headers that promise 10^6 tiles (224 GiB of densities) over no data.
    members['tile_keys'] = _npy_header((big, 2), '<i8')
    for name in ('density', 'plastic_density', 'max_stress'):
        members[name] = _npy_header((big, layers, cells), '<f8')
    crafted = _crafted_zip(tmp_path / 'crafted.npz', members)
    # And real keys for 10^6 tiles (16 MB, compressed to little), with headers only after.
    members['tile_keys'] = _npy(np.zeros((big, 2), np.int64))
    real_keys = _crafted_zip(tmp_path / 'keys.npz', members)
    tracemalloc.start()
    try:
        _assert_refused(model, crafted)
        error = _assert_refused(model, real_keys)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak < 64 * 2**20, f'{peak / 2**20:.0f} MiB allocated to refuse a crafted file'
    assert 'tiles' in str(error) or 'bytes' in str(error)


def test_more_tiles_than_allowed_are_refused_before_reading(saved):
    n = read_soil_state(saved[0]).n_tiles
    assert n >= 2
    with pytest.raises(SoilStateError, match=f'holds {n} tiles, more than the 1 allowed'):
        read_soil_state(saved[0], max_tiles=1)


# --- not regular files ---------------------------------------------------------------------------
def _in_thread(call: Callable[[], Any]) -> BaseException | None:
    """Run ``call`` in a thread; return what it raised (None if it returned), or fail on a hang."""
    outcome: list[BaseException | None] = []

    def run() -> None:
        try:
            call()
        except BaseException as err:  # noqa: B902 - handed to the test
            outcome.append(err)
        else:
            outcome.append(None)

    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    thread.join(HANG_GUARD_S)
    if not outcome:
        pytest.fail(f'the read blocked for {HANG_GUARD_S} s')
    return outcome[0]


def test_a_fifo_is_refused_without_blocking(model, tmp_path):
    fifo = tmp_path / 'soil.npz'
    os.mkfifo(fifo)
    before = _fingerprint(model)
    try:
        error = _in_thread(lambda: model.load_state(fifo))
    finally:
        # Should a regression block in open(), a writer releases it so that the suite goes on.
        try:
            os.close(os.open(fifo, os.O_WRONLY | os.O_NONBLOCK))
        except OSError:
            pass
    assert isinstance(error, SoilStateError), error
    assert 'FIFO' in str(error) and str(fifo) in str(error)
    assert _fingerprint(model) == before


def test_folder_missing_and_device_have_their_own_messages(model, tmp_path):
    messages = {
        str(_assert_refused(model, tmp_path, 'is a folder')),
        str(_assert_refused(model, tmp_path / 'missing.npz', 'does not exist')),
        str(_assert_refused(model, tmp_path / 'no' / 'soil.npz', 'does not exist')),
        str(_assert_refused(model, Path('/dev/null'), 'device')),
    }
    assert len(messages) == 4


def test_a_file_in_place_of_a_folder_reads_as_missing(model, tmp_path):
    blocker = tmp_path / 'file'
    blocker.write_text('a file')
    _assert_refused(model, blocker / 'soil.npz', 'does not exist')


# --- round trips ---------------------------------------------------------------------------------
def test_round_trip_after_a_drive_restores_ruts_and_steps_on_identically(tmp_path):
    # Every tile in memory, none allocated ahead: the two grids' pools compare slot by slot.
    original = TerrainModel({'grid.resident_radius_m': 0.0})
    states = _drive(original, seconds=0.4, dt_s=0.01, yaw_rate_rad_s=0.1)
    path = tmp_path / 'soil.npz'
    original.save_state(path)
    # A model with ruts elsewhere and its own cached element indices at the same cells.
    loaded = TerrainModel({'grid.resident_radius_m': 0.0})
    _drive(loaded, seconds=0.1, dt_s=0.01, start=(40.0, -7.0))
    _drive(loaded, seconds=0.4, dt_s=0.01, yaw_rate_rad_s=0.1)
    assert loaded.load_state(path) is True
    state = read_soil_state(path)
    assert state.checksum_verified and state.has_model
    before, after = original.grid.columns(), loaded.grid.columns()
    for key in before:
        np.testing.assert_array_equal(after[key], before[key])
    assert loaded.time_s == original.time_s
    np.testing.assert_array_equal(
        loaded.zero_result().energy_by_mechanism_j, original.zero_result().energy_by_mechanism_j
    )
    # The same next steps, the first at the cells of the last one (cached topology).
    for wheels in [states[-1]] + states[:5]:
        a = original.step(0.01, wheels)
        b = loaded.step(0.01, wheels)
        np.testing.assert_array_equal(b.wheel_table(), a.wheel_table())
    n = original.grid.n_tiles
    assert loaded.grid.n_tiles == n
    np.testing.assert_array_equal(loaded.grid.state[:n], original.grid.state[:n])


def test_old_soil_only_file_loads_unverified_and_keeps_the_model_time(saved, tmp_path):
    path = _old_file(
        tmp_path / 'old.npz',
        saved[0],
        drop=tuple(k for k in _arrays(saved[0]) if k.startswith('model_')),
    )
    state = read_soil_state(path)
    assert not state.checksum_verified and not state.has_model
    model = TerrainModel(single_wheel_params())
    _drive(model, seconds=0.1, start=(9.0, 9.0))
    time_s = model.time_s
    assert model.load_state(path) is False
    assert model.time_s == time_s
    np.testing.assert_array_equal(
        model.grid.layout.to_columns(model.grid.density[: model.grid.n_tiles]),
        _arrays(saved[0])['density'],
    )
    model.step(0.005, _drive(TerrainModel(single_wheel_params()), seconds=0.005)[0])


def test_old_file_with_model_part_loads(saved, tmp_path):
    path = _old_file(tmp_path / 'old_model.npz', saved[0])
    model = TerrainModel(single_wheel_params())
    assert model.load_state(path) is True
    assert model.time_s == pytest.approx(0.4)
    assert not read_soil_state(path).checksum_verified


def test_grid_save_writes_a_soil_only_file(saved, tmp_path):
    model = TerrainModel(single_wheel_params())
    model.load_state(saved[0])
    path = tmp_path / 'grid.npz'
    model.grid.save(path, model.time_s, model.params['soil.time_constant_s'])
    state = read_soil_state(path)
    assert state.checksum_verified and not state.has_model
    assert TerrainModel(single_wheel_params()).load_state(path) is False


def test_a_state_of_another_grid_or_wheel_set_is_refused(saved, tmp_path):
    other_grid = TerrainModel(single_wheel_params(**{'grid.resolution_m': 0.1}))
    _drive(other_grid, seconds=0.05)
    _assert_refused(other_grid, saved[0], r'another grid \(resolution 0.05 in the file, 0.1 here')
    stryker = TerrainModel()
    _drive(stryker, seconds=0.05)
    _assert_refused(stryker, saved[0], 'saved for the wheels')


def test_a_failed_restore_keeps_the_old_grid(saved, model, monkeypatch):
    def no_memory(self: SoilGrid, state: SoilState, now_s: float) -> None:
        self.density[:] = 0.0
        raise MemoryError

    monkeypatch.setattr(SoilGrid, 'restore', no_memory)
    _assert_refused(model, saved[0], 'more than this memory holds')


# --- snapshots and writing ---------------------------------------------------------------
def test_a_snapshot_is_a_read_only_copy(model):
    state = model.snapshot_state()
    density = state.density_kg_m3.copy()
    _drive(model, seconds=0.1, start=(3.0, 1.0))
    np.testing.assert_array_equal(state.density_kg_m3, density)
    with pytest.raises(ValueError):
        state.density_kg_m3[0, 0, 0] = 1.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        state.time_s = 1.0  # type: ignore[misc]


def test_a_state_that_would_not_load_is_not_written(model, tmp_path):
    state = model.snapshot_state()
    bad = np.array(state.max_stress_pa)
    bad[0, 0, 0] = np.inf
    path = tmp_path / 'soil.npz'
    with pytest.raises(SoilStateError, match='not finite'):
        write_soil_state(dataclasses.replace(state, max_stress_pa=bad), path)
    assert list(tmp_path.iterdir()) == []


def _dead_pid() -> int:
    child = subprocess.Popen([sys.executable, '-c', 'pass'])
    child.wait()
    return child.pid


def test_stale_temporaries_of_killed_saves_are_removed(model, tmp_path):
    path = tmp_path / 'soil.npz'
    dead = _dead_pid()
    stale = tmp_path / f'.soil.npz.{dead}.k1ll3d_9.tmp'
    alive = tmp_path / f'.soil.npz.{os.getppid()}.inprogr.tmp'
    other_file = tmp_path / f'.other.npz.{dead}.abc.tmp'
    not_ours = tmp_path / 'soil.npz.tmp'
    for p in (stale, alive, other_file, not_ours):
        p.write_bytes(b'partial')
    model.save_state(path)
    assert not stale.exists()
    assert alive.exists() and other_file.exists() and not_ours.exists()
    assert read_soil_state(path).checksum_verified
    assert remove_stale_temporaries(path) == 0


@pytest.mark.parametrize('failure', [OSError(errno.ENOSPC, 'No space left'), KeyboardInterrupt()])
def test_a_failed_write_keeps_the_old_file_and_leaves_no_temporary(
    saved, model, tmp_path, monkeypatch, failure
):
    path = tmp_path / 'soil.npz'
    path.write_bytes(saved[1])
    real = soil_state._write_zip

    def fail_midway(handle, arrays):
        real(handle, arrays)
        handle.truncate(100)
        raise failure

    monkeypatch.setattr(soil_state, '_write_zip', fail_midway)
    with pytest.raises(type(failure)):
        model.save_state(path)
    assert path.read_bytes() == saved[1]
    assert sorted(p.name for p in tmp_path.iterdir()) == ['soil.npz']


def test_a_failed_rename_leaves_no_temporary(saved, model, tmp_path, monkeypatch):
    path = tmp_path / 'soil.npz'
    path.write_bytes(saved[1])

    def refuse(src: Any, dst: Any) -> None:
        raise PermissionError(errno.EACCES, 'Permission denied')

    monkeypatch.setattr(soil_state.os, 'replace', refuse)
    with pytest.raises(PermissionError):
        model.save_state(path)
    assert sorted(p.name for p in tmp_path.iterdir()) == ['soil.npz']
    assert path.read_bytes() == saved[1]


def test_grid_still_exports_the_error():
    assert GridSoilStateError is SoilStateError
    assert issubclass(SoilStateError, ValueError)
