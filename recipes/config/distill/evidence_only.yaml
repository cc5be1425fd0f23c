# Distill-MoE, evidence only: CoRDE with lambda = 0 and nothing else changed (the paper's comparison).
# With B = 0 every expert starts as the teacher; their different random A still let them diverge
# when the target differs from the trunk (the trajectory-distilled target does).
defaults:
  - corde
  - _self_

lambda_max: 0.0
