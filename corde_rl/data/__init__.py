"""Demonstration datasets (flat TensorDicts of steps, memmapped) and the replay buffer over them."""
from corde_rl.data.dataset import demos_to_tensordict, load_dataset, save_dataset, training_view, validate_dataset
from corde_rl.data.normalizer import Normalizer
from corde_rl.data.replay import EpisodeWindowSampler, SplitWindow, make_replay_buffer

__all__ = ["EpisodeWindowSampler", "Normalizer", "SplitWindow", "demos_to_tensordict", "load_dataset",
           "make_replay_buffer", "save_dataset", "training_view", "validate_dataset"]
