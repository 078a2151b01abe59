"""The first model of a process loads the step's compiled kernels (issue 13 §2: no stall)."""

from __future__ import annotations

import json
from pathlib import Path
import subprocess
import sys
import textwrap

CONFIG = Path(__file__).resolve().parents[1] / 'config'
SCRIPT = textwrap.dedent(
    """
    import json, sys
    from terrain_soil.core import grid_kernels, lowering, patch_stress
    kernels = [
        lowering.block_lowering, lowering.lowering_blocks, patch_stress._corner_angles,
        grid_kernels.gather_relaxed,
    ]
    before = [len(k.signatures) for k in kernels]
    from terrain_soil.core.model import TerrainModel
    from terrain_soil.core.params import TerrainParams
    params = TerrainParams.from_yaml(sys.argv[1]).replace({'grid.resolution_m': 0.1})
    model = TerrainModel(params)
    print(json.dumps({
        'before': before, 'after': [len(k.signatures) for k in kernels],
        'tiles': model.grid.n_tiles, 'time_s': model.time_s,
    }))
    """
)


def _first_model(config: str) -> dict:
    done = subprocess.run(
        [sys.executable, '-c', SCRIPT, str(CONFIG / config)],
        capture_output=True, text=True, timeout=300, check=True,
    )
    return json.loads(done.stdout.splitlines()[-1])


def test_building_the_first_model_loads_the_kernels_and_leaves_it_untouched():
    got = _first_model('stryker_cl.yaml')
    assert got['before'] == [0, 0, 0, 0]
    assert all(n >= 1 for n in got['after'])
    # The scratch model's steps left the real model's soil and clock alone.
    assert got['tiles'] == 0 and got['time_s'] == 0.0


def test_a_tracked_vehicle_warms_up_too():
    got = _first_model('m113_cl.yaml')
    assert all(n >= 1 for n in got['after'][:3]) and got['tiles'] == 0
