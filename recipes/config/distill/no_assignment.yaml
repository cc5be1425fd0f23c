# Ablation: the tuned preset without its assignment start. P_CE from a random start (softmax of
# N(0, 1) logits per concept, as distill=paper) updated by EM/EMA from step 0 (no hold).
defaults:
  - corde
  - _self_

mapping_init: uniform
mapping_init_noise: 1.0
mapping_warmup: 0
