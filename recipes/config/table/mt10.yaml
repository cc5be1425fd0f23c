# @package table
# part=table on Meta-World MT10 (`python recipes/benchmark.py task=mt10`): the main methods on one teacher and
# one concept encoder, and incremental experts; its section of docs/results.md sits beside Avoiding's
seeds: [0, 1, 2]    # distillation / evaluation seeds
jobs: 2             # cells side by side (each then on one thread)
max_cells: null
only: null
common: [task=mt10] # every cell runs its recipe on MT10
report: docs/results.md
figures: docs
analysis: docs/mt10_analysis.md  # hand-written reading of the tables, embedded in the section
methods:
  diffusion_policy: {recipe: train_teacher, overrides: []}
  corde: {recipe: distill_corde, overrides: [distill=corde]}
  vdd: {recipe: distill_vdd, overrides: [vdd=trunk]}  # on the teacher's trunk, CoRDE's K / LoRA / budget
  evidence_only: {recipe: distill_corde, overrides: [distill=evidence_only]}
  incremental: {recipe: distill_incremental, overrides: []}
