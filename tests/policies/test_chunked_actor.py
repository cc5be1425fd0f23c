import torch
from tensordict import TensorDict

from tensordict.nn import TensorDictModuleBase

from corde_rl.policies import ChunkedActor
from corde_rl.policies.chunked import shift_plan


class FnPlanner(TensorDictModuleBase):
    """observation [, warm_chunk] -> action_plan by ``fn(obs, warm or None)``."""

    in_keys, out_keys = ["observation"], ["action_plan"]

    def __init__(self, fn):
        super().__init__()
        self.fn = fn

    def forward(self, td):
        return td.set("action_plan", self.fn(td["observation"], td.get("warm_chunk", None)))


def start_td():
    return TensorDict({"observation": torch.tensor([1.0, 2.0])[:, None, None].expand(2, 1, 4).clone(),
                       "is_init": torch.tensor([[True], [True]]),
                       "action_chunk": torch.zeros(2, 6, 2), "chunk_step": torch.zeros(2, dtype=torch.long)}, [2])


def test_executes_chunks_in_order_and_replans_per_env():
    calls = []

    def predict(obs, warm):
        calls.append((obs[:, 0, 0].tolist(), warm is None))
        base = obs[:, 0, 0][:, None, None] * 100 + torch.arange(6.0)[None, :, None]
        return base.expand(-1, 6, 2)

    actor = ChunkedActor(FnPlanner(predict), n_action_steps=3, horizon=6, action_dim=2)
    td = start_td()
    actions = []
    for t in range(5):
        td = actor(td)
        actions.append(td["action"][:, 0].tolist())
        td["is_init"] = torch.tensor([[False], [t == 1]])  # env 1 is reset after step 2
    assert actions == [[100, 200], [101, 201], [102, 200], [100, 201], [101, 202]]
    assert calls == [([1.0, 2.0], True), ([2.0], True), ([1.0], True)]


def test_warm_start_passes_the_shifted_rest_of_the_plan():
    seen = []

    def predict(obs, warm):
        seen.append(None if warm is None else warm[:, :, 0].clone())
        return torch.arange(6.0)[None, :, None].expand(obs.shape[0], 6, 2) + 10 * len(seen)

    actor = ChunkedActor(FnPlanner(predict), n_action_steps=4, horizon=6, action_dim=2, warm_start=0.3)
    td = start_td()
    for _ in range(5):
        td = actor(td)
        td["is_init"] = torch.tensor([[False], [False]])
    assert seen[0] is None
    # after 4 executed steps the rest [14, 15] moves to the front, padded with its last action
    assert seen[1].tolist() == [[14.0, 15.0, 15.0, 15.0, 15.0, 15.0]] * 2


def test_shift_plan_keeps_length():
    plan = torch.arange(5.0)[None, :, None]
    assert shift_plan(plan, 2)[0, :, 0].tolist() == [2.0, 3.0, 4.0, 4.0, 4.0]
