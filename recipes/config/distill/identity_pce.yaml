# Ablation: P_CE fixed to the identity (concept c -> expert c; needs C = K), never updated.
defaults:
  - corde
  - _self_

mapping_init: identity
mapping_eta: 0.0
