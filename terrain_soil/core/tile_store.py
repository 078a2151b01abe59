"""
An on-disk store of soil tiles spilled from the grid, written by a background thread.

A tile is a dict of named NumPy arrays (what ``SoilGrid.export_tile`` returns), kept
bit for bit: each array's dtype, shape and bytes come back unchanged. One file per
tile, the raw bytes of each array compressed by zlib at level 1 (the fastest of the
formats measured in ``benchmarks/tile_store.py``, see docs/memory.md), behind a
one-line JSON header.

Layout of a store directory::

    manifest.json          the grid it serves (resolution, tile size, layers, layout)
    session-<pid>-<ns>/    this process's tiles: t<x>_<y>.tile

A directory whose manifest names another grid is refused (one line), so that two
soils never mix. Each store writes into its own session folder, so two processes or
a crashed earlier run never share a file; the store reads only tiles it wrote in this
session (its index is in memory), removes a tile's file once the tile is taken back,
and removes its session folder on :meth:`TileStore.close`. It never deletes a file
it did not write: a crashed run's session folder stays until a person deletes it.

Writes are atomic: the file is written under a temporary name in the same folder and
moved into place with :func:`os.replace`, so a crash never leaves a half tile under a
tile's name. A write that fails (a full disk, a folder made read-only) keeps the tile
in memory, where :meth:`TileStore.get` and :meth:`TileStore.take` still find it, and
is reported once as a :class:`TileStoreError` by :meth:`TileStore.pop_error`.
"""

from __future__ import annotations

import atexit
from collections import deque
from collections.abc import Iterable, Mapping
import errno
import json
import os
from pathlib import Path
import sys
import threading
import time
from typing import Any
import zlib

import numpy as np
from numpy.typing import NDArray

__all__ = ['grid_signature', 'TileStore', 'TileStoreError', 'FORMAT_VERSION']

#: Version of the tile file format and manifest; a store of another version is refused.
FORMAT_VERSION = 1
MANIFEST = 'manifest.json'
MAGIC = b'TSOILTILE1\n'
#: The GIL switch interval once a writer thread has started, at most [s].
GIL_SWITCH_INTERVAL_S = 0.0005
_FULL = (errno.ENOSPC, getattr(errno, 'EDQUOT', errno.ENOSPC))
_DENIED = (errno.EACCES, errno.EPERM, errno.EROFS)

Key = tuple[int, int]
Arrays = dict[str, NDArray]


class TileStoreError(RuntimeError):
    """A tile store that cannot be used: the message says what is wrong and what to do."""


def grid_signature(grid: Any) -> dict[str, Any]:
    """
    Describe what the tiles of ``grid`` depend on: a store of another grid is refused.

    Uses ``resolution_m`` and ``tile_cells``, and the grid's ``layer_bottoms_m``,
    ``layer_level`` and ``tile_layout_version`` where it has them.
    """
    signature: dict[str, Any] = {
        'resolution_m': float(grid.resolution_m),
        'tile_cells': int(grid.tile_cells),
    }
    for name in ('layer_bottoms_m', 'layer_level'):
        value = getattr(grid, name, None)
        if value is not None:
            signature[name] = np.asarray(value).tolist()
    signature['tile_layout_version'] = int(getattr(grid, 'tile_layout_version', 1))
    return signature


def _normal(value: Any) -> Any:
    """Return ``value`` as JSON reads it back (so that a comparison is exact)."""
    return json.loads(json.dumps(value))


def encode_tile(key: Key, arrays: Mapping[str, NDArray], level: int = 1) -> bytes:
    """Return the file bytes of one tile: magic, a JSON header line, the compressed arrays."""
    entries, payloads = [], []
    for name, array in arrays.items():
        data = np.ascontiguousarray(array)
        payload = zlib.compress(data.view(np.uint8).reshape(-1), level)
        entries.append([name, data.dtype.str, list(data.shape), data.nbytes, len(payload)])
        payloads.append(payload)
    header = json.dumps({'key': list(key), 'arrays': entries}).encode() + b'\n'
    return b''.join([MAGIC, header, *payloads])


def decode_tile(data: bytes, path: Path) -> Arrays:
    """
    Return the arrays of a tile file's bytes (writable copies).

    Raises
    ------
    TileStoreError
        For bytes that are not a whole tile of this format.

    """
    try:
        if not data.startswith(MAGIC):
            raise ValueError('not a tile file')
        end = data.index(b'\n', len(MAGIC))
        header = json.loads(data[len(MAGIC):end])
        pos, arrays = end + 1, {}
        for name, dtype, shape, nbytes, zbytes in header['arrays']:
            raw = zlib.decompress(data[pos:pos + zbytes])
            if len(raw) != nbytes:
                raise ValueError(f'array {name} has {len(raw)} bytes, expected {nbytes}')
            array = np.empty(shape, dtype=np.dtype(dtype))
            array.reshape(-1).view(np.uint8)[:] = np.frombuffer(raw, np.uint8)
            arrays[name] = array
            pos += zbytes
    except (ValueError, KeyError, TypeError, zlib.error) as err:
        raise TileStoreError(
            f'tile file {path} is damaged ({err}); delete the tile store folder {path.parent}'
        ) from err
    return arrays


def _write_error(err: OSError, folder: Path) -> TileStoreError:
    """Turn a failed write into one line saying what to do; the tiles stay in memory."""
    if err.errno in _FULL:
        return TileStoreError(
            f'the disk of the tile store {folder} is full: tiles stay in memory; free space '
            'or set grid.spill_dir to a folder on another disk'
        )
    if err.errno in _DENIED:
        return TileStoreError(
            f'cannot write the tile store {folder} ({err.strerror}): tiles stay in memory; '
            'set grid.spill_dir to a writable folder'
        )
    return TileStoreError(
        f'cannot write a tile to {folder} ({err.strerror or err}): tiles stay in memory; '
        'check the folder or set grid.spill_dir to another one'
    )


class TileStore:
    """
    Spilled soil tiles in one folder, written and prefetched on one background thread.

    Parameters
    ----------
    directory : pathlib.Path
        The store folder; created if missing. Its manifest must match ``signature``.
    signature : mapping
        What the tiles depend on (:func:`grid_signature`), JSON-serializable.
    max_queued : int, default 32
        Writes waiting at most; :meth:`put` blocks (or returns False) beyond [-].
    fsync : bool, default False
        Flush each tile to the disk before it replaces its name. Spilled tiles do
        not outlive the process, so a power cut loses nothing that fsync would keep;
        the atomic rename alone guards against a crash of the process.
    level : int, default 1
        zlib compression level [-].

    Raises
    ------
    TileStoreError
        For a folder that cannot be written, or whose manifest is another grid's.

    """

    def __init__(
        self,
        directory: str | Path,
        *,
        signature: Mapping[str, Any],
        max_queued: int = 32,
        fsync: bool = False,
        level: int = 1,
    ) -> None:
        self.directory = Path(directory).expanduser()
        self.signature = _normal(dict(signature))
        self.max_queued = max(1, int(max_queued))
        self.fsync = bool(fsync)
        self.level = int(level)
        self._layout: dict[str, Any] | None = None
        self._manifest = self._open_manifest()
        name = f'session-{os.getpid()}-{time.time_ns()}'
        #: This process's folder of tiles, made with the first tile (as the writer thread).
        self.session_dir = self.directory / name
        self._cond = threading.Condition()
        self._jobs: deque[tuple] = deque()
        self._active = 0
        self._seq = 0
        self._pending: dict[Key, tuple[int, Arrays]] = {}
        self._on_disk: set[Key] = set()
        self._failed: dict[Key, Arrays] = {}
        self._ready: dict[Key, Arrays] = {}
        self._reading: set[Key] = set()
        self._error: TileStoreError | None = None
        self._closed = False
        self._thread: threading.Thread | None = None

    def _start(self) -> None:
        """Make the session folder and start the writer thread (the first tile's work)."""
        if self._thread is not None:
            return
        try:
            self.session_dir.mkdir()
        except OSError as err:
            raise _write_error(err, self.directory) from err
        self._thread = threading.Thread(target=self._work, name='tile-store', daemon=True)
        # The writer's Python between its compressions and writes holds the GIL; with the
        # default 5 ms switch interval a step waiting for it then stalled 5-7 ms, 1 a km
        # (benchmarks/long_drive.py). 0.5 ms: none over 5 ms in 3 runs (docs/memory.md).
        sys.setswitchinterval(min(sys.getswitchinterval(), GIL_SWITCH_INTERVAL_S))
        self._thread.start()
        # A process that ends without closing the store (an error) still removes its files.
        atexit.register(self.close)

    @staticmethod
    def normal_signature(signature: Mapping[str, Any]) -> dict[str, Any]:
        """Return ``signature`` as the store keeps it (as JSON reads it back)."""
        return _normal(dict(signature))

    # --- manifest -------------------------------------------------------------
    def _open_manifest(self) -> dict[str, Any]:
        path = self.directory / MANIFEST
        try:
            self.directory.mkdir(parents=True, exist_ok=True)
            text = path.read_text() if path.exists() else None
        except OSError as err:
            raise _write_error(err, self.directory) from err
        if text is None:
            manifest = {
                'format': 'terrain_soil tile store', 'version': FORMAT_VERSION,
                'signature': self.signature, 'layout': None,
            }
            self._write_manifest(manifest)
            return manifest
        try:
            manifest = json.loads(text)
            version, theirs = manifest['version'], manifest['signature']
        except (ValueError, KeyError, TypeError) as err:
            raise TileStoreError(
                f'{path} is not a tile store manifest; set grid.spill_dir to an empty folder'
            ) from err
        if version != FORMAT_VERSION:
            raise TileStoreError(
                f'{self.directory} is a tile store of format {version}, this is '
                f'{FORMAT_VERSION}; set grid.spill_dir to an empty folder or delete it'
            )
        if theirs != self.signature:
            diff = ', '.join(
                f'{k} {theirs.get(k)} there, {v} here'
                for k, v in self.signature.items() if theirs.get(k) != v
            )
            raise TileStoreError(
                f'{self.directory} holds tiles of another soil grid ({diff}); set '
                'grid.spill_dir to an empty folder or delete that one'
            )
        return manifest

    def _write_manifest(self, manifest: dict[str, Any]) -> None:
        path = self.directory / MANIFEST
        tmp = self.directory / f'.{MANIFEST}.{os.getpid()}.tmp'
        try:
            tmp.write_text(json.dumps(manifest, indent=1) + '\n')
            os.replace(tmp, path)
        except OSError as err:
            try:
                tmp.unlink()
            except OSError:
                pass  # never created
            raise _write_error(err, self.directory) from err

    def _check_layout(self, arrays: Mapping[str, NDArray]) -> None:
        """Refuse tiles whose arrays differ from the manifest's (another grid layout)."""
        layout = {k: [np.asarray(a).dtype.str, list(np.shape(a))] for k, a in arrays.items()}
        if layout == self._layout:
            return
        known = self._manifest.get('layout')
        if known is None and self._layout is None:
            self._write_manifest({**self._manifest, 'layout': layout})
            self._manifest['layout'] = layout
        elif known != layout:
            raise TileStoreError(
                f'{self.directory} holds tiles of another layout ({known}, this grid '
                f'{layout}); set grid.spill_dir to an empty folder or delete that one'
            )
        self._layout = layout

    # --- the caller's side ------------------------------------------------------
    def _path(self, key: Key) -> Path:
        return self.session_dir / f't{key[0]}_{key[1]}.tile'

    def _enqueue(self, job: tuple) -> None:
        self._jobs.append(job)
        self._active += 1
        self._cond.notify_all()

    def put(self, key: Key, arrays: Mapping[str, NDArray], *, block: bool = True) -> bool:
        """
        Hand a released tile to the store (it then owns ``arrays``); written in the background.

        Returns False, without taking the tile, when ``block`` is False and
        ``max_queued`` writes already wait.

        Raises
        ------
        TileStoreError
            When the store is closed, or the tile's arrays differ from its layout.

        """
        key = (int(key[0]), int(key[1]))
        arrays = dict(arrays)
        with self._cond:
            if self._closed:
                raise TileStoreError(f'the tile store {self.directory} is closed')
            self._check_layout(arrays)
            self._start()
            while len(self._pending) >= self.max_queued and key not in self._pending:
                if not block:
                    return False
                self._cond.wait()
            self._seq += 1
            self._pending[key] = (self._seq, arrays)
            self._on_disk.discard(key)
            self._failed.pop(key, None)
            self._ready.pop(key, None)
            self._enqueue(('write', key, self._seq))
        return True

    @property
    def queued(self) -> int:
        """Return the number of writes not yet done."""
        with self._cond:
            return len(self._pending)

    @property
    def full(self) -> bool:
        """Tell whether a :meth:`put` would wait now."""
        return self.queued >= self.max_queued

    def __contains__(self, key: object) -> bool:
        """Tell whether the store holds the tile ``key`` (queued, on disk or failed)."""
        with self._cond:
            return key in self._pending or key in self._on_disk or key in self._failed

    def __len__(self) -> int:
        """Return the number of tiles the store holds."""
        with self._cond:
            return len(self._pending.keys() | self._on_disk | self._failed.keys())

    def held(self, keys: Iterable[Key]) -> list[Key]:
        """Return those of ``keys`` that the store holds (one lock for all)."""
        with self._cond:
            return [
                k for k in keys
                if k in self._pending or k in self._on_disk or k in self._failed
            ]

    def keys(self) -> list[Key]:
        """Return the keys of every tile the store holds."""
        with self._cond:
            return list(self._pending.keys() | self._on_disk | self._failed.keys())

    def prefetch(self, keys: Iterable[Key]) -> None:
        """Read these tiles on the background thread, so that :meth:`take` finds them ready."""
        with self._cond:
            for key in keys:
                if key in self._on_disk and key not in self._ready and key not in self._reading:
                    self._reading.add(key)
                    self._enqueue(('read', key))

    def ready_keys(self) -> list[Key]:
        """Return the keys whose prefetch is done or that never left memory."""
        with self._cond:
            return list(self._ready.keys() | self._pending.keys() | self._failed.keys())

    def _lookup(self, key: Key) -> Arrays | None:
        """Return the tile if in memory (queued, failed or prefetched); call with the lock."""
        entry = self._pending.get(key)
        if entry is not None:
            return entry[1]
        return self._failed.get(key, self._ready.get(key))

    def get(self, key: Key) -> Arrays:
        """
        Return the arrays of a held tile (do not modify them); the store keeps it.

        A tile still queued for writing is returned from memory.

        Raises
        ------
        KeyError
            For a tile the store does not hold.
        TileStoreError
            For a tile file that does not read back.

        """
        with self._cond:
            arrays = self._lookup(key)
            if arrays is not None:
                return arrays
            if key not in self._on_disk:
                raise KeyError(key)
            path = self._path(key)
        return self._read(path)

    def take(self, key: Key) -> Arrays:
        """
        Return a held tile and forget it (its file is removed in the background).

        Raises
        ------
        KeyError
            For a tile the store does not hold.
        TileStoreError
            For a tile file that does not read back; the store keeps the tile then.

        """
        arrays = self.get(key)
        with self._cond:
            self._pending.pop(key, None)
            self._failed.pop(key, None)
            self._ready.pop(key, None)
            self._reading.discard(key)
            if key in self._on_disk:
                self._on_disk.discard(key)
                self._enqueue(('remove', self._path(key)))
            self._cond.notify_all()
        return arrays

    def take_failed(self) -> dict[Key, Arrays]:
        """Return the tiles whose write failed and forget them (they never left memory)."""
        with self._cond:
            failed, self._failed = self._failed, {}
            return failed

    def pop_error(self) -> TileStoreError | None:
        """Return the first write error since the last call, or None."""
        with self._cond:
            error, self._error = self._error, None
            return error

    def flush(self) -> None:
        """Wait until every queued write, read and removal is done."""
        with self._cond:
            while self._active:
                self._cond.wait()

    def clear(self) -> None:
        """Forget every tile (undisturbed soil again); their files are removed."""
        with self._cond:
            for key in self._on_disk:
                self._enqueue(('remove', self._path(key)))
            self._pending.clear()
            self._on_disk.clear()
            self._failed.clear()
            self._ready.clear()
            self._reading.clear()
            self._cond.notify_all()
        self.flush()

    def close(self) -> None:
        """Wait for the background work, then remove this session's files and stop."""
        if self._closed:
            return
        if self._thread is None:
            # Nothing was ever spilled: no folder, no thread.
            self._closed = True
            return
        self.clear()
        with self._cond:
            self._closed = True
            self._enqueue(('stop',))
        self._thread.join()
        try:
            self.session_dir.rmdir()
        except OSError:
            pass  # a file the store did not write is in it: left alone

    def __enter__(self) -> TileStore:
        """Return the store itself."""
        return self

    def __exit__(self, *exc: object) -> None:
        """Close the store."""
        self.close()

    # --- the background thread ------------------------------------------------
    def _read(self, path: Path) -> Arrays:
        try:
            data = path.read_bytes()
        except OSError as err:
            raise TileStoreError(
                f'cannot read the tile file {path} ({err.strerror}); the tile store folder '
                'must stay in place while the node runs'
            ) from err
        return decode_tile(data, path)

    def _write(self, key: Key, arrays: Arrays) -> None:
        path = self._path(key)
        tmp = path.with_name(f'.{path.name}.tmp')
        data = encode_tile(key, arrays, self.level)
        try:
            with open(tmp, 'wb') as f:
                f.write(data)
                if self.fsync:
                    f.flush()
                    os.fsync(f.fileno())
            os.replace(tmp, path)
        except OSError:
            try:
                tmp.unlink()
            except OSError:
                pass  # never created
            raise

    def _work(self) -> None:
        while True:
            with self._cond:
                while not self._jobs:
                    self._cond.wait()
                job = self._jobs.popleft()
            try:
                if job[0] == 'stop':
                    return
                self._do(job)
            finally:
                with self._cond:
                    self._active -= 1
                    self._cond.notify_all()

    def _do(self, job: tuple) -> None:
        kind = job[0]
        if kind == 'remove':
            try:
                job[1].unlink()
            except OSError:
                pass  # already gone: nothing to remove
            return
        key = job[1]
        if kind == 'read':
            with self._cond:
                wanted = key in self._reading and key in self._on_disk
                path = self._path(key)
            try:
                arrays = self._read(path) if wanted else None
            except TileStoreError:
                arrays = None  # take() reads it again and reports the error
            with self._cond:
                self._reading.discard(key)
                if arrays is not None and key in self._on_disk:
                    self._ready[key] = arrays
            return
        with self._cond:
            entry = self._pending.get(key)
        if entry is None or entry[0] != job[2]:
            return  # taken back or replaced before it was written
        try:
            self._write(key, entry[1])
        except OSError as err:
            with self._cond:
                if self._pending.get(key) is entry:
                    del self._pending[key]
                    self._failed[key] = entry[1]
                if self._error is None:
                    self._error = _write_error(err, self.directory)
            return
        with self._cond:
            if self._pending.get(key) is entry:
                del self._pending[key]
                self._on_disk.add(key)
            elif key not in self._pending:
                # Taken back while it was written: its file is stale (a newer write
                # queued for the key replaces it instead).
                self._enqueue(('remove', self._path(key)))
