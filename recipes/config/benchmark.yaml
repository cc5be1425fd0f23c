# Benchmarks. part=latency: time one action chunk per NFE and batch size, in one process.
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
device: auto
latency:
  nfes: [1, 8, 32, 64]
  batch_sizes: [1, 64]
  repeats: 20
  warmup: 3
  quality: true       # also evaluate success / entropy at each NFE (needs a checkpoint)

hydra:
  run:
    dir: outputs/${hydra:job.config_name}/${now:%Y-%m-%d_%H-%M-%S}
  job:
    chdir: false
