steps: 12000
lr: 1.0e-3
weight_decay: 1.0e-4
warmup: 300
ema_decay: 0.999
grad_clip: 1.0
log_every: 100
