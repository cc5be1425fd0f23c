# @package _global_
# D3IL's Avoiding: a planar rod through three rows of cylinders (24 modes); 480 scripted demos.
task:
  name: avoiding
  demo:
    mode_probs: null  # null: uniform over the 24 modes; else 24 weights
env:                  # every key reaches the env (Avoiding.default_settings)
  max_steps: 150
  action_limit: 0.02
  start_noise: 0.0
