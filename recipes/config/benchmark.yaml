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
  - table: ${task}     # part=table: the task's methods and report section (recipes/config/table/<task>.yaml)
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
resume: false         # true: a killed build continues from its last training checkpoint (bit-identical)
checkpoint_every: 500 # training steps between checkpoints in cache/<kind>/<fingerprint>.resume (0: none)
reuse_stale: false    # true: reuse an artefact built by other code (same config), flagged in every report
retrain: []           # artefact kinds built anew even when cached, e.g. [teacher, corde] (demos, concepts, vdd; [all])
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
scale:                # part=scale: throughput, memory and resume cost (each measurement its own process)
  train_kinds: [teacher, corde]
  train_processes: [1, 2]   # 2: torchrun with gloo, the same global batch
  train_steps: 30
  train_batch: 64
  memory_experts: [8, 16, 32]
  memory_batches: [64, 256]
  memory_steps: 3
  resume_steps: 10
  eval_nfe: 1
  eval_workers: [1, 2, 4]
  eval_tasks:
    - {task: avoiding, n_episodes: 64}
    - {task: mt10, n_episodes: 40, env: {max_steps: 150}}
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
