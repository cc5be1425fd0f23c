"""LoRAExpertEnsemble: all K LoRA experts on the frozen trunk, one batched pass."""

from corde_rl.modules.base import CoRDEModule
from corde_rl.nets.lora_experts import LoRAExperts


class LoRAExpertEnsemble(CoRDEModule):
    """noisy_action, obs_norm, timestep -> expert_eps [B, K, H, A]."""

    def __init__(self, experts: LoRAExperts, in_keys=("noisy_action", "obs_norm", "timestep"),
                 out_keys=("expert_eps",)):
        super().__init__(experts, in_keys=list(in_keys), out_keys=list(out_keys))
