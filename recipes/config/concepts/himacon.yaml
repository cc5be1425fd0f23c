kind: himacon
n_concepts: 8         # C (spherical k-means clusters of the concept vectors)
steps: 2000
lr: 1.0e-3
d_model: 64
d_concept: 16         # unit concept vectors
horizons: [5, 10, 20] # sub-goal horizons (steps ahead)
modalities: [[0, 2], [2, 4]]  # state ranges for mask-and-predict: desired xy, end-effector xy
coherence: 0.5        # a horizon counts where cos(v_t, v_t+h) exceeds this
task_blind: false     # true: the encoder does not see the task id (the observation's one-hot tail)
