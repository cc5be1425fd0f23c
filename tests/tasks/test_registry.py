"""Tasks by name: each module declares its names, and is imported only when one of them is asked for."""
import subprocess
import sys

import pytest

from corde_rl.tasks import get_task, task_module, task_names
from corde_rl.tasks.registry import _TASKS, declared_tasks


def test_every_declared_name_is_the_task_its_module_registers():
    for name, module in declared_tasks().items():
        if module == "corde_rl.tasks.metaworld":
            pytest.importorskip("metaworld")
        task = get_task(name) if name != "mt1" else get_task(name, env_names=["push-v3"])
        assert task.name == name and type(task).__module__.startswith(module) and _TASKS[name] is type(task)
    assert {"avoiding", "reach", "mt10", "mt1"} <= set(task_names())


def test_asking_for_one_task_imports_no_other_tasks_module():
    code = ("import sys; from corde_rl.tasks import get_task; get_task('reach'); "
            "print(sorted(m for m in sys.modules if m.startswith('corde_rl.tasks.')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert "corde_rl.tasks.reach" in out and "avoiding" not in out and "metaworld" not in out


def test_an_unknown_task_names_the_known_ones():
    with pytest.raises(ValueError, match=r"task.name='avoid' is not a registered task; known: \[.*'avoiding'"):
        get_task("avoid")
    assert task_module("avoid") is None and task_module("reach") == "corde_rl.tasks.reach"
