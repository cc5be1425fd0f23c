# Benchmarks. part=latency: one action chunk per NFE and batch size; part=experts: batched vs
# looped LoRA experts and merged top-1 vs the teacher's forward. Each part in one process.
defaults:
  - _self_
  - env: avoiding
  - data: avoiding
  - model: transformer
  - diffusion: ddpm
  - eval: default
  - budget: default

part: latency
checkpoint: null      # a teacher checkpoint; null times an untrained teacher of the configured size
corde_checkpoint: null  # part=latency: also time (and evaluate) this CoRDE policy (corde.pt), same process
device: auto
latency:
  nfes: [1, 8, 32, 64]
  corde_nfes: [1, 2, 4, 8]
  batch_sizes: [1, 64]
  repeats: 20
  warmup: 3
  quality: true       # also evaluate success / entropy at each NFE (needs a checkpoint)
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
