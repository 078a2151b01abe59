"""Tests of the on-disk tile store: exact round trips, atomic writes, clear errors."""

from __future__ import annotations

import errno
import sys
import threading

import numpy as np
import pytest
from terrain_soil.core import tile_store
from terrain_soil.core.tile_store import GIL_SWITCH_INTERVAL_S, TileStore, TileStoreError

SIGNATURE = {'resolution_m': 0.05, 'tile_cells': 32, 'layer_bottoms_m': [0.1, 0.3]}


def tile(seed: int) -> dict[str, np.ndarray]:
    """Return a tile of mixed arrays with awkward bit patterns (NaN payloads, -0.0)."""
    rng = np.random.default_rng(seed)
    state = np.full((2, 64, 4), 1550.0)
    state[:, 10:20, 0] += rng.uniform(0.0, 80.0, (2, 10))
    state[0, 0, 3] = -0.0
    state[1, 0, 3] = np.frombuffer(np.uint64(0x7FF8_0000_DEAD_BEEF).tobytes(), np.float64)[0]
    return {
        'state': state,
        'codes': rng.integers(0, 5, 64).astype(np.uint8),
        'f32': rng.standard_normal((3, 5)).astype(np.float32),
    }


def assert_same(a: dict, b: dict) -> None:
    """Assert two tiles are the same bit for bit (names, dtypes, shapes, bytes)."""
    assert list(a) == list(b)
    for name in a:
        assert a[name].dtype == b[name].dtype
        assert a[name].shape == b[name].shape
        assert a[name].tobytes() == b[name].tobytes()


def one_line(err: Exception) -> str:
    """Return the message after checking it is one line."""
    text = str(err)
    assert text and '\n' not in text
    return text


@pytest.fixture
def store(tmp_path):
    s = TileStore(tmp_path / 'spill', signature=SIGNATURE)
    yield s
    s.close()


def test_round_trip_is_bit_exact_and_file_removed_after_take(store):
    tiles = {(k, -k): tile(k) for k in range(5)}
    for key, arrays in tiles.items():
        store.put(key, {n: a.copy() for n, a in arrays.items()})
    store.flush()
    files = sorted(p.name for p in store.session_dir.iterdir())
    assert files == sorted(f't{k}_{-k}.tile' for k in range(5))
    assert len(store) == 5 and (3, -3) in store
    for key, arrays in tiles.items():
        back = store.take(key)
        assert_same(arrays, back)
        back['state'][0, 0, 0] = 1.0  # the arrays read back are writable copies
    store.flush()
    assert list(store.session_dir.iterdir()) == []
    assert len(store) == 0


def test_prefetch_reads_on_the_thread(store):
    store.put((1, 2), tile(1))
    store.flush()
    assert store.ready_keys() == []
    store.prefetch([(1, 2), (9, 9)])
    store.flush()
    assert store.ready_keys() == [(1, 2)]
    assert_same(store.take((1, 2)), tile(1))


def blocked_writes(store, monkeypatch, request) -> threading.Event:
    """Make the store's writer wait for the returned event before each write."""
    gate = threading.Event()
    request.addfinalizer(gate.set)
    write = store._write

    def slow_write(key, arrays):
        gate.wait()
        write(key, arrays)

    monkeypatch.setattr(store, '_write', slow_write)
    return gate


def test_get_of_a_queued_tile_returns_the_queued_copy(store, monkeypatch, request):
    gate = blocked_writes(store, monkeypatch, request)
    arrays = tile(3)
    store.put((0, 0), arrays)
    assert store.get((0, 0))['state'] is arrays['state']  # no copy, no disk
    assert store.queued == 1
    back = store.take((0, 0))  # taken before its write: the write is skipped
    gate.set()
    store.flush()
    assert back['state'] is arrays['state']
    assert list(store.session_dir.iterdir()) == []


def test_bounded_queue_refuses_without_blocking(tmp_path, monkeypatch, request):
    with TileStore(tmp_path, signature=SIGNATURE, max_queued=1) as s:
        gate = blocked_writes(s, monkeypatch, request)
        assert s.put((0, 0), tile(0), block=False)
        assert s.full
        assert not s.put((1, 0), tile(1), block=False)
        assert (1, 0) not in s
        gate.set()
        s.flush()
        assert s.put((1, 0), tile(1), block=False)


def test_full_disk_keeps_the_tile_and_reports_one_error(store, monkeypatch):
    def no_space(src, dst):
        raise OSError(errno.ENOSPC, 'No space left on device')

    store.put((4, 4), tile(4))  # the first tile records the layout in the manifest
    store.flush()
    store.take((4, 4))
    store.flush()
    monkeypatch.setattr(tile_store.os, 'replace', no_space)
    store.put((4, 5), tile(4))
    store.flush()
    # The rename failed: no file under the tile's name, the temporary one removed.
    assert list(store.session_dir.iterdir()) == []
    assert_same(store.get((4, 5)), tile(4))
    error = store.pop_error()
    assert isinstance(error, TileStoreError)
    assert 'full' in one_line(error) and 'grid.spill_dir' in str(error)
    assert store.pop_error() is None
    failed = store.take_failed()
    assert list(failed) == [(4, 5)]
    assert_same(failed[(4, 5)], tile(4))


def test_half_written_tile_never_appears(store, monkeypatch):
    def crash(key, arrays, level):
        raise OSError(errno.EIO, 'Input/output error')

    store.put((0, 1), tile(0))
    store.flush()
    monkeypatch.setattr(tile_store, 'encode_tile', lambda *a: b'TSOILTILE1\n{"key"')
    monkeypatch.setattr(tile_store.os, 'replace', lambda *a: crash(None, None, None))
    store.put((0, 2), tile(2))
    store.flush()
    assert sorted(p.name for p in store.session_dir.iterdir()) == ['t0_1.tile']
    assert 'cannot write a tile' in one_line(store.pop_error())


def test_unwritable_directory_is_one_clear_error(tmp_path):
    blocker = tmp_path / 'a_file'
    blocker.write_text('not a folder')
    with pytest.raises(TileStoreError) as info:
        TileStore(blocker / 'spill', signature=SIGNATURE)
    assert 'grid.spill_dir' in one_line(info.value)


def test_unwritable_later_keeps_tiles(store, monkeypatch):
    def denied(*args, **kwargs):
        raise PermissionError(errno.EACCES, 'Permission denied')

    store.put((1, 1), tile(1))
    store.flush()
    monkeypatch.setattr(tile_store, 'open', denied, raising=False)
    store.put((2, 2), tile(2))
    store.flush()
    assert 'writable folder' in one_line(store.pop_error())
    assert_same(store.take((2, 2)), tile(2))
    assert_same(store.take((1, 1)), tile(1))


def test_full_disk_at_the_first_tile_refuses_the_put(store, monkeypatch):
    def no_space(src, dst):
        raise OSError(errno.ENOSPC, 'No space left on device')

    monkeypatch.setattr(tile_store.os, 'replace', no_space)
    with pytest.raises(TileStoreError) as info:
        store.put((0, 0), tile(0))
    assert 'full' in one_line(info.value)
    assert (0, 0) not in store
    assert sorted(p.name for p in store.directory.iterdir())[0] == 'manifest.json'
    # The manifest only: the session folder is made with the first tile that is taken.
    assert len(list(store.directory.iterdir())) == 1


def test_manifest_of_another_grid_is_refused(tmp_path):
    TileStore(tmp_path, signature=SIGNATURE).close()
    assert (tmp_path / 'manifest.json').exists()
    TileStore(tmp_path, signature=SIGNATURE).close()  # the same grid may reuse it
    other = {**SIGNATURE, 'resolution_m': 0.1}
    with pytest.raises(TileStoreError) as info:
        TileStore(tmp_path, signature=other)
    text = one_line(info.value)
    assert 'another soil grid' in text and 'resolution_m 0.05 there, 0.1 here' in text


def test_tiles_of_another_layout_are_refused(tmp_path):
    with TileStore(tmp_path, signature=SIGNATURE) as s:
        s.put((0, 0), tile(0))
    with TileStore(tmp_path, signature=SIGNATURE) as s:
        changed = tile(0)
        changed['state'] = changed['state'].astype(np.float32)
        with pytest.raises(TileStoreError) as info:
            s.put((0, 0), changed)
        assert 'another layout' in one_line(info.value)
        assert (0, 0) not in s


def test_damaged_file_is_one_clear_error(store):
    store.put((7, 7), tile(7))
    store.flush()
    path = store.session_dir / 't7_7.tile'
    path.write_bytes(path.read_bytes()[:100])
    with pytest.raises(TileStoreError) as info:
        store.take((7, 7))
    assert 'damaged' in one_line(info.value)
    assert (7, 7) in store


def test_sessions_are_apart_and_foreign_files_stay(tmp_path):
    first = TileStore(tmp_path, signature=SIGNATURE)
    second = TileStore(tmp_path, signature=SIGNATURE)
    first.put((0, 0), tile(0))
    first.flush()
    assert (0, 0) not in second
    foreign = first.session_dir / 'notes.txt'
    foreign.write_text('mine')
    first.close()
    second.close()
    assert foreign.read_text() == 'mine'
    assert not (first.session_dir / 't0_0.tile').exists()
    assert not second.session_dir.exists()


def test_clear_forgets_every_tile(store):
    for k in range(3):
        store.put((k, 0), tile(k))
    store.flush()
    store.clear()
    assert len(store) == 0
    assert list(store.session_dir.iterdir()) == []
    with pytest.raises(KeyError):
        store.get((0, 0))


def test_the_writer_thread_shortens_the_gil_switch_interval(tmp_path, monkeypatch):
    monkeypatch.setattr(sys, 'getswitchinterval', lambda: 0.005)
    set_to = []
    monkeypatch.setattr(sys, 'setswitchinterval', set_to.append)
    with TileStore(tmp_path, signature=SIGNATURE) as s:
        assert set_to == []  # nothing until the first tile starts the thread
        s.put((0, 0), tile(0))
        s.flush()
    assert set_to == [GIL_SWITCH_INTERVAL_S] and GIL_SWITCH_INTERVAL_S <= 0.001
