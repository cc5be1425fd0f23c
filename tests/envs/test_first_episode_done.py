import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModuleBase
from torchrl.envs import TransformedEnv

from corde_rl.envs.transforms import FirstEpisodeDone
from corde_rl.policies import ChunkedActor
from corde_rl.tasks.registry import get_task


def test_the_flag_survives_partial_resets_and_a_full_reset_clears_it():
    env = TransformedEnv(get_task("reach", max_steps=3).make_env(2, seed=0), FirstEpisodeDone())
    td = env.reset()
    assert not td["first_episode_done"].any()
    flags = []
    for _ in range(5):  # standing still: both truncate at step 3, are reset, and run on
        out, td = env.step_and_maybe_reset(td.set("action", torch.zeros(2, 2)))
        flags.append(out["next", "first_episode_done"].all().item())
    assert flags == [False, False, True, True, True] and td["first_episode_done"].all()
    assert not env.reset()["first_episode_done"].any()


class CountingPlanner(TensorDictModuleBase):
    in_keys, out_keys = ["observation"], ["action_plan"]

    def __init__(self):
        super().__init__()
        self.rows = []

    def forward(self, td):
        self.rows.append(td.batch_size[0])
        return td.set("action_plan", torch.ones(td.batch_size[0], 3, 1))


def test_the_actor_plans_only_for_envs_still_in_their_first_episode():
    planner = CountingPlanner()
    actor = ChunkedActor(planner, n_action_steps=2, horizon=3, action_dim=1)
    td = TensorDict({"observation": torch.zeros(3, 1, 1), "is_init": torch.ones(3, 1, dtype=torch.bool),
                     "action_chunk": torch.zeros(3, 3, 1), "chunk_step": torch.zeros(3, dtype=torch.long),
                     "first_episode_done": torch.tensor([[False], [True], [False]])}, [3])
    for _ in range(6):
        td = actor(td)
        td["is_init"] = torch.zeros(3, 1, dtype=torch.bool)
    assert planner.rows == [2, 2, 2]  # rows 0 and 2 at steps 0, 2, 4; row 1 never
    assert (td["chunk_step"] <= 3).all()
