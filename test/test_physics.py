"""Physics functions against closed-form oracles, published values and equilibrium."""

from __future__ import annotations

import math

import numpy as np
from numpy.testing import assert_allclose
import pytest
from terrain_soil import physics
from terrain_soil.physics import compaction


# --- Eq. 1: Boussinesq -----------------------------------------------------------
def _disk_integral(func, radius_m: float, n_r: int = 400, n_t: int = 256) -> float:
    """Integral over a disk of func(x, y) by the midpoint rule in polar coordinates."""
    r = (np.arange(n_r) + 0.5) / n_r * radius_m
    t = (np.arange(n_t) + 0.5) / n_t * 2 * np.pi
    rr, tt = np.meshgrid(r, t)
    area = rr * (radius_m / n_r) * (2 * np.pi / n_t)
    return float((func(rr * np.cos(tt), rr * np.sin(tt)) * area).sum())


@pytest.mark.parametrize('depth_m', [0.05, 0.2, 0.6])
def test_boussinesq_centreline_of_uniform_circle(depth_m):
    """Eq. 1 summed over a uniformly loaded disk equals q [1 - (1 + (a/z)^2)^-1.5]."""
    q, a = 100e3, 0.15

    def stress(x, y):
        return physics.boussinesq_sigma_z(q, np.hypot(x, y), depth_m)

    expected = q * (1.0 - (1.0 + (a / depth_m) ** 2) ** -1.5)
    assert_allclose(_disk_integral(stress, a), expected, rtol=2e-3)


@pytest.mark.parametrize('concentration', [3.0, 4.0, 6.0])
def test_boussinesq_equilibrium_on_a_plane(concentration):
    """The vertical stress on any horizontal plane integrates to the load, for any nu."""
    load, z = 10e3, 0.3

    def stress(x, y):
        return physics.boussinesq_sigma_z(load, np.hypot(x, y), z, concentration)

    total = _disk_integral(stress, 60.0 * z, n_r=6000)
    assert_allclose(total, load, rtol=2e-3)


def test_boussinesq_scalar_and_array_agree():
    scalar = physics.boussinesq_sigma_z(1e3, 0.1, 0.2)
    array = physics.boussinesq_sigma_z(np.array([1e3, 2e3]), np.array([0.1, 0.1]), 0.2)
    assert np.ndim(scalar) == 0
    assert_allclose(array, [scalar, 2 * scalar], rtol=1e-12)
    # Eq. 1 as the paper writes it.
    r, z = 0.1, 0.2
    assert_allclose(scalar, 3 / (2 * np.pi) / (1 + (r / z) ** 2) ** 2.5 * 1e3 / z**2, rtol=1e-12)


# --- Rectangle: Newmark's corner factors ----------------------------------------------
def _newmark(m: float, n: float) -> float:
    """Return Newmark's (1935) corner factor, arctan branch taken past m^2 n^2 = m^2 + n^2 + 1."""
    s = m * m + n * n + 1.0
    first = 2 * m * n * math.sqrt(s) / (s + m * m * n * n) * (s + 1.0) / s
    angle = math.atan2(2 * m * n * math.sqrt(s), s - m * m * n * n)  # in (0, pi): the branch
    return (first + angle) / (4 * math.pi)


@pytest.mark.parametrize(
    ('m', 'n', 'factor'),
    [  # Newmark's tabulated influence values (m = B/z, n = L/z), e.g. Das, Principles of
        # Geotechnical Engineering, table of I_3.
        (0.5, 0.5, 0.0840),
        (1.0, 1.0, 0.1752),
        (1.0, 2.0, 0.1999),
        (2.0, 2.0, 0.2325),
        (100.0, 100.0, 0.25),
    ],
)
def test_rectangle_corner_matches_newmark_table(m, n, factor):
    z = 0.2
    width, length = m * z, n * z
    corner = physics.rectangle_sigma_z(1.0, length, width, length / 2, width / 2, z)
    assert_allclose(corner, factor, atol=2e-4)


@pytest.mark.parametrize(('m', 'n'), [(0.3, 0.7), (1.5, 1.2), (3.0, 3.0), (5.0, 0.8), (10.0, 4.0)])
def test_rectangle_corner_matches_newmark_formula_across_the_branch(m, n):
    """Holl's form needs no branch; Newmark's does where m^2 n^2 > m^2 + n^2 + 1."""
    z = 0.1
    corner = physics.rectangle_sigma_z(1.0, n * z, m * z, n * z / 2, m * z / 2, z)
    assert_allclose(corner, _newmark(m, n), rtol=1e-10)


def test_rectangle_matches_direct_summation_of_eq1():
    q, length, width = 150e3, 0.6, 0.28
    n = 300
    xs = (np.arange(n) + 0.5) / n * length - length / 2
    ys = (np.arange(n) + 0.5) / n * width - width / 2
    gx, gy = np.meshgrid(xs, ys)
    dA = length * width / n**2
    points = np.array([[0.0, 0.0, 0.1], [0.35, 0.1, 0.05], [-0.2, 0.3, 0.2], [0.0, 0.0, 0.45]])
    for x, y, z in points:
        direct = physics.boussinesq_sigma_z(q * dA, np.hypot(x - gx, y - gy), z).sum()
        assert_allclose(physics.rectangle_sigma_z(q, length, width, x, y, z), direct, rtol=2e-3)


def test_rectangle_equilibrium():
    """The rectangle's stress on a plane at depth integrates to q L B."""
    q, length, width, z = 1e5, 0.5, 0.3, 0.25
    h = 0.02
    x = np.arange(-12, 12, h) + h / 2
    gx, gy = np.meshgrid(x, x)
    total = physics.rectangle_sigma_z(q, length, width, gx, gy, z).sum() * h * h
    assert_allclose(total, q * length * width, rtol=5e-3)


# --- Eq. 2: Cerruti -------------------------------------------------------------------
def test_cerruti_sign_and_form():
    h, z = 1e3, 0.2
    ahead = physics.cerruti_sigma_z(h, 0.1, 0.0, z)
    behind = physics.cerruti_sigma_z(h, -0.1, 0.0, z)
    beside = physics.cerruti_sigma_z(h, 0.0, 0.1, z)
    assert ahead > 0 > behind
    assert_allclose(behind, -ahead, rtol=1e-12)
    assert beside == 0.0
    # Eq. 2 as the paper writes it, with r cos(Theta) = x.
    r, x = 0.1, 0.1
    paper = 3 / (2 * np.pi) * x / (1 + (r / z) ** 2) ** 2.5 * h / z**3
    assert_allclose(ahead, paper, rtol=1e-12)


def test_cerruti_half_plane_integral_is_h_over_pi_and_total_zero():
    h, z = 1e3, 0.1
    # Polar integration over the half-plane x > 0 out to 200 z.
    n_r, n_t, rmax = 20000, 400, 200 * z
    r = (np.arange(n_r) + 0.5) / n_r * rmax
    t = (np.arange(n_t) + 0.5) / n_t * np.pi - np.pi / 2
    rr, tt = np.meshgrid(r, t)
    area = rr * (rmax / n_r) * (np.pi / n_t)
    half = (physics.cerruti_sigma_z(h, rr * np.cos(tt), rr * np.sin(tt), z) * area).sum()
    assert_allclose(half, h / np.pi, rtol=2e-3)
    tt_full = tt + np.pi / 2
    full = (
        physics.cerruti_sigma_z(h, rr * np.cos(tt_full * 2), rr * np.sin(tt_full * 2), z)
        * area
        * 2
    ).sum()
    assert abs(full) < 1e-6 * h


def test_rectangle_shear_matches_direct_summation():
    t, length, width = 30e3, 0.6, 0.28
    n = 300
    xs = (np.arange(n) + 0.5) / n * length - length / 2
    ys = (np.arange(n) + 0.5) / n * width - width / 2
    gx, gy = np.meshgrid(xs, ys)
    dA = length * width / n**2
    for x, y, z in [(0.4, 0.05, 0.1), (-0.4, -0.1, 0.1), (0.1, 0.3, 0.2)]:
        direct = physics.cerruti_sigma_z(t * dA, x - gx, y - gy, z).sum()
        closed = physics.rectangle_shear_sigma_z(t, length, width, x, y, z)
        assert_allclose(closed, direct, rtol=5e-3)


def test_patch_kernel_is_the_sum_of_the_three_solutions():
    rng = np.random.default_rng(7)
    x, y = rng.uniform(-1, 1, (2, 500))
    z = rng.uniform(0.01, 0.5, 500)
    reference = (
        physics.rectangle_sigma_z(1e5, 0.6, 0.28, x, y, z)
        + physics.rectangle_shear_sigma_z(2e4, 0.6, 0.28, x, y, z)
        + physics.rectangle_shear_sigma_z(-3e4, 0.28, 0.6, y, x, z)
    )
    assert_allclose(
        physics.patch_sigma_z(1e5, 2e4, -3e4, 0.6, 0.28, x, y, z), reference, rtol=1e-9, atol=1e-6
    )
    f32 = np.float32
    single = physics.patch_sigma_z(
        f32(1e5),
        f32(2e4),
        f32(-3e4),
        f32(0.6),
        f32(0.28),
        x.astype(f32),
        y.astype(f32),
        z.astype(f32),
    )
    assert single.dtype == np.float32
    assert_allclose(single, reference, atol=0.05)  # Pa, against ~1e5 Pa


@pytest.mark.parametrize('depth_m', [0.2, 0.45])
def test_froehlich_patch_with_factor_3_is_the_closed_rectangle(depth_m):
    """The 8 x 4 point-load sum of Eq. 1 at nu = 3 agrees with Holl's rectangle within 1 % of p."""
    pressure, length, width = np.array([180e3, 100e3]), np.array([0.415, 0.6]), 0.279
    x = np.array([[0.0, 0.1, 0.3, -0.2], [0.0, 0.2, -0.4, 0.0]])
    y = np.array([[0.0, 0.05, 0.2, 0.0], [0.1, 0.0, 0.0, -0.3]])
    z = np.full(x.shape, depth_m)
    summed = physics.froehlich_patch_sigma_z(pressure, length, width, x, y, z, 3.0)
    closed = physics.rectangle_sigma_z(pressure[:, None], length[:, None], width, x, y, z)
    assert_allclose(summed, closed, rtol=0, atol=0.01 * pressure.max())
    # A higher factor concentrates the stress under the patch (Froehlich, Soehne).
    soft = physics.froehlich_patch_sigma_z(pressure, length, width, x, y, z, 5.0)
    assert (soft[:, 0] > summed[:, 0]).all()


# --- Contact patch ---------------------------------------------------------------------
def test_contact_patch_of_the_stryker_tire():
    """
    Chord and front arc of the Stryker tire, by hand.

    R = 0.559 m, delta = 0.04 m: chord 2 sqrt(0.04 x 1.078) = 0.4153 m; at z = 0.05 m the
    front arc sqrt(0.05 x 1.068) = 0.2311 m makes 0.6464 m (docs/paper_reproduction.md).
    """
    radius, deflection = 0.559, 0.04
    assert_allclose(physics.flat_contact_length_m(radius, deflection), 0.415307115, rtol=1e-9)
    assert_allclose(physics.rolling_radius_m(radius, deflection), 0.519, rtol=1e-12)
    length, offset = physics.contact_patch(0.05, radius, deflection)
    assert_allclose(length, 0.415307115 + 0.231084400, rtol=1e-9)
    assert_allclose(offset, 0.5 * 0.231084400, rtol=1e-9)
    # Arrays broadcast; the sinkage is clipped to [0, R] (no patch behind, at most a half tire).
    z = np.array([-0.1, 0.0, 0.05, radius, 2.0])
    length, offset = physics.contact_patch(z, radius, deflection)
    assert_allclose(offset, [0.0, 0.0, 0.1155422, 0.5 * radius, 0.5 * radius], rtol=1e-7)
    assert_allclose(length - 2.0 * offset, 0.415307115, rtol=1e-9)


# --- Eq. 3 and the compaction law ------------------------------------------------------
LAW = physics.CompactionLaw(
    reference_density_kg_m3=1270.0,
    reference_stress_pa=20e3,
    compression_index_kg_m3=200.0,
    saturation=0.5,
    reference_saturation=0.5,
    saturation_slope_kg_m3=300.0,
    rebound_kg_m3=20.0,
    time_constant_s=0.2,
)


def test_virgin_curve_eq3():
    rho = physics.virgin_compression_density(200e3, 1270.0, 20e3, 200.0, 0.7, 0.5, 300.0)
    assert_allclose(rho, 1270.0 + 300.0 * 0.2 + 200.0 * 1.0)


def _hold(state, stress, seconds, dt=0.001):
    rho, plastic, smax = state
    for _ in range(int(round(seconds / dt))):
        rho, plastic, smax = physics.compaction_step(rho, plastic, smax, stress, dt, LAW)
    return rho, plastic, smax


def test_loading_follows_virgin_curve_unloading_recovers_rebound_reloading_adds_nothing():
    start = (np.array([1250.0]), np.array([1250.0]), np.array([20e3]))
    loaded = _hold(start, np.array([200e3]), 6.0)
    assert_allclose(loaded[0], LAW.virgin_density(200e3), atol=1e-6)
    unloaded = _hold(loaded, np.array([0.0]), 6.0)
    assert_allclose(loaded[0] - unloaded[0], LAW.rebound_kg_m3, atol=1e-6)
    reloaded = _hold(unloaded, np.array([150e3]), 6.0)
    again = _hold(reloaded, np.array([0.0]), 6.0)
    assert_allclose(again[0], unloaded[0], atol=1e-6)  # no permanent compaction
    assert reloaded[0] < loaded[0]


def test_time_constant_sets_the_rate():
    start = (np.array([1250.0]), np.array([1250.0]), np.array([20e3]))
    target = LAW.virgin_density(200e3)
    after_tau = _hold(start, np.array([200e3]), LAW.time_constant_s)[0]
    # The target rises to the virgin curve at once; the density closes 1 - 1/e of the gap.
    assert_allclose((after_tau - 1250.0) / (target - 1250.0), 1 - math.exp(-1), rtol=1e-3)


def test_compaction_power_is_never_negative_and_matches_work():
    stress = np.array([100e3, 100e3])
    old = np.array([1300.0, 1300.0])
    new = np.array([1310.0, 1290.0])
    power = physics.compaction_power_w(stress, old, new, 1e-6, 0.01)
    assert power[1] == 0.0
    assert_allclose(power[0], 100e3 * math.log(1310 / 1300) * 1e-6 / 0.01)
    assert compaction is physics.compaction


# --- Eq. 4: Janosi-Hanamoto -------------------------------------------------------------
@pytest.mark.parametrize('j', [0.0, 0.05, 0.1, np.array([0.01, 1.0])])
def test_janosi_hanamoto(j):
    tau = physics.janosi_hanamoto_shear_stress(100e3, j, 27.4e3, math.radians(17), 0.1)
    expected = (27.4e3 + 100e3 * math.tan(math.radians(17))) * (1 - np.exp(-np.asarray(j) / 0.1))
    assert_allclose(tau, expected, rtol=1e-12)


def test_thrust_tends_to_capacity_and_vanishes_without_slip():
    args = {
        'normal_load_n': 21e3,
        'contact_area_m2': 0.2,
        'contact_length_m': 0.7,
        'cohesion_pa': 27.4e3,
        'friction_angle_rad': math.radians(17),
        'shear_modulus_m': 0.1,
    }
    capacity = 27.4e3 * 0.2 + 21e3 * math.tan(math.radians(17))
    assert physics.janosi_hanamoto_thrust(slip=0.0, **args) == 0.0
    assert_allclose(
        physics.janosi_hanamoto_thrust(slip=1.0, **args),
        capacity * (1 - 0.1 / 0.7 * (1 - math.exp(-7))),
        rtol=1e-12,
    )
    assert physics.janosi_hanamoto_thrust(slip=-0.5, **args) < 0


# --- Eqs. 5-6: bulldozing -----------------------------------------------------------------
def test_flow_value():
    assert_allclose(physics.flow_value(math.radians(30)), 3.0, rtol=1e-12)
    assert_allclose(physics.flow_value(0.0), 1.0)


def test_passive_bulldozing_force_and_reduction():
    n_phi = physics.flow_value(math.radians(17))
    expected = 0.3 * (0.5 * 12e3 * 0.1**2 * n_phi + 2 * 27.4e3 * 0.1 * math.sqrt(n_phi))
    full = physics.passive_bulldozing_force(0.3, 0.1, 12e3, 27.4e3, math.radians(17))
    assert_allclose(full, expected, rtol=1e-12)
    reduced = physics.passive_bulldozing_force(
        0.3, 0.1, 12e3, 27.4e3, math.radians(17), shear_displacement_m=0.1, shear_modulus_m=0.1
    )
    assert_allclose(reduced, expected * (1 - math.exp(-1)), rtol=1e-12)
    assert physics.passive_bulldozing_force(0.3, -0.1, 12e3, 27.4e3, 0.3) == 0.0


def test_longitudinal_wedge_onset_near_paper():
    """Section 4.3: no longitudinal bulldozing until ~11.5 cm of sinkage (Tables 1-2)."""
    radius, phi = 1.118 / 2, math.radians(17)
    onset = radius * (1 - math.cos(math.pi / 4 - phi / 2))
    assert_allclose(onset, 0.1096, atol=5e-4)
    assert abs(onset - 0.115) / 0.115 < 0.05  # within 5 % of the paper's "approximately"
    z = np.array([0.05, onset, 0.2])
    wedge = physics.longitudinal_wedge_height(z, radius, phi)
    assert_allclose(wedge, [0.0, 0.0, 0.2 - onset], atol=1e-12)


# --- Turning --------------------------------------------------------------------------------
def test_turning_slide_out_is_where_demand_meets_capacity():
    load, area, length, z = 21.1e3, 0.19, 0.69, 0.05
    c, phi, gamma, k = 27.4e3, math.radians(17), 12.26e3, 0.1
    capacity = physics.lateral_shear_capacity_n(
        load, area, c, phi
    ) + physics.lateral_bulldozing_capacity_n(length, z, gamma, c, phi)
    radius = np.array([10.0, 30.0])
    vmax = physics.max_turning_speed_m_s(radius, capacity, load)
    demand_at_vmax = physics.lateral_force_demand_n(load, vmax, radius)
    assert_allclose(demand_at_vmax, capacity, rtol=1e-12)
    j = physics.lateral_displacement_m(np.array([0.5, 0.999, 1.0]) * capacity, capacity, k)
    assert_allclose(j[:2], [-k * math.log(0.5), -k * math.log(0.001)], rtol=1e-9)
    assert np.isinf(j[2])
    # The displacement mobilizes exactly the demand through (1 - exp(-j/K)).
    assert_allclose(capacity * (1 - np.exp(-j[0] / k)), 0.5 * capacity)


def test_lateral_power_grows_with_speed_fifth_power_at_small_load():
    """Demand ~ v^2 and j ~ demand, so F j v / l ~ v^5: 1.5 orders per doubling (paper 4.2)."""
    load, capacity, k, length = 21e3, 1e6, 0.1, 0.7
    v = np.array([1.5, 3.0])
    demand = physics.lateral_force_demand_n(load, v, 30.0)
    power = physics.lateral_power_w(
        demand, physics.lateral_displacement_m(demand, capacity, k), v, length
    )
    assert_allclose(np.log10(power[1] / power[0]), 5 * math.log10(2), rtol=1e-3)
