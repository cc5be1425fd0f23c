"""Evaluation summaries in the artefact store: evaluated once per key and code, read back after."""
import json

import numpy as np
import pytest

from corde_rl.evaluation.stored import SUMMARY, stored_summary

ROOTS = ("corde_rl.policies.diffusion",)


def test_a_summary_is_evaluated_once_per_key_and_read_back(tmp_path):
    calls = []

    def evaluate():
        calls.append(1)
        return {"success_rate": np.float64(0.75), "seeds": [0, 1], "success_rate_per_task": {"a": np.float32(0.5)}}

    key = {"policy": {"teacher": "abc"}, "seeds": [0, 1], "n_episodes": 8}
    first, entry = stored_summary(evaluate, cache_dir=tmp_path, key=key, code_roots=ROOTS)
    again, reread = stored_summary(evaluate, cache_dir=tmp_path, key=key, code_roots=ROOTS)
    assert len(calls) == 1 and entry.built and not reread.built and reread.fingerprint == entry.fingerprint
    assert first == again == {"success_rate": 0.75, "seeds": [0, 1], "success_rate_per_task": {"a": 0.5}}
    # another policy artefact, seed list or episode count is another evaluation
    for other in ({**key, "policy": {"teacher": "abd"}}, {**key, "seeds": [0]}, {**key, "n_episodes": 16}):
        _, made = stored_summary(evaluate, cache_dir=tmp_path, key=other, code_roots=ROOTS)
        assert made.built and made.fingerprint != entry.fingerprint
    assert len(calls) == 4
    # another module in the code that ran it (the task's, the policy's) keys another entry
    _, other_code = stored_summary(evaluate, cache_dir=tmp_path, key=key, code_roots=("corde_rl.policies.corde",))
    assert other_code.built and other_code.fingerprint != entry.fingerprint
    _, rebuilt = stored_summary(evaluate, cache_dir=tmp_path, key=key, code_roots=ROOTS, rebuild=True)
    assert rebuilt.built and len(calls) == 6
    assert json.loads((rebuilt.path / SUMMARY).read_text())["success_rate"] == 0.75


def test_a_failed_evaluation_stores_nothing(tmp_path):
    def broken():
        raise RuntimeError("the simulator died")

    key = {"policy": {"teacher": "abc"}}
    with pytest.raises(RuntimeError, match="simulator died"):
        stored_summary(broken, cache_dir=tmp_path, key=key, code_roots=ROOTS)
    summary, entry = stored_summary(lambda: {"success_rate": 0.5}, cache_dir=tmp_path, key=key, code_roots=ROOTS)
    assert entry.built and summary == {"success_rate": 0.5}
