# CoRDE at the teacher's cadence: a plan per 4 control steps (as the teacher's), 1 call per warm replan and
# 2 for an episode's first plan, distilled on rows shaped as those replans (the chunk shifted by 4, padded,
# noised to the warm start), routed by a fused router distilled from the exact rule.
# docs/corde_development.md ("At the teacher's cadence") has what it reaches.
defaults:
  - corde
  - _self_

replan_fraction: 0.25
replan_start: 0.2
replan_shift: 4
fuse_steps: 2000      # the one-call planner routes by a fused router (no concept encoder per plan)
eval:
  n_action_steps: 4
  warm_start: 0.2
  nfe: 1
  fresh_nfe: 2
