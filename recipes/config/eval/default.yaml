n_episodes: 480       # rollouts per seed, as in D3IL
seeds: [0, 1, 2]
nfe: 64               # the teacher's default: every training step, ancestral
fresh_nfe: null       # calls for a plan without a warm chunk (the episode's first; null: nfe)
sampler: ancestral    # ancestral (SDE) or ddim (ODE)
plot: true
warm_start: 0.3       # replans start from the rest of the previous plan noised to 30% of the schedule
                      # (SDEdit-style; keeps consecutive chunks in one mode); null: every plan from noise
n_action_steps: null  # actions executed per plan; null: the policy's own (data.n_action_steps)
refine_start: null    # one more call per plan: the new plan re-noised to this fraction, then denoised (2-step)
noise_persistence: null  # rho in [0, 1]: each env's plan noise is AR(1) over its plans (1: one noise per
                         # episode); every plan is still from noise, correlated plans keep one mode; null: independent
fresh_start: null     # a plan without a warm chunk starts from noise at this fraction of the schedule
                      # (null: the last step); few-step students need a well-conditioned first step
workers: 1            # worker processes (TorchRL MultiSyncCollector), each an equal block of the episodes with
                      # its own env and actor, seeded as the one-process blocks: the same episodes, in parallel
backend: multiprocess # workers as processes of this machine (MultiSyncCollector), or ray (RayCollector: a local
                      # Ray instance, or the running Ray cluster across machines; pip install ray)
