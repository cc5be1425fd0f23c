import torch
from tensordict import TensorDict

from corde_rl.policies import ChunkedActor


def test_executes_chunks_in_order_and_replans_per_env():
    calls = []

    def predict(obs):
        calls.append(obs[:, 0, 0].tolist())
        base = obs[:, 0, 0][:, None, None] * 100 + torch.arange(6.0)[None, :, None]
        return base.expand(-1, 6, 2)

    actor = ChunkedActor(predict, n_action_steps=3)
    td = TensorDict({"observation": torch.tensor([1.0, 2.0])[:, None, None].expand(2, 1, 4).clone(),
                     "is_init": torch.tensor([[True], [True]]),
                     "action_chunk": torch.zeros(2, 3, 2), "chunk_step": torch.zeros(2, dtype=torch.long)}, [2])
    actions = []
    for t in range(5):
        td = actor(td)
        actions.append(td["action"][:, 0].tolist())
        td["is_init"] = torch.tensor([[False], [t == 1]])  # env 1 is reset after step 2
    assert actions == [[100, 200], [101, 201], [102, 200], [100, 201], [101, 202]]
    assert calls == [[1.0, 2.0], [2.0], [1.0]]
