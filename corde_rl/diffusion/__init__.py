from corde_rl.diffusion.plans import shift_plan
from corde_rl.diffusion.samplers import SAMPLERS, consistent_eps, ode_endpoint, sample, sampling_timesteps
from corde_rl.diffusion.schedule import PREDICTION_TYPES, NoiseSchedule

__all__ = ["SAMPLERS", "consistent_eps", "ode_endpoint", "sample", "sampling_timesteps", "PREDICTION_TYPES", "NoiseSchedule",
           "shift_plan"]
