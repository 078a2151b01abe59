"""
Benchmark of on-disk formats for spilled soil tiles.

Writes and reads back ``--tiles`` realistic tiles (the soil grid's rows of float64:
mostly the undisturbed values, with a rut band of changed density, plastic density,
max stress and update time across a third to two thirds of them) in each format,
in a temporary folder on the same file system as ``--dir``, and prints per format
the write and read time per tile, the bytes on disk per tile and whether every
array came back bit for bit. Formats: ``np.savez`` (raw), ``np.savez_compressed``,
zlib level 1 and 6 on the raw bytes, zlib level 1 on byte-shuffled bytes, lzma
preset 0, and the :class:`~terrain_soil.core.tile_store.TileStore` itself (its
format with its background writer, and with fsync). Two layouts: today's
(7 layers x 1024 cells x 4 values, 229 KB) and one of about 116 KB (coarse layers
storing only their own cells); with ``--drive-m D`` also every tile of a Stryker's
straight drive of D metres (the grid's own export, real ruts).

Run: ``python benchmarks/tile_store.py [--tiles 200] [--dir /tmp] [--drive-m 80]``.
"""

from __future__ import annotations

import argparse
import io
import lzma
import os
from pathlib import Path
import shutil
import sys
import tempfile
import time
import zlib

import numpy as np

DENSITY_KG_M3 = 1550.0
MAX_STRESS_PA = 80.0e3


def make_tiles(n: int, rows_per_layer: list[int], seed: int = 1) -> list[dict[str, np.ndarray]]:
    """
    Tiles like a drive leaves them: undisturbed soil and, in two of three, a rut band.

    Each tile has one ``state`` array of (rows, 4) float64: density, plastic density,
    max stress, last update [kg/m^3, kg/m^3, Pa, s]; a band of 8-20 of 32 columns
    carries changed values with all their mantissa bits (as computed soil does).
    """
    rng = np.random.default_rng(seed)
    tiles = []
    rows = sum(rows_per_layer)
    for i in range(n):
        state = np.empty((rows, 4))
        state[:, 0] = state[:, 1] = DENSITY_KG_M3
        state[:, 2] = MAX_STRESS_PA
        state[:, 3] = 0.0
        if i % 3:
            start = 0
            width = int(rng.integers(8, 21))
            x0 = int(rng.integers(0, 32 - width))
            for layer_rows in rows_per_layer:
                side = int(round(layer_rows**0.5))
                col = np.arange(layer_rows) % side
                lo, hi = x0 * side // 32, max((x0 + width) * side // 32, x0 * side // 32 + 1)
                band = start + np.flatnonzero((col >= lo) & (col < hi))
                depth_factor = 1.0 / (1 + start / rows)
                gain = rng.uniform(5.0, 80.0, len(band)) * depth_factor
                state[band, 0] = DENSITY_KG_M3 + gain
                state[band, 1] = DENSITY_KG_M3 + 0.8 * gain
                state[band, 2] = MAX_STRESS_PA + rng.uniform(0.0, 150e3, len(band))
                state[band, 3] = 100.0 + i * 0.5 + rng.uniform(0.0, 0.3, len(band))
                start += layer_rows
        tiles.append({'state': state})
    return tiles


# --- formats: each is (write(path, arrays), read(path) -> arrays) ------------------
def _npz_write(path: Path, arrays: dict, compressed: bool) -> None:
    with open(path, 'wb') as f:
        (np.savez_compressed if compressed else np.savez)(f, **arrays)


def _npz_read(path: Path) -> dict:
    with np.load(path) as data:
        return {k: data[k] for k in data.files}


def _codec_write(path: Path, arrays: dict, compress) -> None:
    buf = io.BytesIO()
    for name, a in arrays.items():
        payload = compress(np.ascontiguousarray(a))
        head = f'{name} {a.dtype.str} {",".join(map(str, a.shape))} {len(payload)}\n'
        buf.write(head.encode())
        buf.write(payload)
    path.write_bytes(buf.getvalue())


def _codec_read(path: Path, decompress) -> dict:
    data = memoryview(path.read_bytes())
    out, pos = {}, 0
    while pos < len(data):
        end = bytes(data[pos:pos + 200]).index(b'\n') + pos
        name, dtype, shape, size = bytes(data[pos:end]).decode().split(' ')
        shape = tuple(int(s) for s in shape.split(',') if s)
        pos = end + 1
        out[name] = decompress(data[pos:pos + int(size)], np.dtype(dtype), shape)
        pos += int(size)
    return out


def _zlib(level: int):
    return (
        lambda a: zlib.compress(a, level),
        lambda b, dtype, shape: np.frombuffer(zlib.decompress(b), dtype).reshape(shape),
    )


def _shuffle_zlib(level: int):
    def compress(a):
        planes = a.reshape(-1).view(np.uint8).reshape(-1, a.dtype.itemsize).T
        return zlib.compress(np.ascontiguousarray(planes), level)

    def decompress(b, dtype, shape):
        planes = np.frombuffer(zlib.decompress(b), np.uint8).reshape(dtype.itemsize, -1)
        return np.ascontiguousarray(planes.T).view(dtype).reshape(shape)

    return compress, decompress


def _lzma():
    return (
        lambda a: lzma.compress(a, preset=0),
        lambda b, dtype, shape: np.frombuffer(lzma.decompress(b), dtype).reshape(shape),
    )


def formats() -> dict:
    """Return the formats by name: (write, read)."""
    out = {
        'np.savez (raw)': (lambda p, a: _npz_write(p, a, False), _npz_read),
        'np.savez_compressed': (lambda p, a: _npz_write(p, a, True), _npz_read),
    }
    for name, (c, d) in {
        'zlib 1, raw bytes': _zlib(1),
        'zlib 6, raw bytes': _zlib(6),
        'zlib 1, byte-shuffled': _shuffle_zlib(1),
        'lzma preset 0': _lzma(),
    }.items():
        out[name] = (
            lambda p, a, c=c: _codec_write(p, a, c), lambda p, d=d: _codec_read(p, d)
        )
    return out


def same(a: dict, b: dict) -> bool:
    """Tell whether two tiles have the same arrays bit for bit (dtype, shape, bytes)."""
    return a.keys() == b.keys() and all(
        a[k].dtype == b[k].dtype and a[k].shape == b[k].shape
        and a[k].tobytes() == b[k].tobytes() for k in a
    )


def bench_format(folder: Path, write, read, tiles: list) -> tuple[float, float, float, bool]:
    """Write then read every tile; return (ms write, ms read, bytes per tile, exact)."""
    paths = [folder / f't{i}' for i in range(len(tiles))]
    start = time.perf_counter()
    for path, tile in zip(paths, tiles):
        write(path, tile)
    write_s = time.perf_counter() - start
    size = sum(os.path.getsize(p) for p in paths)
    start = time.perf_counter()
    back = [read(p) for p in paths]
    read_s = time.perf_counter() - start
    exact = all(same(a, b) for a, b in zip(tiles, back))
    n = len(tiles)
    return write_s / n * 1e3, read_s / n * 1e3, size / n, exact


def bench_store(folder: Path, tiles: list, fsync: bool) -> tuple[float, float, float, bool]:
    """Time the TileStore: puts until flush(), then synchronous takes."""
    from terrain_soil.core.tile_store import TileStore

    signature = {'resolution_m': 0.05, 'tile_cells': 32}
    store = TileStore(folder, signature=signature, fsync=fsync, max_queued=len(tiles))
    start = time.perf_counter()
    for i, tile in enumerate(tiles):
        store.put((i, 0), tile)
    store.flush()
    write_s = time.perf_counter() - start
    size = sum(p.stat().st_size for p in store.session_dir.iterdir())
    start = time.perf_counter()
    back = [store.take((i, 0)) for i in range(len(tiles))]
    read_s = time.perf_counter() - start
    store.close()
    exact = all(same(a, b) for a, b in zip(tiles, back))
    n = len(tiles)
    return write_s / n * 1e3, read_s / n * 1e3, size / n, exact


def driven_tiles(distance_m: float) -> list[dict[str, np.ndarray]]:
    """Export every tile of a Stryker's straight drive of ``distance_m`` at 3 m/s, 100 Hz."""
    from terrain_soil.core.model import TerrainModel
    from terrain_soil.core.params import TerrainParams
    from terrain_soil.core.vehicle import wheel_states_from_vehicle

    config = Path(__file__).resolve().parents[1] / 'config' / 'stryker_cl.yaml'
    params = TerrainParams.from_yaml(config)
    model = TerrainModel(params)
    spin = np.full(len(params.wheel_names), 3.0 * 1.05 / model.rolling_radius_m)
    for i in range(int(distance_m / 0.03)):
        model.step(0.01, wheel_states_from_vehicle(
            params, x_m=4.0e5 + 0.03 * i, y_m=3.0e6, yaw_rad=0.0, vx_m_s=3.0, vy_m_s=0.0,
            yaw_rate_rad_s=0.0, spin_rad_s=spin,
        ))
    return [model.grid.export_tile(key) for key in model.grid.allocated_keys()]


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark and print the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('--tiles', type=int, default=200, help='tiles per format')
    parser.add_argument('--dir', default=tempfile.gettempdir(), help='file system to test')
    parser.add_argument(
        '--drive-m', type=float, default=0.0,
        help="also the tiles of a Stryker's straight drive this long (the grid's own layout)",
    )
    args = parser.parse_args(argv)
    layouts = {
        "today's (7 x 1024 x 4)": [1024] * 7,
        'coarse cells only': [1024, 1024, 1024, 256, 256, 64, 64],
    }
    if args.drive_m > 0.0:
        layouts[f'driven {args.drive_m:g} m'] = None
    print(f'{args.tiles} tiles per format in {args.dir}, pid {os.getpid()}, '
          f'numpy {np.__version__}, zlib {zlib.ZLIB_RUNTIME_VERSION}')
    print('| layout | format | write ms/tile | read ms/tile | bytes on disk/tile | ratio '
          '| exact |')
    print('|' + '---|' * 7)
    for layout, rows in layouts.items():
        tiles = make_tiles(args.tiles, rows) if rows else driven_tiles(args.drive_m)
        raw = sum(a.nbytes for t in tiles for a in t.values()) / len(tiles)
        cases = list(formats().items()) + [('TileStore', None), ('TileStore, fsync', None)]
        for name, codec in cases:
            folder = Path(tempfile.mkdtemp(prefix='tile_bench_', dir=args.dir))
            try:
                if codec is None:
                    w, r, size, exact = bench_store(folder, tiles, fsync='fsync' in name)
                else:
                    w, r, size, exact = bench_format(folder, *codec, tiles)
            finally:
                shutil.rmtree(folder)
            print(
                f'| {layout}, {raw / 1e3:.0f} KB | {name} | {w:.3f} | {r:.3f} | {size:,.0f} | '
                f'{raw / size:.1f} | {"yes" if exact else "NO"} |',
                flush=True,
            )
    return 0


if __name__ == '__main__':
    sys.exit(main())
