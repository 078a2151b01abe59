"""The one parameter schema: defaults file, YAML loading, validation messages."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
from terrain_soil.core import params
from terrain_soil.core.params import load_yaml, ParamError, SCHEMA, TerrainParams, validate

ROOT = Path(__file__).resolve().parents[1]


def test_config_file_is_the_schema_defaults(capsys):
    """config/stryker_cl.yaml is generated from the schema and says the same."""
    text = (ROOT / 'config' / 'stryker_cl.yaml').read_text()
    assert params.main(['--yaml']) == 0
    assert text == capsys.readouterr().out
    assert load_yaml(ROOT / 'config' / 'stryker_cl.yaml') == params.default_values()


def test_paper_tables_are_the_defaults():
    p = TerrainParams.from_mapping()
    assert p['vehicle.weight_kn'] == 169.0
    assert p['vehicle.tire_diameter_m'] == 1.118
    assert p['vehicle.tire_width_m'] == 0.279
    assert p['soil.cohesion_kpa'] == 27.4
    assert p['soil.friction_angle_deg'] == 17.0
    assert p['soil.shear_modulus_m'] == 0.10
    assert p['soil.bulk_density_g_cm3'] == 1.25
    assert p['soil.rebound_g_cm3'] == 0.02
    assert p['soil.time_constant_s'] == 0.2
    assert p.wheel_names == [f'wheel_{a}{s}' for a in range(1, 5) for s in 'lr']
    assert p['vehicle.spin_joint_names'][0] == 'wheel_1l_joint'


def test_si_views_convert_the_schema_units_once():
    """kN, kPa, deg, g/cm^3 and % become N, Pa, rad, kg/m^3 and fractions."""
    p = TerrainParams.from_mapping(
        {
            'vehicle.weight_kn': 100.0,
            'soil.rci_kpa': 400.0,
            'soil.cohesion_kpa': 20.0,
            'soil.friction_angle_deg': 30.0,
            'soil.bulk_density_g_cm3': 1.5,
            'soil.rebound_g_cm3': 0.03,
            'soil.compression_index_g_cm3': 0.3,
            'soil.preconsolidation_stress_kpa': 80.0,
            'soil.saturation_pct': 60.0,
            'soil.reference_saturation_pct': 40.0,
            'soil.saturation_slope_g_cm3': -0.2,
        }
    )
    expected = {
        'vehicle_weight_n': 100e3,
        'wheel_load_n': 12.5e3,
        'tire_radius_m': 0.559,
        'rating_cone_index_pa': 400e3,
        'cohesion_pa': 20e3,
        'friction_angle_rad': math.pi / 6,
        'bulk_density_kg_m3': 1500.0,
        'unit_weight_n_per_m3': 1500.0 * 9.80665,
        'rebound_kg_m3': 30.0,
        'compression_index_kg_m3': 300.0,
        'preconsolidation_stress_pa': 80e3,
        'saturation': 0.6,
        'reference_saturation': 0.4,
        'saturation_slope_kg_m3': -200.0,
    }
    for name, value in expected.items():
        assert getattr(p, name) == pytest.approx(value, rel=1e-15), name


def test_every_parameter_has_a_unit_and_a_description():
    for spec in SCHEMA:
        assert spec.description.rstrip().endswith(']'), spec.name
        if spec.value_type in ('double', 'integer', 'double_array'):
            assert spec.min_value is not None and spec.max_value is not None, spec.name


@pytest.mark.parametrize(
    ('change', 'message'),
    [
        ({'soil.friction_angle_deg': 95.0}, 'above its maximum 60.0'),
        ({'soil.cohesion_kpa': -1.0}, 'below its minimum'),
        ({'soil.cohesion_kpa': 'soft'}, 'expected a number'),
        ({'soil.cohesion_kpa': float('nan')}, 'must be finite'),
        ({'soil.unknown_kpa': 1.0}, 'unknown parameter'),
        ({'vehicle.wheel_x_m': [0.0]}, 'has 1 entries but vehicle.wheel_names has 8'),
        ({'vehicle.tire_deflection_m': 0.6}, 'smaller than the tire section height'),
        ({'grid.layer_bottoms_m': [0.1, 0.05, 0.6]}, 'must increase strictly'),
        ({'grid.layer_bottoms_m': [0.1, 0.3]}, 'at least 0.5 m'),
        ({'soil.compression_index_g_cm3': 0.02}, 'reloading'),
        ({'wrench_rate_hz': 500.0}, 'exceeds update_rate_hz'),
    ],
)
def test_validation_says_what_to_change(change, message):
    with pytest.raises(ParamError, match=message):
        validate(change)


def test_integers_are_accepted_for_doubles_but_not_bools():
    assert validate({'soil.cohesion_kpa': 20})['soil.cohesion_kpa'] == 20.0
    with pytest.raises(ParamError):
        validate({'soil.cohesion_kpa': True})


def test_load_yaml_reads_ros_params_files_and_reports_errors(tmp_path):
    good = tmp_path / 'good.yaml'
    good.write_text(
        'terrain_soil:\n  ros__parameters:\n    use_sim_time: true\n'
        '    soil:\n      cohesion_kpa: 10.0\n'
    )
    assert load_yaml(good)['soil.cohesion_kpa'] == 10.0
    wildcard = tmp_path / 'wild.yaml'
    wildcard.write_text('/**:\n  ros__parameters:\n    update_rate_hz: 200.0\n')
    assert load_yaml(wildcard)['update_rate_hz'] == 200.0
    bad = tmp_path / 'bad.yaml'
    bad.write_text('terrain_soil:\n  ros__parameters:\n    soil: {friction_angle_deg: 95.0}\n')
    with pytest.raises(ParamError, match='bad.yaml: soil.friction_angle_deg = 95.0'):
        load_yaml(bad)
    other = tmp_path / 'other.yaml'
    other.write_text('some_node:\n  ros__parameters:\n    x: 1.0\n')
    with pytest.raises(ParamError, match="no section for node 'terrain_soil'"):
        load_yaml(other)
    with pytest.raises(ParamError, match='does not exist'):
        load_yaml(tmp_path / 'missing.yaml')
    broken = tmp_path / 'broken.yaml'
    broken.write_text('a: [1, 2\n')
    with pytest.raises(ParamError, match='not readable YAML'):
        load_yaml(broken)


def test_cli_checks_a_file_and_prints_the_table(tmp_path, capsys):
    assert params.main([str(ROOT / 'config' / 'stryker_cl.yaml')]) == 0
    bad = tmp_path / 'bad.yaml'
    bad.write_text('terrain_soil:\n  ros__parameters:\n    update_rate_hz: 0.0\n')
    assert params.main([str(bad)]) == 2
    assert 'update_rate_hz = 0.0 is below its minimum' in capsys.readouterr().err
    assert params.main(['--markdown']) == 0
    table = capsys.readouterr().out
    assert table.count('\n') == len(SCHEMA) + 2  # header, rule, one row each
    assert '`soil.cohesion_kpa`' in table
