# @package table
# part=table on Avoiding: each method at each seed, one cell each, cached under cache_dir/benchmark
seeds: [0, 1, 2]    # distillation / evaluation seeds (one teacher and one concept encoder, seed 0)
jobs: 2             # cells side by side (each then on one thread)
max_cells: null     # run at most this many missing cells this time (null: all)
only: null          # a list of method names to run now (the report still shows every finished cell)
common: []          # overrides for every cell (e.g. [budget=smoke])
report: docs/results.md
figures: docs       # where the report's pictures go
analysis: docs/benchmark_analysis.md  # hand-written reading of the tables, embedded in the report
methods:            # name -> the recipe and overrides that make it; identical data, trunk, K, budgets
  diffusion_policy: {recipe: train_teacher, overrides: []}
  corde: {recipe: distill_corde, overrides: [distill=corde]}
  vdd: {recipe: distill_vdd, overrides: []}
  evidence_only: {recipe: distill_corde, overrides: [distill=evidence_only]}
  identity_pce: {recipe: distill_corde, overrides: [distill=identity_pce]}
  fixed_lambda: {recipe: distill_corde, overrides: [distill=fixed_lambda]}
  router_e2e: {recipe: distill_corde, overrides: [distill=router_e2e]}
  beta0: {recipe: distill_corde, overrides: [distill=beta0]}
  evidence_only_random_b: {recipe: distill_corde, overrides: [distill=evidence_only_random_b]}
  paper: {recipe: distill_corde, overrides: [distill=paper]}
  no_assignment: {recipe: distill_corde, overrides: [distill=no_assignment]}
  score_evidence: {recipe: distill_corde, overrides: [distill=score_evidence]}
  oracle_concepts: {recipe: distill_corde, overrides: [distill=corde, concepts=oracle]}
  oracle_no_assignment: {recipe: distill_corde, overrides: [distill=no_assignment, concepts=oracle]}
  # like for like: each policy at the other's scheme (the same models as diffusion_policy / corde)
  diffusion_policy_corde_scheme: {recipe: train_teacher, overrides: [eval.nfe=1, eval.sampler=ddim, eval.n_action_steps=1,
                                                                     eval.warm_start=0.2, eval.fresh_start=0.8]}
  corde_teacher_cadence: {recipe: distill_corde, overrides: [distill=corde, distill.eval.n_action_steps=4]}
  # CoRDE distilled for the teacher's cadence (distill=cadence: a plan per 4 steps, 1 call per warm replan, 2 for
  # the first plan, routed by the fused router), and the teacher at that same scheme
  corde_cadence: {recipe: distill_corde, overrides: [distill=cadence]}
  diffusion_policy_cadence: {recipe: train_teacher, overrides: [eval.nfe=1, eval.sampler=ddim, eval.n_action_steps=4,
                                                                eval.warm_start=0.2, eval.fresh_nfe=2, eval.fresh_start=0.8]}
  # one-step CoRDE (distill=one_step: a plan per 4 steps, 1 call per plan, distilled onto the teacher's own plans by the
  # energy score), its evidence-only twin on the same bank, and the teacher at that scheme
  corde_one_step: {recipe: distill_corde, overrides: [distill=one_step]}
  evidence_only_one_step: {recipe: distill_corde, overrides: [distill=one_step, distill.lambda_max=0.0]}
  diffusion_policy_one_step: {recipe: train_teacher, overrides: [eval.nfe=1, eval.sampler=ddim, eval.n_action_steps=4,
                                                                 eval.warm_start=0.3, eval.fresh_nfe=1, eval.fresh_start=0.8]}
  # the same models as diffusion_policy / corde, every plan from noise, a plan per 4 steps (no warm start)
  diffusion_policy_fresh: {recipe: train_teacher, overrides: [eval.warm_start=null]}
  corde_fresh: {recipe: distill_corde, overrides: [distill=corde, eval.warm_start=null, distill.eval.warm_start=null,
                                                   distill.eval.n_action_steps=4, distill.eval.refine_start=0.2]}
  # as the two above, with each env's plan noise AR(1) over its plans (rho 0.8); the teacher by 16-step DDIM,
  # which maps correlated noise to correlated plans (ancestral sampling re-draws noise at every step)
  diffusion_policy_fresh_correlated: {recipe: train_teacher, overrides: [eval.warm_start=null, eval.sampler=ddim,
                                                                         eval.nfe=16, eval.noise_persistence=0.8]}
  corde_fresh_correlated: {recipe: distill_corde, overrides: [distill=corde, eval.warm_start=null,
                                                              distill.eval.warm_start=null, distill.eval.n_action_steps=4,
                                                              distill.eval.refine_start=0.2,
                                                              distill.eval.noise_persistence=0.8]}
