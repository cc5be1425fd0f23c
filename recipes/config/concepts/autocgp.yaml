kind: autocgp
n_concepts: 8         # C
steps: 2000
goal_offset: 20       # sub-goal: the state this many steps ahead
lr: 1.0e-3
d_model: 64
task_blind: false    # true: the encoder does not see the task id (the observation's one-hot tail)
