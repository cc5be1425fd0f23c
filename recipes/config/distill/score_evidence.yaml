# Ablation: the tuned preset with the paper's evidence: errors in score units, ||u_T - u_z||^2 =
# D err / sigma_t^2 with temperature 1, instead of errors relative to their mean over the experts.
defaults:
  - corde
  - _self_

relative_evidence: false
score_evidence: true
evidence_temperature: 1.0
