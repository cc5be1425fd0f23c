backend: wandb
project: corde_rl
mode: offline         # no account needed; `wandb sync` the run directory later
