# VDD (Zhou et al., 2024), a full-parameter Gaussian mixture of K experts distilled from the same
# teacher; the step budget and batch match distill/corde.yaml (VDD itself: 20k iterations, batch 1024).
seed: null            # the distillation's seed (null: the run's seed; the teacher keeps that)
steps: 2000           # iterations, each expert_steps expert updates then one gate update
expert_steps: 2
batch_size: 64
lr: 1.0e-3            # backbone + means + stds
lr_gate: 1.0e-3
cosine_lr: true
t_range: [1, 9]       # the teacher's score at steps 1..8 of 64 (small noise levels), [low, high)
n_samples: 2          # reparameterised samples per state and component
gate: sample          # inference: sample the component from the gate (argmax: the likeliest)
net:
  n_experts: 8        # K, as CoRDE
  d_model: 64         # backbone of the teacher's width and depth
  n_layers: 2
  n_heads: 4
  gate_hidden: 128
  min_std: 1.0e-3
  init_std: 0.3
  init_bias_std: 0.5  # random output biases of the means: the components differ from the start
