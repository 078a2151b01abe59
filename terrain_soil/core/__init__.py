"""The model layer: parameter schema, wheel inputs, soil grid, stencils, results, the model."""
