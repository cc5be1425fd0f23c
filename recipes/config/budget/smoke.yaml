# @package _global_
# Finishes any recipe in under a minute on 2 CPU cores: for tests and for trying a change.
data:
  n_demos: 48
  batch_size: 64
optim:
  steps: 40
  warmup: 5
  log_every: 10
eval:
  n_episodes: 8
  seeds: [0]
  nfe: 4
concepts:
  steps: 20
distill:
  steps: 10
  batch_size: 16
  energy_bank: 64
vdd:
  steps: 10
  batch_size: 16
diagnostic_windows: 256  # the routing diagnostics' windows (4096 cost MT10's smoke run 3 minutes)
