seed: null            # the distillation's seed (null: the run's seed; the teacher and encoder keep that)
n_experts: 8          # K
rank: 3               # LoRA rank r (3: all 8 experts together are 24.4% of the trunk; 2: 16%)
alpha: 8.0            # LoRA scale alpha / r
lora_mlp: false       # LoRA on the MLP layers too
init_b_std: 0.0       # B = 0: every expert starts as the teacher
router_hidden: 128
lambda_max: 4.0
lambda_mode: confidence  # lambda(o) = lambda_max * gamma(o); fixed: lambda_max everywhere (ablation)
evidence_temperature: 0.1
relative_evidence: true   # errors divided by their mean over the K experts (per sample)
score_evidence: false     # errors in the paper's score units, ||u_T - u_z||^2 = D err / sigma_t^2 (needs relative false)
steps: 2000
batch_size: 64
lr_experts: 3.0e-3
lr_router: 1.0e-3
cosine_lr: true       # both learning rates decay to 0 along a cosine
data_weight: 0.0
router_target: responsibility  # router by KL to q*; score: end to end through its mixture's score loss (ablation)
loss_weighting: truncated_snr  # per-sample max(1, 1/SNR_t) on the epsilon error; uniform: plain mean
# low-NFE objective: experts match the epsilon that jumps to the end of the teacher's
# target_steps-step DDIM chain (target_steps: 1 = plain score matching on the teacher's epsilon)
target_steps: 16
fresh_start: 0.8      # fresh plans start from noise at 80% of the schedule (alpha-bar 0.10), not the last step
fresh_fraction: 0.5   # share of each batch drawn as such fresh starts; the rest is data noised to t <= fresh step
fresh_target: pure_noise  # a fresh row's target: the teacher's whole chain from the same noise at the last
                          # step (pure_noise), or its chain from the fresh start itself (fresh_start)
replan_fraction: 0.0   # share of each batch shaped as a warm replan: a plan's rest after replan_shift actions,
                       # padded with its last action, noised to replan_start (the teacher's chain from it as target)
replan_start: 0.2      # match distill.eval.warm_start
replan_shift: 4        # match the actions executed per plan (distill.eval.n_action_steps)
replan_lead: null      # how far a replan row's warm plan runs ahead of its observation, in steps: null = replan_shift
                       # (the row's chunk shifted), 0 = the inference shape, [low, high] = drawn per row
objective: score      # score: experts match the teacher's epsilon (its ODE endpoint, target_steps); energy: each expert's
                      # one-call plans (m of them per input) are scored against the teacher's own plans from that input
                      # (its eval scheme, SDE noise included) by the energy score, a proper scoring rule, so the
                      # student learns the teacher's plan distribution, not its mean (distill=one_step)
energy_samples: 4     # the student's plans per row (m >= 2)
energy_targets: 8     # the teacher's plans per row (n), banked once per distillation
energy_bank: 8192     # bank rows: demonstration windows as replan inputs (fresh_fraction of them fresh plans)
energy_evidence: score  # the E-step's measure of each expert: its energy score, or its energy distance (distance)
onpolicy_fraction: 0.0 # share of each batch from the student's own warm replans (DAgger-style; 0: none), rolled
onpolicy_start: 1000   # out at its distill.eval scheme from this step on, every onpolicy_every steps,
onpolicy_every: 250    # onpolicy_episodes episodes each time (rows aggregated)
onpolicy_episodes: 96
fuse_steps: 0          # > 0: after training, a fused router (one MLP) learns the exact routing rule for this many
                       # steps; the one-call planner routes by it, without the concept encoder (fused_routing.json)
mapping_init: assignment  # concept c leans on one expert (peak mass mapping_init_peak); uniform | identity
mapping_init_peak: 0.5
mapping_init_noise: 0.0   # logit noise for mapping_init=uniform
mapping_warmup: 500   # P_CE held at its initial value for these steps
mapping_alpha: 0.1    # Dirichlet smoothing of the P_CE counts
mapping_eta: 0.05     # EMA rate of P_CE
beta: 1.0             # inference: logits + beta * log p_struct
top_k: 1
tasks: null          # multi-task: distil on these tasks' demos only, e.g. [reach-v3, push-v3] (null: all)
eval:                 # CoRDE's own sampling; a null key takes eval/*'s value (the teacher keeps eval/*)
  nfe: 1
  fresh_nfe: null     # calls for an episode's first plan (null: eval's, else nfe); 2 ancestral: the SDE's noise between
  sampler: ddim
  n_action_steps: 1   # a one-call plan is cheap enough to replan at every step
  refine_start: null  # e.g. 0.2: each plan refined once from its own re-noised version (NFE + 1)
  warm_start: 0.2     # each replan: the rest of the previous plan noised to 20 % of the schedule, one jump
  noise_persistence: null  # AR(1) plan noise per env (see eval/default.yaml); null: eval's
  nfe_sweep: []      # more NFEs to evaluate on the seeds of eval/* (e.g. [2, 4, 8]; benchmark.py part=latency sweeps them)
