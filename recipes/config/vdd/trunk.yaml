# VDD (Zhou et al., 2024) on the teacher's frozen trunk: its K Gaussian components are CoRDE's LoRA
# experts (same K, rank, alpha, layers), each mean the expert's one-call plan from its own fixed noise
# at the level CoRDE's fresh plans start from; the gate is CoRDE's router network. Budget as
# distill/corde.yaml: 2000 expert updates (and 2000 gate updates) at batch 64, the same learning rates.
seed: null            # the distillation's seed (null: the run's seed; the teacher keeps that)
backbone: trunk
steps: 2000           # iterations, each expert_steps expert updates then one gate update
expert_steps: 1
batch_size: 64
lr: 3.0e-3            # LoRA + stds: distill/corde.yaml's lr_experts
lr_gate: 1.0e-3       # distill/corde.yaml's lr_router
cosine_lr: true
t_range: [1, 9]       # the teacher's score at steps 1..8 of 64 (small noise levels), [low, high)
n_samples: 2          # reparameterised samples per state and component
gate: sample          # inference: sample the component from the gate (argmax: the likeliest)
net:
  n_experts: 8        # K, rank, alpha, lora_mlp: distill/corde.yaml's
  rank: 3
  alpha: 8.0
  lora_mlp: false
  gate_hidden: 128    # distill/corde.yaml's router_hidden
  min_std: 1.0e-3
  init_std: 0.3
  start: 0.8          # distill/corde.yaml's fresh_start
