seed: 0
device: auto
cache_dir: /work/main/cache
progress: false
resume: true
checkpoint_every: 500
reuse_stale: false
retrain: []
diagnostic_windows: 4096
eval_teacher: false
data:
  n_demos: 500
  seed: 0
  n_obs_steps: 2
  horizon: 16
  n_action_steps: 4
  batch_size: 256
  hdf5: null
  hdf5_obs_keys: null
model:
  kind: transformer
  d_model: 128
  n_layers: 4
  n_heads: 4
  mlp_mult: 4
diffusion:
  num_steps: 64
  schedule: cosine
  prediction_type: epsilon
  clip_sample: 1.0
optim:
  steps: 16000
  lr: 0.001
  weight_decay: 0.0001
  warmup: 300
  ema_decay: 0.999
  grad_clip: 1.0
  log_every: 100
concepts:
  kind: autocgp
  n_concepts: 8
  steps: 2000
  goal_offset: 20
  lr: 0.001
  d_model: 64
  task_blind: true
distill:
  seed: 0
  n_experts: 8
  rank: 3
  alpha: 8.0
  lora_mlp: false
  init_b_std: 0.0
  router_hidden: 128
  lambda_max: 4.0
  lambda_mode: confidence
  evidence_temperature: 0.1
  relative_evidence: true
  score_evidence: false
  steps: 2000
  batch_size: 64
  lr_experts: 0.003
  lr_router: 0.001
  cosine_lr: true
  data_weight: 0.0
  router_target: responsibility
  loss_weighting: truncated_snr
  target_steps: 16
  fresh_start: 0.8
  fresh_fraction: 0.5
  fresh_target: pure_noise
  replan_fraction: 0.0
  replan_start: 0.2
  replan_shift: 4
  replan_lead: null
  objective: score
  energy_samples: 4
  energy_targets: 8
  energy_bank: 8192
  energy_evidence: score
  onpolicy_fraction: 0.0
  onpolicy_start: 1000
  onpolicy_every: 250
  onpolicy_episodes: 96
  fuse_steps: 0
  mapping_init: assignment
  mapping_init_peak: 0.5
  mapping_init_noise: 0.0
  mapping_warmup: 500
  mapping_alpha: 0.1
  mapping_eta: 0.05
  beta: 1.0
  top_k: 1
  tasks: null
  eval:
    nfe: 1
    fresh_nfe: null
    sampler: ddim
    n_action_steps: 4
    refine_start: 0.2
    warm_start: null
    noise_persistence: null
    nfe_sweep: []
eval:
  n_episodes: 500
  seeds:
  - 0
  nfe: 64
  fresh_nfe: null
  sampler: ancestral
  plot: true
  warm_start: null
  n_action_steps: null
  refine_start: null
  noise_persistence: null
  fresh_start: null
  workers: 2
  backend: multiprocess
task:
  name: libero_object
  demo:
    speed:
    - 0.7
    - 1.0
    hover:
    - 0.06
    - 0.1
    offset: 0.006
    pause_prob: 0.01
    pause_max: 4
    yaw_jitter: 0.1
env:
  max_steps: 280
  sampled_starts: false
logger:
  backend: csv
  project: corde_rl
budget: {}
