kind: mlp
hidden: 256
n_layers: 4
