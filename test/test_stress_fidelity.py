"""The model's stresses as the soil receives them: sigma_z_at, depth below the rutted surface."""

import math

import numpy as np
from numpy.testing import assert_allclose
import pytest
from terrain_soil.core.model import TerrainModel
from terrain_soil.core.vehicle import WheelStates
from test_model import drive_straight, single_wheel_params


def _one_wheel_states(x_m=0.0, y_m=0.0, heading_rad=0.0, speed_m_s=0.0):
    one = np.ones(1)
    return WheelStates(
        x_m=one * x_m,
        y_m=one * y_m,
        heading_rad=one * heading_rad,
        vx_m_s=one * speed_m_s,
        vy_m_s=one * 0.0,
        spin_rad_s=one * 0.0,
        yaw_rate_rad_s=one * 0.0,
    )


def _element_points(model, result):
    """World position, depth and received stress of every stencil element of one wheel."""
    xi, eta, depth, _, _, sigma, valid = result.extras['stress_pairs']
    patches = model.patches
    c, s = patches.cos_heading[:, None], patches.sin_heading[:, None]
    x = patches.centre_x_m[:, None] + c * xi - s * eta
    y = patches.centre_y_m[:, None] + s * xi + c * eta
    keep = valid > 0
    return x[keep], y[keep], depth[keep], sigma[keep]


@pytest.mark.parametrize(
    'extra',
    [
        {},
        {'soil.concentration_factor': 5.0},
        {'model.cerruti': False},
        {'vehicle.contact_model': 'keller2005'},
        {'vehicle.contact_model': 'keller2005', 'soil.concentration_factor': 4.5},
    ],
    ids=['nu3', 'nu5', 'no-cerruti', 'keller', 'keller-nu4.5'],
)
def test_sigma_z_at_equals_what_the_elements_received(extra):
    """After a step, sigma_z_at at each element's position and depth is the stress it got."""
    model = TerrainModel(single_wheel_params(**extra))
    results = drive_straight(model, seconds=0.3, heading_rad=math.radians(23.0))
    x, y, depth, sigma = _element_points(model, results[-1])
    assert len(x) > 100
    got = model.sigma_z_at(x, y, depth)
    # The grid computes in float32 patch coordinates, sigma_z_at in float64.
    assert_allclose(got, sigma, rtol=2e-4, atol=1e-3 * float(model.patches.pressure_pa[0]))
    assert got.max() > 0.5 * float(model.patches.pressure_pa[0])


def test_sigma_z_at_before_any_step_is_zero_and_broadcasts():
    """No patches yet: zero; the inputs broadcast and the output takes their shape."""
    model = TerrainModel(single_wheel_params())
    assert (model.sigma_z_at(0.0, 0.0, [0.05, 0.1]) == 0.0).all()
    model.step(0.002, _one_wheel_states())
    column = model.sigma_z_at(model.patches.centre_x_m[0], 0.0, np.array([[0.05], [0.5]]))
    assert column.shape == (2, 1)
    assert column[0, 0] > column[1, 0] > 0.0


def _rutted(model, depth_gain_kg_m3, layers):
    """Allocate the tile around the origin and densify ``layers`` there (an old rut)."""
    grid = model.grid
    t = grid.tile_cells
    for tx in (-1, 0):
        for ty in (-1, 0):
            slot = grid.tile_slot(tx, ty)
            for k in layers:
                grid.layer_values(grid.density, k)[slot] += depth_gain_kg_m3
                grid.layer_values(grid.plastic_density, k)[slot] += depth_gain_kg_m3
    assert t > 0
    return model


def test_a_deep_rut_raises_the_stress_on_the_soil_below():
    """
    The same wheel on fresh and on rutted soil: the deeper elements are nearer its patch.

    The top three layers are densified by 0.3 g/cm^3 before the step (about
    2.4 cm of rut); the patch is the same in both (the sinkage the first step
    starts from is zero), so only the depth of the elements below the current
    surface differs.
    """
    fresh = _rutted(TerrainModel(single_wheel_params()), 0.0, [])
    rut = _rutted(TerrainModel(single_wheel_params()), 300.0, [0, 1, 2])
    wheel = _one_wheel_states(x_m=0.0, y_m=0.0)
    a = fresh.step(0.002, wheel)
    b = rut.step(0.002, wheel)
    xa, ya, za, sa = _element_points(fresh, a)
    xb, yb, zb, sb = _element_points(rut, b)
    assert_allclose(xa, xb)
    layer = rut.stencils.current.layer[0][rut.stencils.current.valid[0] > 0]
    deep = layer == 3
    under = deep & (np.abs(xa - fresh.patches.centre_x_m[0]) < 0.15) & (np.abs(ya) < 0.1)
    assert under.any()
    assert (zb[deep] < za[deep]).all()
    assert (sb[under] > 1.05 * sa[under]).all()
    # With the depth from the original surface the rut changes nothing.
    off = {'model.depth_from_surface': False}
    fresh_off = _rutted(TerrainModel(single_wheel_params(**off)), 0.0, [])
    rut_off = _rutted(TerrainModel(single_wheel_params(**off)), 300.0, [0, 1, 2])
    _, _, _, sa_off = _element_points(fresh_off, fresh_off.step(0.002, wheel))
    _, _, _, sb_off = _element_points(rut_off, rut_off.step(0.002, wheel))
    assert_allclose(sb_off, sa_off, rtol=1e-6)
    assert_allclose(sa_off, sa, rtol=1e-6)


def _set_rut(model, rut_depth_m, x_end_m=math.inf):
    """
    Compress the top five layers by ``rut_depth_m`` in all, keeping each layer's mass.

    Only cells that end at or behind ``x_end_m`` are compressed (a coarse cell by
    its whole extent), in the tiles around the origin.
    """
    grid = model.grid
    t = grid.tile_cells
    top = grid.layer_bottoms_m[4]
    for tx in range(-2, 2):
        for ty in (-1, 0):
            slot = grid.tile_slot(tx, ty)
            for k in range(5):
                # The layer's own cells, each at its anchor column.
                local = grid.layout.element_column[grid.layout.layer_slice(k)]
                cx = tx * t + local % t
                level = int(grid.layer_level[k])
                cell_end_m = (((cx >> level) + 1) << level) * grid.resolution_m
                h = grid.layer_thickness_m[k]
                density = grid.initial_density_kg_m3 * h / (h - rut_depth_m * h / top)
                behind = cell_end_m <= x_end_m
                grid.layer_values(grid.density, k)[slot, behind] = density
                grid.layer_values(grid.plastic_density, k)[slot, behind] = density


def test_wedge_forms_below_the_surface_ahead():
    """
    A wheel 15 cm deep in a rut bulldozes only where the soil ahead stands higher.

    Behind the front edge of its patch the soil is 15 cm down (past the paper's
    11.5 cm onset of bulldozing); when the soil ahead is fresh the wheel pushes a
    wedge, when the rut continues ahead it pushes none. (The soil is nearly dry, so
    that the rut's density, twice the undisturbed one, is below its air-void limit.)
    """
    dry = {'soil.saturation_pct': 2.0}
    moving = _one_wheel_states(speed_m_s=3.0)
    sinkage = np.array([0.15])
    ends = {}
    for name, ahead_fresh in (('step', True), ('rut', False)):
        model = TerrainModel(single_wheel_params(**dry))
        length, offset = model.contact_patch(sinkage)
        front_m = float(offset[0] + 0.5 * length[0])
        _set_rut(model, 0.15, front_m if ahead_fresh else math.inf)
        model._sinkage = sinkage.copy()
        ends[name] = model.step(0.002, moving)
    assert ends['step'].sinkage_m[0] > 0.12
    assert ends['rut'].sinkage_m[0] > 0.14
    assert ends['step'].power_longitudinal_bulldozing_w[0] > 0.0
    assert ends['rut'].power_longitudinal_bulldozing_w[0] == 0.0
    # Measured from the original surface, the rut would bulldoze as much as the step.
    model = TerrainModel(single_wheel_params(**dry, **{'model.depth_from_surface': False}))
    _set_rut(model, 0.15)
    model._sinkage = sinkage.copy()
    assert model.step(0.002, moving).power_longitudinal_bulldozing_w[0] > 0.0


# --- keller2005: the tire's footprint on the grid --------------------------------------
@pytest.mark.parametrize('nu', [3.0, 5.0])
def test_keller_footprint_on_the_grid_matches_soilflex(nu):
    """The grid's footprint integration gives SoilFlex's sigma_z under the tire to 2 %."""
    from terrain_soil.core.params import TerrainParams
    from terrain_soil.paper.stress_profile import (
        SOILFLEX_DEPTHS_M,
        SOILFLEX_SIGMA_Z_KPA,
        stress_profiles,
    )

    params = TerrainParams.from_mapping()
    depths = np.array(SOILFLEX_DEPTHS_M)
    profiles = {
        (prof.contact_model, prof.concentration): prof
        for prof in stress_profiles(params, depths)
    }
    keller = profiles[('keller2005', nu)].sigma_z_pa / 1e3
    assert_allclose(keller, SOILFLEX_SIGMA_Z_KPA[nu], rtol=0.02)
    # The paper's uniform patch misses the peak under the centre: 20-35 % low in the top 12 cm.
    uniform = profiles[('uniform', nu)].sigma_z_pa / 1e3
    top = depths <= 0.125
    assert (uniform[top] < 0.82 * np.array(SOILFLEX_SIGMA_Z_KPA[nu])[top]).all()


def test_keller_footprint_length_and_load():
    """keller2005: Keller's length whatever the sinkage, the wheel load carried, centred."""
    model = TerrainModel(single_wheel_params(**{'vehicle.contact_model': 'keller2005'}))
    fp = model.loading.footprint
    length, offset = model.contact_patch(np.array([0.0, 0.05, 0.2]))
    assert_allclose(length, fp.length_m)
    assert_allclose(length, 0.47 + 0.11 * 1.118**2, rtol=1e-6)
    assert (offset == 0.0).all()
    model.step(0.002, _one_wheel_states())
    patches = model.patches
    assert_allclose(patches.pressure_pa * patches.area_m2, model.params.wheel_load_n)
    assert (patches.cells.pressure_pa > 0.0).all()
    assert_allclose(patches.cells.load_n, model.params.wheel_load_n, rtol=1e-9)
    uniform = TerrainModel(single_wheel_params())
    assert uniform.loading.footprint is None
    grown, _ = uniform.contact_patch(np.array([0.0, 0.05]))
    assert grown[1] > grown[0]


def test_keller_rut_follows_the_footprint():
    """The keller2005 rut is deepest under the tire's centre line, as its stress peak."""
    ruts = {}
    for contact in ('uniform', 'keller2005'):
        model = TerrainModel(single_wheel_params(**{'vehicle.contact_model': contact}))
        drive_straight(model, seconds=1.0)
        cols = model.grid.columns()
        row = (cols['x_m'] > 1.0) & (cols['x_m'] < 2.0)
        y = cols['y_m'][row]
        rut = cols['rut_depth_m'][row]
        centre = rut[np.abs(y) < 0.03].mean()
        edge = rut[np.abs(np.abs(y) - 0.125) < 0.03].mean()
        ruts[contact] = centre / edge
    assert ruts['keller2005'] > ruts['uniform']
    assert ruts['keller2005'] > 1.1


# --- compaction stress measure and the air-void limit, in the grid model -----------------
def test_mean_stress_drives_compaction_when_asked():
    """compaction_stress mean: the elements get p (less than sigma_z below the centre)."""
    from terrain_soil.core.params import ParamError

    vertical = TerrainModel(single_wheel_params())
    mean = TerrainModel(single_wheel_params(**{'soil.compaction_stress': 'mean'}))
    rv = drive_straight(vertical, seconds=0.5)[-1]
    rm = drive_straight(mean, seconds=0.5)[-1]
    assert 0.0 < rm.energy_by_mechanism_j[0, 0] < rv.energy_by_mechanism_j[0, 0]
    x, y, depth, sigma = _element_points(mean, rm)
    sigma_z = mean.sigma_z_at(x, y, depth)
    under = sigma_z > 0.5 * float(mean.patches.pressure_pa[0])
    assert sigma[under].mean() < 0.95 * sigma_z[under].mean()
    with pytest.raises(ParamError, match='concentration_factor above 2'):
        TerrainModel(
            single_wheel_params(
                **{'soil.compaction_stress': 'mean', 'soil.concentration_factor': 2.0}
            )
        )


@pytest.mark.parametrize('saturation_pct', [30.0, 70.0])
def test_repeated_passes_stay_below_the_zero_air_voids_line(saturation_pct):
    """
    Ten slow passes of a 4x overloaded tire in one rut: no element passes the limit.

    At S = 70 % the densest elements reach the cap; at S = 30 % they stay far from it.
    """
    from terrain_soil import physics
    from terrain_soil.core.model import compaction_law

    model = TerrainModel(
        single_wheel_params(
            **{'soil.saturation_pct': saturation_pct, 'vehicle.weight_kn': 4 * 169.0 / 8}
        )
    )
    for _ in range(10):
        drive_straight(model, seconds=0.6, speed_m_s=0.5)
    law = compaction_law(model.params)
    zav = float(physics.zero_air_voids_density_kg_m3(law.particle_density_kg_m3,
                                                     law.water_content))
    n = model.grid.n_tiles
    densest = float(model.grid.density[:n].max())
    assert densest <= law.max_density() <= zav
    assert law.max_density() == pytest.approx(0.98 * zav)
    if saturation_pct == 70.0:
        assert densest > law.max_density() - 30.0
    else:
        assert densest < law.max_density() - 100.0


def test_a_footprint_that_cannot_carry_the_load_is_refused_as_a_parameter():
    """keller2005 with a load no alpha can carry: one ParamError, at start and live."""
    from terrain_soil.core.params import ParamError, TerrainParams

    heavy = {'vehicle.contact_model': 'keller2005', 'vehicle.weight_kn': 5000.0}
    with pytest.raises(ParamError, match='keller2005: wheel load 625 kN exceeds .* uniform'):
        TerrainParams.from_mapping(heavy)
    model = TerrainModel({'vehicle.weight_kn': 5000.0})
    with pytest.raises(ParamError, match='keller2005'):
        model.update_parameters({'vehicle.contact_model': 'keller2005'})
    assert model.params['vehicle.contact_model'] == 'uniform'
    assert model.loading.footprint is None
