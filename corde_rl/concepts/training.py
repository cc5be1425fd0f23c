"""Training a concept encoder on the demonstrations alone (no labels), then freezing it."""
import torch
from tqdm.auto import tqdm

from corde_rl.concepts.autocgp import AutoCGPEncoder, AutoCGPLoss
from corde_rl.concepts.himacon import HiMaConEncoder, HiMaConLoss
from corde_rl.utils.logging import log_metrics


def log_parts(logger, parts: dict, *, step: int, steps: int, log_every: int) -> None:
    if logger is not None and (step % log_every == 0 or step == steps - 1):
        log_metrics(logger, {f"concepts/{k}": float(v.detach()) for k, v in parts.items()}, step)


def shifted_index(dataset, offset: int) -> torch.Tensor:
    """Per step: the index ``offset`` steps away in the same episode, clamped to its first/last step."""
    episode = dataset["episode"]
    n = len(episode)
    idx = torch.arange(n)
    new = torch.ones(n, dtype=torch.bool)
    new[1:] = episode[1:] != episode[:-1]
    starts = torch.nonzero(new).flatten()
    ends = torch.cat([starts[1:], torch.tensor([n])]) - 1
    segment = torch.cumsum(new.long(), 0) - 1
    return torch.maximum(torch.minimum(idx + offset, ends[segment]), starts[segment])


def goal_states(dataset, offset: int) -> torch.Tensor:
    """The state ``offset`` steps ahead in the same episode (clamped at its last step), per step."""
    return dataset["observation"][shifted_index(dataset, offset)]


def future_histories(dataset, n_obs_steps: int, offset: int) -> torch.Tensor:
    """Per step: the observation history [n_obs, O] ending ``offset`` steps ahead (same episode)."""
    cols = [shifted_index(dataset, offset - (n_obs_steps - 1 - j)) for j in range(n_obs_steps)]
    return dataset["observation"][torch.stack(cols, -1)]


def train_autocgp(dataset, buffer, *, n_obs_steps: int, horizon: int, n_concepts: int, steps: int,
                  goal_offset: int = 20, lr: float = 1e-3, d_model: int = 64, device="cpu",
                  progress: bool = True, logger=None, log_every: int = 100) -> AutoCGPEncoder:
    obs_dim, action_dim = dataset["observation"].shape[-1], dataset["action"].shape[-1]
    encoder = AutoCGPEncoder(obs_dim=obs_dim, n_obs_steps=n_obs_steps, n_concepts=n_concepts,
                             d_model=d_model).to(device)
    encoder.set_normalizer(dataset["observation"].to(device))
    loss = AutoCGPLoss(encoder, action_dim=action_dim, horizon=horizon, obs_dim=obs_dim).to(device)
    action_low = dataset["action"].min(0).values.to(device)
    action_high = dataset["action"].max(0).values.to(device)
    goals = goal_states(dataset, goal_offset).to(device)
    params = [p for p in loss.parameters() if p.requires_grad]
    optimizer = torch.optim.Adam(params, lr)
    for step in tqdm(range(steps), desc="concepts", disable=not progress, mininterval=2.0):
        batch = buffer.sample().to(device)
        anchor = batch["index"][:, n_obs_steps - 1]
        action_norm = 2 * (batch["action"] - action_low) / (action_high - action_low).clamp_min(1e-6) - 1
        parts = loss(batch["observation"], action_norm, goals[anchor])
        optimizer.zero_grad(set_to_none=True)
        sum(parts.values()).backward()
        optimizer.step()
        log_parts(logger, parts, step=step, steps=steps, log_every=log_every)
    return encoder.eval().requires_grad_(False)


def train_himacon(dataset, buffer, *, n_obs_steps: int, n_concepts: int, steps: int, horizons=(5, 10, 20),
                  modalities=((0, 2), (2, 4)), lr: float = 1e-3, d_model: int = 64, d_concept: int = 16,
                  coherence: float = 0.5, device="cpu", progress: bool = True, seed: int = 0, logger=None,
                  log_every: int = 100) -> HiMaConEncoder:
    obs_dim = dataset["observation"].shape[-1]
    encoder = HiMaConEncoder(obs_dim=obs_dim, n_obs_steps=n_obs_steps, n_concepts=n_concepts, d_model=d_model,
                             d_concept=d_concept).to(device)
    encoder.set_normalizer(dataset["observation"].to(device))
    loss = HiMaConLoss(encoder, obs_dim=obs_dim, modalities=tuple(map(tuple, modalities)), horizons=tuple(horizons),
                       coherence=coherence).to(device)
    futures = [future_histories(dataset, n_obs_steps, h).to(device) for h in horizons]
    optimizer = torch.optim.Adam(loss.parameters(), lr)
    for step in tqdm(range(steps), desc="concepts", disable=not progress, mininterval=2.0):
        batch = buffer.sample().to(device)
        anchor = batch["index"][:, n_obs_steps - 1]
        parts = loss(batch["observation"], [f[anchor] for f in futures])
        optimizer.zero_grad(set_to_none=True)
        sum(parts.values()).backward()
        optimizer.step()
        log_parts(logger, parts, step=step, steps=steps, log_every=log_every)
    encoder.eval().requires_grad_(False)
    history = future_histories(dataset, n_obs_steps, 0).to(device)
    with torch.no_grad():
        vectors = torch.cat([encoder.vectors(chunk) for chunk in history.split(4096)])
    encoder.fit_centroids(vectors, generator=torch.Generator().manual_seed(seed))
    return encoder
