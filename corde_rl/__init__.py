"""corde_rl: CoRDE (concept-prior routed diffusion experts) on TorchRL."""
__version__ = "0.1.0"
