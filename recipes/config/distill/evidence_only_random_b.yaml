# Evidence only with a random LoRA B init (std 0.02), so that the evidence can tell the experts apart
# from the start (VDD's random output biases play that role); the variant of earlier benchmarks.
defaults:
  - corde
  - _self_

lambda_max: 0.0
init_b_std: 0.02
