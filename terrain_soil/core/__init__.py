"""Parameters schema, soil grid storage and the terrain model."""
