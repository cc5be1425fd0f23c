"""Training a concept encoder on the demonstrations alone (no labels), then freezing it."""
import torch
from tqdm.auto import tqdm

from corde_rl.concepts.autocgp import AutoCGPEncoder, AutoCGPLoss


def goal_states(dataset, offset: int) -> torch.Tensor:
    """The state ``offset`` steps ahead in the same episode (clamped at its last step), per step."""
    episode = dataset["episode"]
    n = len(episode)
    idx = torch.arange(n)
    new = torch.ones(n, dtype=torch.bool)
    new[1:] = episode[1:] != episode[:-1]
    starts = torch.nonzero(new).flatten()
    ends = torch.cat([starts[1:], torch.tensor([n])]) - 1
    last = ends[torch.cumsum(new.long(), 0) - 1]
    return dataset["observation"][torch.minimum(idx + offset, last)]


def train_autocgp(dataset, buffer, n_obs_steps: int, horizon: int, n_concepts: int, steps: int,
                  goal_offset: int = 20, lr: float = 1e-3, d_model: int = 64, device="cpu",
                  progress: bool = True) -> AutoCGPEncoder:
    obs_dim, action_dim = dataset["observation"].shape[-1], dataset["action"].shape[-1]
    encoder = AutoCGPEncoder(obs_dim, n_obs_steps, n_concepts, d_model=d_model).to(device)
    encoder.set_normalizer(dataset["observation"].to(device))
    loss = AutoCGPLoss(encoder, action_dim, horizon, obs_dim).to(device)
    action_low = dataset["action"].min(0).values.to(device)
    action_high = dataset["action"].max(0).values.to(device)
    goals = goal_states(dataset, goal_offset).to(device)
    params = [p for p in loss.parameters() if p.requires_grad]
    optimizer = torch.optim.Adam(params, lr)
    for _ in tqdm(range(steps), desc="concepts", disable=not progress, mininterval=2.0):
        batch = buffer.sample().to(device)
        anchor = batch["index"][:, n_obs_steps - 1]
        action_norm = 2 * (batch["action"] - action_low) / (action_high - action_low).clamp_min(1e-6) - 1
        parts = loss(batch["observation"], action_norm, goals[anchor])
        optimizer.zero_grad(set_to_none=True)
        sum(parts.values()).backward()
        optimizer.step()
    return encoder.eval().requires_grad_(False)
