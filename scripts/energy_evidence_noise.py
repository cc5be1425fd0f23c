"""How much of the energy objective's per-row evidence is signal: a distilled one-step CoRDE's pipeline on fresh
bank rows, twice with independent student noise, for each measure (energy score, energy distance) and sample count:

    python scripts/energy_evidence_noise.py RUN/corde.pt --rows 512 --samples 4 16

Prints, per measure (the distance clipped at 0, as the E-step clips it) and m: the spread of an expert's relative measure across a row's K experts in nats at the
evidence temperature, the correlation of a row's across-expert pattern between the two draws, and how often the two
draws pick the same best expert (chance: 1/K). The bank is drawn by the teacher's default scheme (distill=one_step).
"""
import argparse
from pathlib import Path

import torch
from hydra import compose, initialize_config_dir

from corde_rl.builders import Builder
from corde_rl.corde import energy_distance
from corde_rl.modules.pipeline import make_corde_energy_pipeline
from corde_rl.training.teacher_plans import teacher_plan_bank
from corde_rl.utils.checkpoint import load_checkpoint

CONFIG = str(Path(__file__).resolve().parents[1] / "recipes" / "config")


def relative(x: torch.Tensor) -> torch.Tensor:
    return x / x.mean(-1, keepdim=True).clamp_min(torch.finfo(x.dtype).tiny)


def agreement(a: torch.Tensor, b: torch.Tensor) -> tuple[float, float]:
    """(mean per-row correlation of the centred patterns, share of rows with the same argmin)."""
    x, y = a - a.mean(-1, keepdim=True), b - b.mean(-1, keepdim=True)
    corr = (x * y).sum(-1) / (x.norm(dim=-1) * y.norm(dim=-1)).clamp_min(1e-12)
    return float(corr.mean()), float((a.argmin(-1) == b.argmin(-1)).float().mean())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("checkpoint")
    parser.add_argument("--rows", type=int, default=512)
    parser.add_argument("--samples", type=int, nargs="+", default=[4, 16])
    parser.add_argument("--temperature", type=float, default=0.1)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    with initialize_config_dir(config_dir=CONFIG, version_base="1.3"):
        cfg = compose(config_name="distill_corde", overrides=["distill=one_step", "reuse_stale=true", "progress=false"])
    b = Builder(cfg)
    policy = load_checkpoint(args.checkpoint, expect_kind="corde")[0].eval()
    d = b.distill_config()
    torch.manual_seed(args.seed)
    bank = teacher_plan_bank(policy.teacher, b.replay_buffer(256), rows=args.rows, samples=d.energy_targets,
                             fresh_fraction=d.fresh_fraction, replan_shift=d.replan_shift, replan_lead=d.replan_lead,
                             scheme=b.teacher_scheme(), seed=args.seed, progress=False)
    targets = bank["teacher_plans"].flatten(2).unsqueeze(1)
    print("| measure | m | across-expert spread (nats) | pattern correlation across draws | same best expert |")
    print("|---|---|---|---|---|")
    for m in args.samples:
        pipe = make_corde_energy_pipeline(policy, samples=m, warm_start=d.replan_start, fresh_start=d.fresh_start)
        with torch.no_grad():
            draws = [pipe(bank.clone()) for _ in range(2)]
        measures = {"score": [td["expert_energy"] for td in draws],
                    "distance": [energy_distance(td["expert_plans"].flatten(3), targets).clamp_min(0) for td in draws]}
        for name, (first, second) in measures.items():
            spread = float(relative(first).std(-1).mean()) / args.temperature
            corr, same = agreement(relative(first), relative(second))
            print(f"| {name} | {m} | {spread:.2f} | {corr:.3f} | {same:.3f} |")


if __name__ == "__main__":
    main()
