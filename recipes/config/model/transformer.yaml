kind: transformer
d_model: 64
n_layers: 2
n_heads: 4
mlp_mult: 4
