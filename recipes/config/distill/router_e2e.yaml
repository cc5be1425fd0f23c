# Ablation: the router learns end to end through its mixture's score loss, not by KL to q*.
defaults:
  - corde
  - _self_

router_target: score
