n_experts: 8          # K
rank: 2               # LoRA rank r (2: all 8 experts together are 16% of the trunk)
alpha: 8.0            # LoRA scale alpha / r
lora_mlp: false       # LoRA on the MLP layers too
init_b_std: 0.0       # B = 0: every expert starts as the teacher
router_hidden: 128
lambda_max: 4.0
evidence_temperature: 0.1
steps: 2000
batch_size: 64
lr_experts: 1.0e-3
lr_router: 1.0e-3
data_weight: 0.0
mapping_alpha: 0.1    # Dirichlet smoothing of the P_CE counts
mapping_eta: 0.05     # EMA rate of P_CE
mapping_init_noise: 0.5
beta: 1.0             # inference: logits + beta * log p_struct
top_k: 1
