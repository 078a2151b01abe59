"""terrain_soil: physics-based deformable-soil resistance for vehicle simulators."""

__version__ = '0.1.0'
