"""The teacher's own plans, banked for the distributional (energy) distillation.

Each bank row is a demonstration window turned into the input of one inference plan, with ``samples`` plans the
teacher's default sampler (its ``eval`` scheme: the SDE's noise included) draws from that input:
- a replan row (share 1 - ``fresh_fraction``): the plan a replan starts from, ``replan_shift`` actions after the
  one it replaces (``replanned_from`` the window's chunk, ``replan_lead`` steps ahead), and the teacher's warm replans
  from it (noised to its ``warm_start``);
- a fresh row: a zero start plan and the teacher's plans from noise (its fresh scheme).
Plans are in normalised units. Built once per seed and bank shape (the teacher's chains are the costly part: the
``teacher_plans`` artefact, ``Builder.teacher_plans``), shared by every distillation on it, drawn by ``BankBatches``.
"""
import torch
from tensordict import TensorDict
from tqdm.auto import tqdm

from corde_rl.diffusion.plans import replanned_from, shift_plan
from corde_rl.utils.distributed import randint_rows

BANK_FILE = "teacher_plans.pt"
SCHEME_KEYS = ("nfe", "sampler", "warm_start", "fresh_start")
BANK_KEYS = ("observation", "start_plan", "fresh_row", "teacher_plans")


def teacher_plan_bank(teacher, buffer, *, rows: int, samples: int, fresh_fraction: float, replan_shift: int,
                      replan_lead: int | None, scheme: dict, seed: int, chunk: int = 2048,
                      progress: bool = True) -> TensorDict:
    """-> TensorDict [rows]: observation (raw), start_plan [H, A], fresh_row, teacher_plans [samples, H, A]."""
    if rows < 1:
        raise ValueError(f"the bank needs rows >= 1, got {rows}")
    device = next(teacher.parameters()).device
    draws, have = [], 0
    while have < rows:
        batch = buffer.sample()
        draws.append(batch.select("observation", "action"))
        have += batch.shape[0]
    demos = torch.cat(draws)[:rows].to(device)
    fresh = (torch.rand(rows, generator=torch.Generator().manual_seed(seed)) < fresh_fraction).to(device)
    lead = replan_shift if replan_lead is None else replan_lead
    action = teacher.action_normalizer.normalize(demos["action"])
    start = torch.where(fresh.reshape(-1, 1, 1), torch.zeros_like(action),
                        replanned_from(action, replan_shift, lead).clamp(-1, 1))
    return with_teacher_plans(teacher, TensorDict({"observation": demos["observation"], "start_plan": start,
                                                   "fresh_row": fresh}, batch_size=[rows]),
                              samples=samples, scheme=scheme, seed=seed, chunk=chunk, progress=progress)


def replan_rows(teacher, replans: TensorDict, *, shift: int) -> TensorDict:
    """Rollout replans (``collect_replans``: observation, the replaced plan as ``action``, raw) -> plan inputs
    (observation, start_plan: that plan shifted by ``shift`` and padded, normalised, as the actor passes it)."""
    start = teacher.action_normalizer.normalize(shift_plan(replans["action"], shift)).clamp(-1, 1)
    return TensorDict({"observation": replans["observation"], "start_plan": start,
                       "fresh_row": torch.zeros(len(start), dtype=torch.bool, device=start.device)},
                      batch_size=[len(start)])


@torch.no_grad()
def with_teacher_plans(teacher, inputs: TensorDict, *, samples: int, scheme: dict, seed: int, chunk: int = 2048,
                       progress: bool = True) -> TensorDict:
    """Plan inputs (observation, start_plan, fresh_row) -> the same with ``teacher_plans`` [samples, H, A]: the
    teacher's plans at ``scheme`` (warm replans from start_plan, fresh plans from noise), normalised."""
    if samples < 1:
        raise ValueError(f"the teacher needs samples >= 1 plans per row, got {samples}")
    fresh, start, observation = inputs["fresh_row"], inputs["start_plan"], inputs["observation"]
    if scheme.get("warm_start") is None and not bool(fresh.all()):
        raise ValueError("replan rows need the teacher's warm_start (eval.warm_start); it is null")
    generator = torch.Generator(device=start.device).manual_seed(seed)
    plans = torch.empty(len(start), samples, *start.shape[1:], device=start.device)
    sampling = {k: scheme.get(k) for k in ("nfe", "sampler", "fresh_start")}
    was_training = teacher.training
    teacher.eval()
    try:
        for is_fresh in (False, True):
            index = torch.nonzero(fresh == is_fresh).reshape(-1)
            steps = range(0, index.numel() * samples, chunk)
            bar = tqdm(steps, desc=f"teacher plans ({'fresh' if is_fresh else 'replan'} rows)", disable=not progress)
            for begin in bar:
                flat = torch.arange(begin, min(begin + chunk, index.numel() * samples), device=start.device)
                row = index[flat // samples]
                warm = None if is_fresh else teacher.action_normalizer.unnormalize(start[row])
                plan = teacher.sample_chunk(observation[row], warm_chunk=warm, generator=generator,
                                            warm_start=None if is_fresh else scheme["warm_start"], **sampling)
                plans[row, flat % samples] = teacher.action_normalizer.normalize(plan)
    finally:
        teacher.train(was_training)
    return inputs.clone().set("teacher_plans", plans)


class BankBatches:
    """Rows of a bank drawn uniformly with replacement: ``sample()`` gives this rank's ``batch_size`` rows of the
    global batch (``corde_rl.utils.distributed``), so data-parallel ranks share one bank and split its batches."""

    def __init__(self, bank: TensorDict, batch_size: int):
        if batch_size < 1 or len(bank) < 1:
            raise ValueError(f"need a non-empty bank and batch_size >= 1, got {len(bank)} rows, batch {batch_size}")
        self.bank, self.batch_size = bank, int(batch_size)

    def sample(self) -> TensorDict:
        device = self.bank["start_plan"].device
        return self.bank[randint_rows(0, len(self.bank), n=self.batch_size, device=device)]
