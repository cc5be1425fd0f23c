"""Training a concept encoder on the demonstrations alone (no labels), then freezing it."""
import torch

from corde_rl.concepts.autocgp import AutoCGPEncoder, AutoCGPLoss
from corde_rl.concepts.himacon import HiMaConEncoder, HiMaConLoss
from corde_rl.utils import distributed


def run_concept_loop(name: str, loss, *, parts_of, steps: int, lr: float, logger, log_every: int, progress: bool,
                     checkpoint) -> None:
    """``parts_of(batch_step)`` -> the loss's named parts; their sum trained by Adam on the training loop.

    Replicated under data parallelism: the encoders' codebook EMA and usage / repulsion terms are
    statistics of the whole batch, so every rank trains the same encoder on the same full batches."""
    from corde_rl.training.loop import OptimSpec, TrainingLoop

    params = [p for p in loss.parameters() if p.requires_grad]
    loop = TrainingLoop(name, steps=steps, modules={"loss": loss}, optimizers={"main": OptimSpec(params, lr=lr)},
                        logger=logger, log_every=log_every, checkpoint=checkpoint, progress=progress)

    def update(step: int) -> dict:
        parts = parts_of(step)
        loop.step("main", sum(parts.values()))
        return {k: v.detach() for k, v in parts.items()}

    with distributed.replicated():
        loop.run(update)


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
                  goal_offset: int = 20, lr: float = 1e-3, d_model: int = 64, device="cpu", blind_tail: int = 0,
                  progress: bool = True, logger=None, log_every: int = 100, checkpoint=None) -> AutoCGPEncoder:
    obs_dim, action_dim = dataset["observation"].shape[-1], dataset["action"].shape[-1]
    encoder = AutoCGPEncoder(obs_dim=obs_dim, n_obs_steps=n_obs_steps, n_concepts=n_concepts,
                             d_model=d_model, blind_tail=blind_tail).to(device)
    encoder.set_normalizer(dataset["observation"].to(device))
    loss = AutoCGPLoss(encoder, action_dim=action_dim, horizon=horizon, obs_dim=obs_dim).to(device)
    action_low = dataset["action"].min(0).values.to(device)
    action_high = dataset["action"].max(0).values.to(device)
    goals = goal_states(dataset, goal_offset).to(device)

    def parts_of(step: int) -> dict:
        batch = buffer.sample().to(device)
        anchor = batch["index"][:, n_obs_steps - 1]
        action_norm = 2 * (batch["action"] - action_low) / (action_high - action_low).clamp_min(1e-6) - 1
        return loss(batch["observation"], action_norm, goals[anchor])

    run_concept_loop("concepts", loss, parts_of=parts_of, steps=steps, lr=lr, logger=logger, log_every=log_every,
                     progress=progress, checkpoint=checkpoint)
    return encoder.eval().requires_grad_(False)


def train_himacon(dataset, buffer, *, n_obs_steps: int, n_concepts: int, steps: int, horizons=(5, 10, 20),
                  modalities=((0, 2), (2, 4)), lr: float = 1e-3, d_model: int = 64, d_concept: int = 16,
                  coherence: float = 0.5, device="cpu", blind_tail: int = 0, progress: bool = True, seed: int = 0, logger=None,
                  log_every: int = 100, checkpoint=None) -> HiMaConEncoder:
    obs_dim = dataset["observation"].shape[-1]
    encoder = HiMaConEncoder(obs_dim=obs_dim, n_obs_steps=n_obs_steps, n_concepts=n_concepts, d_model=d_model,
                             d_concept=d_concept, blind_tail=blind_tail).to(device)
    encoder.set_normalizer(dataset["observation"].to(device))
    loss = HiMaConLoss(encoder, obs_dim=obs_dim, modalities=tuple(map(tuple, modalities)), horizons=tuple(horizons),
                       coherence=coherence).to(device)
    futures = [future_histories(dataset, n_obs_steps, h).to(device) for h in horizons]

    def parts_of(step: int) -> dict:
        batch = buffer.sample().to(device)
        anchor = batch["index"][:, n_obs_steps - 1]
        return loss(batch["observation"], [f[anchor] for f in futures])

    run_concept_loop("concepts", loss, parts_of=parts_of, steps=steps, lr=lr, logger=logger, log_every=log_every,
                     progress=progress, checkpoint=checkpoint)
    encoder.eval().requires_grad_(False)
    history = future_histories(dataset, n_obs_steps, 0).to(device)
    with torch.no_grad():
        vectors = torch.cat([encoder.vectors(chunk) for chunk in history.split(4096)])
    encoder.fit_centroids(vectors, generator=torch.Generator().manual_seed(seed))
    return encoder
