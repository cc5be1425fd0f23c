"""The TensorDictModule every corde_rl step derives from: outputs written as they are.

tensordict 0.14's ``TensorDictModule`` passes each output through ``TensorDict.from_any``, which
looks pandas up on the import path at every call (a large share of a batch-1 routing pass in a
profile). Plain tensors need none of that, so they are set directly; anything else
goes through the parent's path.
"""
import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModule


class CoRDEModule(TensorDictModule):
    def _write_to_tensordict(self, tensordict: TensorDictBase, tensors, tensordict_out=None, out_keys=None):
        keys = self.out_keys_source if out_keys is None else out_keys
        if (tensordict_out is not None or self.inplace is not True or len(tensors) != len(keys)
                or not all(isinstance(t, torch.Tensor) for t in tensors)):
            return super()._write_to_tensordict(tensordict, tensors, tensordict_out, out_keys)
        for key, tensor in zip(keys, tensors):
            if key != "_":
                tensordict.set(key, tensor)
        return tensordict
