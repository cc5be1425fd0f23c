"""Constants of the Avoiding task, at D3IL's coordinates (metres, table frame)."""
import numpy as np

START_XY = np.array([0.525, -0.28])
# (x, y, radius) of the six static cylinders: layer 1, layer 2 (two), layer 3 (three).
OBSTACLES = np.array([
    [0.500, -0.10, 0.030],
    [0.425, 0.08, 0.025], [0.575, 0.08, 0.025],
    [0.350, 0.26, 0.025], [0.500, 0.26, 0.025], [0.650, 0.26, 0.025],
])
LAYER_Y = (-0.10, 0.08, 0.26)
# x positions splitting each layer into its gaps (the obstacle centres).
LAYER_SPLITS = ((0.500,), (0.425, 0.575), (0.350, 0.500, 0.650))
LAYER_N_GAPS = tuple(len(s) + 1 for s in LAYER_SPLITS)  # (2, 3, 4)
N_MODES = int(np.prod(LAYER_N_GAPS))  # 24
FINISH_Y = 0.35
ROD_RADIUS = 0.01
# Largest change of the desired xy per env step, per axis; larger actions are clipped.
ACTION_LIMIT = 0.02
MAX_STEPS = 150
# Physics: 1 ms steps, 35 substeps per env step (about 28.6 Hz), as in D3IL.
PHYSICS_DT = 0.001
N_SUBSTEPS = 35
