from corde_rl.nets.attention import Attention, DecoderBlock, FeedForward
from corde_rl.nets.denoisers import DiffusionTransformer, MLPDenoiser, make_denoiser

__all__ = ["Attention", "DecoderBlock", "FeedForward", "DiffusionTransformer", "MLPDenoiser", "make_denoiser"]
