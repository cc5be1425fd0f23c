# Ablation (inference only): no structural prior at inference, h = h_psi(o); trains the same model as corde.
defaults:
  - corde
  - _self_

beta: 0.0
