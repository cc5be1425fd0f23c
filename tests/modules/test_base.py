import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModule
from torch import nn

from corde_rl.modules.base import CoRDEModule


class Split(nn.Module):
    def forward(self, x):
        return x * 2, x.sum(-1)


def test_writes_what_a_plain_tensordict_module_writes_with_out_keys_and_selected_outputs():
    td = TensorDict({"x": torch.randn(5, 3)}, batch_size=[5])
    ours = CoRDEModule(Split(), in_keys=["x"], out_keys=["double", ("nested", "total")])
    theirs = TensorDictModule(Split(), in_keys=["x"], out_keys=["double", ("nested", "total")])
    a, b = ours(td.clone()), theirs(td.clone())
    assert set(a.keys(True, True)) == set(b.keys(True, True)) == {"x", "double", ("nested", "total")}
    assert all(torch.equal(a[k], b[k]) for k in b.keys(True, True))
    out = ours(td.clone(), tensordict_out=TensorDict(batch_size=[5]))  # another output tensordict: the parent's path
    assert set(out.keys(True, True)) == {"double", ("nested", "total")}


def test_a_non_tensor_output_goes_through_the_parent_path():
    class AsDict(nn.Module):
        def forward(self, x):
            return {"a": x + 1}

    td = CoRDEModule(AsDict(), in_keys=["x"], out_keys=["out"])(TensorDict({"x": torch.zeros(2)}, batch_size=[2]))
    assert torch.equal(td["out", "a"], torch.ones(2))
