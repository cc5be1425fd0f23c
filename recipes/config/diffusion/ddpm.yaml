num_steps: 64         # training diffusion steps
schedule: cosine
prediction_type: epsilon
clip_sample: 1.0
