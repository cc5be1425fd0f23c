# The paper's configuration read literally: evidence in score units with temperature 1
# (r = q exp(-||u_T - u_z||^2), u = -eps / sigma_t), P_CE from a random start updated by EM/EMA from
# step 0 (no assignment, no hold), plain score matching on the teacher's epsilon at every noise level,
# and the teacher's own SDE sampling and execution scheme at inference (Algorithm 2).
defaults:
  - corde
  - _self_

relative_evidence: false
score_evidence: true
evidence_temperature: 1.0
mapping_init: uniform
mapping_init_noise: 1.0   # softmax of N(0, 1) logits per concept: a random start (0 would stay exactly uniform)
mapping_warmup: 0
target_steps: 1           # the teacher's own epsilon: the paper's score matching
loss_weighting: uniform
fresh_start: 1.0          # timesteps over the whole schedule
fresh_fraction: 0.0
fresh_target: fresh_start   # no fresh rows (fresh_fraction 0): the setting is moot, target_steps 1 needs it
eval:
  nfe: 64
  sampler: ancestral
  n_action_steps: null    # eval/*: a plan per 4 steps
  warm_start: null        # eval/*: warm start 0.3, as the teacher
