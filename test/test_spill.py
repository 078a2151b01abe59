"""
Far soil tiles spill to disk and come back exactly (issue 13 §2, ``grid.resident_radius_m``).

A drive out and back with a small resident radius must give the same bytes as one
that keeps every tile in memory, hold fewer tiles in memory, see its own ruts on the
way back, save and load its spilled tiles, survive a store that cannot be written,
and leave no files behind.
"""

from __future__ import annotations

import errno
from pathlib import Path

import numpy as np
import pytest
from terrain_soil.core import tile_store
from terrain_soil.core.model import TerrainModel
from terrain_soil.core.params import ParamError, TerrainParams
from terrain_soil.core.vehicle import wheel_states_from_vehicle
from terrain_soil.report import plots
from terrain_soil.report.log import ResultLog
from terrain_soil.report.outputs import final_rut_columns, write_outputs
from terrain_soil.report.summary import summarize

SPEED_M_S = 10.0
DT_S = 0.01
LEG_M = 60.0
BASE = {'grid.resolution_m': 0.1}


def _model(tmp_path: Path, radius_m: float, **extra: object) -> TerrainModel:
    values = {
        **BASE,
        'grid.resident_radius_m': radius_m,
        'grid.spill_dir': str(tmp_path / 'spill'),
        **extra,
    }
    return TerrainModel(TerrainParams.from_mapping(values))


def _states(model: TerrainModel, x_m: float, back: bool):
    p = model.params
    spin = np.full(len(p.wheel_names), SPEED_M_S * 1.05 / model.rolling_radius_m)
    return wheel_states_from_vehicle(
        p, x_m=x_m, y_m=0.0, yaw_rad=np.pi if back else 0.0, vx_m_s=SPEED_M_S, vy_m_s=0.0,
        yaw_rate_rad_s=0.0, spin_rad_s=spin,
    )


def _leg(
    model: TerrainModel, back: bool, leg_m: float = LEG_M
) -> tuple[list[bytes], float, int]:
    """Drive one leg; return each step's wheel table bytes, compaction energy, max tiles."""
    n = int(leg_m / (SPEED_M_S * DT_S))
    tables, compaction_j, tiles = [], 0.0, 0
    for k in range(n):
        x_m = leg_m - k * SPEED_M_S * DT_S if back else k * SPEED_M_S * DT_S
        result = model.step(DT_S, _states(model, x_m, back))
        tables.append(result.wheel_table().tobytes())
        compaction_j += float(result.power_compaction_w.sum()) * DT_S
        tiles = max(tiles, model.grid.n_tiles)
    return tables, compaction_j, tiles


def test_out_and_back_with_spilled_tiles_is_byte_identical_and_holds_fewer(
    tmp_path: Path,
) -> None:
    kept, spilled = _model(tmp_path, 0.0), _model(tmp_path, 15.0)
    assert kept.grid.residency is None and spilled.grid.residency is not None
    out_kept, out_kept_j, tiles_kept = _leg(kept, back=False, leg_m=150.0)
    out_spilled, out_j, tiles_spilled = _leg(spilled, back=False, leg_m=150.0)
    assert out_spilled == out_kept
    counts = spilled.grid.residency.counts
    assert counts['spilled'] > 0
    back_kept, _, _ = _leg(kept, back=True, leg_m=150.0)
    back_spilled, back_j, _ = _leg(spilled, back=True, leg_m=150.0)
    # The way back finds the outbound ruts: the tiles came back bit for bit.
    assert back_spilled == back_kept
    assert counts['restored'] + counts['ensured'] > 0
    assert back_j < 0.85 * out_j
    # Memory follows the radius: fewer tiles held than the whole drive's.
    # (The resident tiles are those within the radius behind the wheels and the ones
    # allocated ahead, 3 s of driving.)
    assert tiles_spilled < 0.6 * tiles_kept
    assert spilled.spill_note is None


def _sorted_columns(columns: dict) -> np.ndarray:
    table = np.column_stack([columns['x_m'], columns['y_m'], columns['rut_depth_m']])
    return table[np.lexsort((table[:, 1], table[:, 0]))]


def test_the_rut_map_draws_the_spilled_tiles_too(tmp_path: Path) -> None:
    kept, spilled = _model(tmp_path, 0.0), _model(tmp_path, 15.0)
    for model in (kept, spilled):
        _leg(model, back=False, leg_m=150.0)
        model.step(0.5, _states(model, 150.0, back=False))  # a last step, then rest
    assert spilled.grid.residency.counts['spilled'] > 0
    resident_before = spilled.grid.allocated_keys()
    spilled_before = sorted(spilled.grid.residency.store.keys())
    drawn = _sorted_columns(final_rut_columns(spilled))
    # Every rutted column of the drive, bit for bit those of a model that spilled nothing.
    assert np.array_equal(drawn, _sorted_columns(final_rut_columns(kept)))
    assert drawn[:, 0].min() < 10.0 and drawn[:, 0].max() > 140.0
    # Read from a scratch grid: the model's tiles stay where they were.
    assert spilled.grid.allocated_keys() == resident_before
    assert sorted(spilled.grid.residency.store.keys()) == spilled_before
    spilled.close()


def test_a_spilled_tile_that_is_gone_is_left_off_the_rut_map_and_named(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    model = _model(tmp_path, 15.0)
    _leg(model, back=False, leg_m=150.0)
    store = model.grid.residency.store
    store.flush()
    files = sorted(store.session_dir.glob('t*.tile'))
    assert files
    files[0].unlink()  # e.g. a cleaner of the temporary folder
    with pytest.raises(tile_store.TileStoreError, match='must stay in place'):
        final_rut_columns(model)
    unreadable: list = []
    drawn = final_rut_columns(model, unreadable)
    assert len(unreadable) == 1 and len(drawn['x_m']) > 0
    gone = unreadable[0]
    assert files[0].name == f't{gone[0]}_{gone[1]}.tile'
    # The evaluator's outputs are all written, and the rut map's title says what it leaves off.
    titles: list[str] = []
    draw = plots.plot_eval_rut_map

    def rut_map(*args: object, **kwargs: object) -> object:
        titles.append(str(kwargs['title']))
        return draw(*args, **kwargs)

    monkeypatch.setattr(plots, 'plot_eval_rut_map', rut_map)
    log = ResultLog(list(model.wheel_names))
    for k in range(3):
        result = model.step(DT_S, _states(model, 150.0 + k * SPEED_M_S * DT_S, back=False))
        log.add_row(k * DT_S, result.time_s, result.wheel_table(), result.vehicle_row(),
                    (150.0, 0.0, 0.0), False)
    out = tmp_path / 'out'
    out.mkdir()
    files = write_outputs(out, log, summarize(log, duration_s=0.03, rate_hz=100.0), model)
    assert {f.name for f in files} >= {'summary.json', 'wheels.csv', 'rut_map.png'}
    assert titles == ['rut depth and vehicle path; 1 spilled tiles unreadable, not drawn']
    model.close()


def test_a_save_holds_the_spilled_tiles(tmp_path: Path) -> None:
    kept, spilled = _model(tmp_path, 0.0), _model(tmp_path, 15.0)
    _leg(kept, back=False)
    _leg(spilled, back=False)
    assert len(spilled.grid.residency.store) > 0
    kept.save_state(tmp_path / 'kept.npz')
    spilled.save_state(tmp_path / 'spilled.npz')
    # Loaded into models that keep every tile: the same soil, the same way back.
    a, b = _model(tmp_path, 0.0), _model(tmp_path, 0.0)
    a.load_state(tmp_path / 'kept.npz')
    b.load_state(tmp_path / 'spilled.npz')
    # (The spilling model also allocated the tiles ahead of it: undisturbed soil.)
    assert set(a.grid.allocated_keys()) <= set(b.grid.allocated_keys())
    assert _leg(a, back=True)[0] == _leg(b, back=True)[0]
    # A spilling model loads a file too, and spills again from there.
    c = _model(tmp_path, 15.0)
    c.load_state(tmp_path / 'spilled.npz')
    assert _leg(c, back=True)[0] == _leg(_loaded(tmp_path), back=True)[0]


def _loaded(tmp_path: Path) -> TerrainModel:
    model = _model(tmp_path, 0.0)
    model.load_state(tmp_path / 'kept.npz')
    return model


def test_a_rest_reaches_the_spilled_tiles_too(tmp_path: Path) -> None:
    kept, spilled = _model(tmp_path, 0.0), _model(tmp_path, 15.0)
    _leg(kept, back=False)
    _leg(spilled, back=False)
    for model in (kept, spilled):
        model.idle(5.0)
    assert _leg(kept, back=True)[0] == _leg(spilled, back=True)[0]


def test_a_full_disk_keeps_the_tiles_in_memory_and_says_so(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    def no_space(src: object, dst: object) -> None:
        raise OSError(errno.ENOSPC, 'No space left on device')

    kept, spilled = _model(tmp_path, 0.0), _model(tmp_path, 15.0)
    monkeypatch.setattr(tile_store.os, 'replace', no_space)
    out_kept, _, _ = _leg(kept, back=False)
    out_spilled, _, _ = _leg(spilled, back=False)
    assert out_spilled == out_kept
    note = spilled.spill_note
    assert note is not None and 'kept in memory' in note and '\n' not in note
    # No tile lost: every tile of the drive is in memory.
    assert set(kept.grid.allocated_keys()) <= set(spilled.grid.allocated_keys())
    assert len(spilled.grid.residency.store) == 0
    monkeypatch.undo()
    assert _leg(kept, back=True)[0] == _leg(spilled, back=True)[0]


def test_close_removes_the_session_folder_and_leaves_the_rest(tmp_path: Path) -> None:
    spilled = _model(tmp_path, 15.0)
    _leg(spilled, back=False)
    folder = tmp_path / 'spill'
    sessions = [p for p in folder.iterdir() if p.is_dir()]
    assert len(sessions) == 1 and any(sessions[0].iterdir())
    spilled.close()
    assert not sessions[0].exists()
    assert [p.name for p in folder.iterdir()] == ['manifest.json']


def test_a_model_that_never_spills_writes_no_session(tmp_path: Path) -> None:
    model = _model(tmp_path, 100.0)
    model.step(DT_S, _states(model, 0.0, back=False))
    folder = tmp_path / 'spill'
    assert not [p for p in folder.iterdir() if p.is_dir()]
    model.close()


def test_a_radius_below_the_wheels_reach_is_refused_in_one_line(tmp_path: Path) -> None:
    with pytest.raises(ParamError) as err:
        _model(tmp_path, 2.0)
    assert 'grid.resident_radius_m = 2 m is too small' in str(err.value)
    assert '\n' not in str(err.value)


def test_a_spill_dir_that_is_a_file_is_refused_in_one_line(tmp_path: Path) -> None:
    blocker = tmp_path / 'spill'
    blocker.write_text('not a folder')
    with pytest.raises(ParamError) as err:
        _model(tmp_path, 15.0)
    assert str(err.value).startswith('grid.spill_dir: ') and '\n' not in str(err.value)
    assert blocker.read_text() == 'not a folder'


def test_the_node_diagnostics_count_the_spilled_tiles_and_warn_of_a_full_disk(
    tmp_path: Path,
) -> None:
    from terrain_soil.bridge.inputs import InputTracker
    from terrain_soil.ros.diagnostics import diagnostic_statuses, LoopStats

    model = _model(tmp_path, 15.0)
    _leg(model, back=False)
    stats = LoopStats(0.01)

    def soil_status():
        statuses = diagnostic_statuses(
            stats.take_window(1.0), stats, InputTracker(model.params), model,
            target_rate_hz=100.0, input_age_s=0.0, stale_timeout_s=0.5, new_rejections={},
            pose_topic='',
        )
        return next(s for s in statuses if s.name.endswith(': soil'))

    status = soil_status()
    assert status.level == 0 and 'on disk' in status.message
    assert int(status.values['tiles_spilled']) > 0 and int(status.values['tiles_on_disk']) > 0
    model.spill_note = 'soil tiles kept in memory, spilling stopped: the disk is full'
    status = soil_status()
    assert status.level == 1 and status.message == model.spill_note
    model.close()
