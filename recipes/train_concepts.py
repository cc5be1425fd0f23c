"""Train (or reuse from the cache) a concept encoder on the demonstrations, label-free, and report
its agreement with the demonstrator's phases (a diagnostic only; the labels are never trained on).

`python recipes/train_concepts.py concepts=himacon` (autocgp | himacon | oracle | none)
"""

import hydra
import torch
from omegaconf import DictConfig

from corde_rl.builders import Builder, start_run
from corde_rl.concepts.training import future_histories
from corde_rl.corde.posterior import concept_confidence, entropy
from corde_rl.metrics.concepts import normalized_mutual_information
from corde_rl.metrics.plots import plot_labels_on_paths
from corde_rl.utils.run_record import write_metrics


def concept_report(encoder, dataset, n_obs_steps: int, device) -> tuple[dict, torch.Tensor]:
    """NMI of argmax p(c|o) with the phases and the modes (where labelled), confidence, usage; and the labels [N]."""
    history = future_histories(dataset, n_obs_steps, 0)
    with torch.no_grad():
        probs = torch.cat([encoder(chunk.to(device)).cpu() for chunk in history.split(4096)])
    labels = probs.argmax(-1)
    usage = torch.bincount(labels, minlength=probs.shape[-1]).double() / len(labels)
    report = {"confidence_mean": float(concept_confidence(probs).mean()),
              "concepts_used": int((usage > 0.01).sum()), "usage_perplexity": float(torch.exp(entropy(usage))),
              "usage": usage.tolist()}
    for label in ("phase", "mode"):
        if ("meta", label) in dataset.keys(True):
            report[f"nmi_{label}"] = normalized_mutual_information(labels, dataset["meta", label])
    return report, labels


@hydra.main(config_path="config", config_name="train_concepts", version_base="1.3")
def main(cfg: DictConfig) -> dict:
    run_dir, device, logger = start_run(cfg, "train_concepts")
    b = Builder(cfg, device=device, logger=logger)
    dataset = b.demos()
    encoder = b.concept_encoder()
    if not b.strategy.is_main:  # data parallel: the other ranks trained; rank 0 evaluates and reports
        return {}
    metrics, labels = concept_report(encoder, dataset, int(cfg.data.n_obs_steps), device)
    metrics = {"kind": cfg.concepts.kind, "task": b.task.name, "n_concepts": int(cfg.concepts.n_concepts)} | metrics
    xy = b.task.trajectory(dataset["observation"].numpy())
    if xy is not None:
        plot_labels_on_paths(b.task, xy, labels=labels, n_labels=int(cfg.concepts.n_concepts),
                             path=run_dir / "concepts.png",
                             title=f"{cfg.concepts.kind}: NMI with phases {metrics.get('nmi_phase', float('nan')):.2f}")
    metrics = write_metrics(run_dir, metrics, b)
    print(f"{cfg.concepts.kind}: NMI(phase) {metrics.get('nmi_phase', float('nan')):.3f}  "
          f"NMI(mode) {metrics.get('nmi_mode', float('nan')):.3f}  confidence {metrics['confidence_mean']:.3f}  "
          f"concepts used {metrics['concepts_used']}/{metrics['n_concepts']}  "
          f"usage perplexity {metrics['usage_perplexity']:.2f}")
    print(f"run directory: {run_dir}")
    return metrics


if __name__ == "__main__":
    main()
