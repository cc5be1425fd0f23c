# Distill-MoE, evidence only: CoRDE with lambda = 0 (no concept guidance in the E-step),
# everything else identical; random LoRA B breaks the experts' symmetry (with B = 0 they stay equal).
defaults:
  - corde
  - _self_

lambda_max: 0.0
init_b_std: 0.02
