# Benchmarks. part=table: every method x seed (resumable cells), then docs/results.md;
# part=latency: one action chunk per NFE and batch size; part=experts: batched vs looped LoRA
# experts and merged top-1 vs the teacher's forward. Each timing part in one process.
defaults:
  - _self_
  - data: default
  - model: transformer
  - diffusion: ddpm
  - eval: default
  - task: avoiding     # after the model/optim/eval groups: a task's yaml may set their values
  - logger: csv
  - budget: default

part: table
checkpoint: null      # a teacher checkpoint; null: the seed-0 diffusion_policy cell's, else an untrained teacher
corde_checkpoint: null  # part=latency: also time (and evaluate) this CoRDE policy (null: the seed-0 corde cell's)
vdd_checkpoint: null    # part=latency: also time (and evaluate) this VDD policy (null: the seed-0 vdd cell's)
seed: 0
device: auto
cache_dir: cache
progress: true
latency:
  nfes: [1, 8, 32, 64]
  corde_nfes: [1, 8, 32, 64]   # the issue's NFEs, as the teacher's
  batch_sizes: [1, 64]
  repeats: 20
  warmup: 3
  rounds: 5           # each latency: the median of 5 rounds of `repeats` calls
  quality: true       # also evaluate success / entropy at each NFE (needs a checkpoint)
  rollouts: true      # whole rollouts at each policy's own scheme: ms per control step (policy, simulator, collector)
  rollout_envs: [1, 64]
  rollout_rounds: 3   # rollouts per number of envs (seeds 0..n-1); the median is reported
  corde_schemes:      # the same CoRDE model timed per control step at more schemes (name -> sampling settings)
    fresh: {warm_start: null, n_action_steps: 4, refine_start: 0.2}  # 2 calls per plan, a plan per 4 steps
    fresh_correlated: {warm_start: null, n_action_steps: 4, refine_start: 0.2, noise_persistence: 0.8}
experts_bench:        # part=experts: the LoRA ensemble of distill/corde.yaml's size
  n_experts: 8
  rank: 3
  lora_mlp: false
  rounds: 5           # each timing: the median of 5 rounds of `repeats` calls

hydra:
  run:
    dir: outputs/${hydra:job.config_name}/${now:%Y-%m-%d_%H-%M-%S}
  job:
    chdir: false

table:                # part=table: each method at each seed, one cell each, cached under cache_dir/benchmark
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
