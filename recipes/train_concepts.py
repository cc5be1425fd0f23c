"""Train (or reuse from the cache) a concept encoder on the demonstrations, label-free, and report
its agreement with the demonstrator's phases (a diagnostic only; the labels are never trained on).

`python recipes/train_concepts.py concepts=himacon` (autocgp | himacon | oracle | none)
"""
import json
from pathlib import Path

import hydra
import torch
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig

from corde_rl.builders import get_concept_encoder, get_demos, make_replay_buffer, resolve_device
from corde_rl.concepts.training import future_histories
from corde_rl.corde.posterior import concept_confidence, entropy
from corde_rl.metrics.concepts import normalized_mutual_information
from corde_rl.metrics.plots import plot_labels_on_paths
from corde_rl.utils import seed_everything


def concept_report(encoder, dataset, n_obs_steps: int, device) -> tuple[dict, torch.Tensor]:
    """NMI of argmax p(c|o) with the phases and the modes, confidence, usage; and the labels [N]."""
    history = future_histories(dataset, n_obs_steps, 0)
    with torch.no_grad():
        probs = torch.cat([encoder(chunk.to(device)).cpu() for chunk in history.split(4096)])
    labels = probs.argmax(-1)
    usage = torch.bincount(labels, minlength=probs.shape[-1]).double() / len(labels)
    return {"nmi_phase": normalized_mutual_information(labels, dataset["meta", "phase"]),
            "nmi_mode": normalized_mutual_information(labels, dataset["meta", "mode"]),
            "confidence_mean": float(concept_confidence(probs).mean()),
            "concepts_used": int((usage > 0.01).sum()), "usage_perplexity": float(torch.exp(entropy(usage))),
            "usage": usage.tolist()}, labels


@hydra.main(config_path="config", config_name="train_concepts", version_base="1.3")
def main(cfg: DictConfig) -> dict:
    run_dir = Path(HydraConfig.get().runtime.output_dir)
    seed_everything(cfg.seed)
    device = resolve_device(cfg.device)
    dataset, _ = get_demos(cfg.data, cfg.cache_dir, cfg.progress)
    buffer = make_replay_buffer(dataset, cfg.data.n_obs_steps, cfg.data.horizon, int(cfg.data.batch_size))
    encoder = get_concept_encoder(cfg, dataset, buffer, cfg.cache_dir, device, cfg.progress)
    metrics, labels = concept_report(encoder, dataset, int(cfg.data.n_obs_steps), device)
    metrics = {"kind": cfg.concepts.kind, "n_concepts": int(cfg.concepts.n_concepts)} | metrics
    plot_labels_on_paths(dataset["observation"][:, 2:4], labels, run_dir / "concepts.png",
                         f"{cfg.concepts.kind}: NMI with phases {metrics['nmi_phase']:.2f}")
    (run_dir / "metrics.json").write_text(json.dumps(metrics, indent=2))
    print(f"{cfg.concepts.kind}: NMI(phase) {metrics['nmi_phase']:.3f}  NMI(mode) {metrics['nmi_mode']:.3f}  "
          f"confidence {metrics['confidence_mean']:.3f}  concepts used {metrics['concepts_used']}"
          f"/{metrics['n_concepts']}  usage perplexity {metrics['usage_perplexity']:.2f}")
    print(f"run directory: {run_dir}")
    return metrics


if __name__ == "__main__":
    main()
