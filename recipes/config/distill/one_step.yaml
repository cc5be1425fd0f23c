# One-step CoRDE at the teacher's cadence: a plan per 4 control steps (as the teacher's), 1 call per warm replan and
# 1 per fresh plan. Each expert's one-call plans are scored against the teacher's own plans from the same input (its
# default scheme: 19 ancestral calls per warm replan from 0.3, 64 per plan from noise) by the energy score, so the
# student learns the distribution the teacher's SDE sampler draws, not one ODE endpoint.
# Routed by a fused router distilled from the exact rule. docs/corde_development.md ("One step") has what it reaches.
defaults:
  - corde
  - _self_

objective: energy
replan_start: 0.3     # the student's replans start where the teacher's do
replan_shift: 4
fresh_fraction: 0.25
fuse_steps: 2000
eval:
  n_action_steps: 4
  warm_start: 0.3
  nfe: 1
  fresh_nfe: 1
