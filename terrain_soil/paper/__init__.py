"""
Reproduction of the source paper's Section 4: scenarios, table, calibration, figures.

Each scenario only sets up a loading history or a sweep and leaves every
equation to :mod:`terrain_soil.physics` or the grid model
(:mod:`terrain_soil.core.model`):

- :mod:`~terrain_soil.paper.settings`: the conditions of Figs. 5-14 (speeds,
  saturations, radii, rut depths, friction angles);
- :mod:`~terrain_soil.paper.element`: the 1 cm^3 soil element under the tires
  of one side, pass by pass (Figs. 5-8);
- :mod:`~terrain_soil.paper.bulldozing`: lateral (turning) and longitudinal
  bulldozing of one tire (Figs. 9-14);
- :mod:`~terrain_soil.paper.resistance`: the incumbent semi-empirical motion
  resistance beside the grid model's;
- :mod:`~terrain_soil.paper.sweeps`: the speed, moisture, radius and friction-angle
  sweeps as tasks of the sweep executor (:mod:`terrain_soil.sweep.executor`), in
  this process or on Ray;
- :mod:`~terrain_soil.paper.rows`: the rows of that table, one builder per
  part of Section 4, read off the scenario results;
- :mod:`~terrain_soil.paper.table`: every scenario run, and the table of each
  number the paper reports beside the model's (markdown and CSV);
- :mod:`~terrain_soil.paper.calibration`: the grid search of the free parameters;
- :mod:`~terrain_soil.paper.figures`: one PNG per figure, drawn by
  :mod:`terrain_soil.report.plots`;
- :mod:`~terrain_soil.paper.cli`: ``terrain-soil-paper OUT_DIR [--params YAML]
  [--calibrate] [--ray [--address ADDR] [--workers N]]``.

The readings chosen for the paper's ambiguous percentages are documented in
``docs/paper_reproduction.md``.
"""
