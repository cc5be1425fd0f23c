# Ablation: lambda = lambda_max for every observation, not scaled by the concept confidence.
defaults:
  - corde
  - _self_

lambda_mode: fixed
