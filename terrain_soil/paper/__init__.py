"""Reproduction of the source paper's Section 4: scenarios, table, calibration, figures."""
