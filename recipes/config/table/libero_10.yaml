# @package table
# part=table on LIBERO's suite libero_10 (`python recipes/benchmark.py task=libero_10`): the task-conditioned teacher,
# CoRDE, evidence-only and VDD on the teacher's trunk, one teacher and one concept encoder; its own section of
# docs/results.md (not run yet: docs/libero.md)
seeds: [0, 1, 2]
jobs: 2
max_cells: null
only: null
common: [task=libero_10]
report: docs/results.md
figures: docs
analysis: null
methods:
  diffusion_policy: {recipe: train_teacher, overrides: []}
  corde: {recipe: distill_corde, overrides: [distill=corde]}
  vdd: {recipe: distill_vdd, overrides: [vdd=trunk]}  # on the teacher's trunk, CoRDE's K / LoRA / budget
  evidence_only: {recipe: distill_corde, overrides: [distill=evidence_only]}
