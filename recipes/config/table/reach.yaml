# @package table
# part=table on reach (`python recipes/benchmark.py task=reach`): the main methods on one teacher; its own section of docs/results.md
seeds: [0, 1, 2]
jobs: 2
max_cells: null
only: null
common: [task=reach]
report: docs/results.md
figures: docs
analysis: null
methods:
  diffusion_policy: {recipe: train_teacher, overrides: []}
  corde: {recipe: distill_corde, overrides: [distill=corde]}
  vdd: {recipe: distill_vdd, overrides: []}
  evidence_only: {recipe: distill_corde, overrides: [distill=evidence_only]}
