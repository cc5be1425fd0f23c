"""Plain nn.Modules, tensor in, tensor out: denoiser trunks, batched LoRA experts, the router net."""
from corde_rl.nets.attention import Attention, DecoderBlock, FeedForward
from corde_rl.nets.denoisers import DiffusionTransformer, MLPDenoiser, make_denoiser
from corde_rl.nets.lora_experts import LoRAExperts
from corde_rl.nets.router import RouterNet

__all__ = ["Attention", "DecoderBlock", "FeedForward", "DiffusionTransformer", "LoRAExperts", "MLPDenoiser",
           "RouterNet", "make_denoiser"]
