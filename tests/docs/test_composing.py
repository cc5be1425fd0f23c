"""docs/composing.md runs as written: every ```python block, in order, in one namespace.

The guide carries its own ``assert`` statements (responsibilities on the simplex, the keys each
module writes, the swapped router chosen everywhere, ...); this test adds a few checks of the
namespace the guide leaves behind.
"""
import re
import traceback
from pathlib import Path

import pytest
import torch

GUIDE = Path(__file__).resolve().parents[2] / "docs" / "composing.md"
BLOCK = re.compile(r"^```python[ \t]*\n(.*?)^```[ \t]*$", re.S | re.M)


def python_blocks(text: str) -> list[str]:
    return [m.group(1) for m in BLOCK.finditer(text)]


def run_guide() -> dict:
    import matplotlib

    matplotlib.use("Agg")
    namespace = {"__name__": "composing_guide"}
    for number, source in enumerate(python_blocks(GUIDE.read_text()), start=1):
        code = compile(source, f"{GUIDE.name}[block {number}]", "exec")
        error = None
        try:
            exec(code, namespace)  # noqa: S102 - the guide is this repository's own documentation
        except Exception:  # noqa: BLE001 - reported with the block that failed
            error = traceback.format_exc()
        if error is not None:
            numbered = "\n".join(f"{i:4d}  {line}" for i, line in enumerate(source.splitlines(), start=1))
            pytest.fail(f"{GUIDE.name}, python block {number} failed:\n{numbered}\n\n{error}", pytrace=False)
    return namespace


@pytest.fixture(scope="module")
def guide():
    torch.manual_seed(0)
    return run_guide()


def test_the_guide_has_its_steps_as_python_blocks():
    blocks = python_blocks(GUIDE.read_text())
    assert len(blocks) >= 7, f"expected a python block per step, found {len(blocks)}"


def test_the_guide_runs_and_establishes_what_it_claims(guide):
    from tensordict.nn import TensorDictSequential

    from corde_rl.evaluation import RolloutResult
    from corde_rl.policies import CoRDEPolicy

    assert isinstance(guide["policy"], CoRDEPolicy)
    assert isinstance(guide["pipeline"], TensorDictSequential)
    # the distillation step writes every key of the guide's table, responsibilities on the simplex
    td = guide["td"]
    q = td["responsibility"]
    assert torch.all(q >= 0) and torch.allclose(q.sum(-1), torch.ones(q.shape[0]), atol=1e-5)
    assert td["expert_eps"].shape[1] == guide["policy"].experts.n_experts
    # P_CE stays row-stochastic after the hook's updates
    mapping = guide["policy"].prior.mapping
    assert torch.allclose(mapping.sum(-1), torch.ones(mapping.shape[0]), atol=1e-5)
    # both evaluations (own Collector, evaluate) are scored per env, for the task and the custom env
    for name in ("result", "custom_result"):
        result = guide[name]
        assert isinstance(result, RolloutResult) and len(result.success) == guide["N_ENVS"]
    # while swapped in, the pinned router chose every expert of the rollout; restored afterwards
    assert torch.all(guide["experts_used"] == guide["PINNED"]) and guide["pinned"].calls > 0
    assert guide["policy"].router is guide["distilled_router"]
