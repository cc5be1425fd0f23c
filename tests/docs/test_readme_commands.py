"""Every recipe command README.md and docs/*.md give resolves: hydra composes it, the config validates,
and each sampling setting it names is the one the run uses (CoRDE's and the teacher's, after merging)."""
import re
import shlex
from pathlib import Path

import pytest
import yaml
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

ROOT = Path(__file__).resolve().parents[2]
CONFIG = ROOT / "recipes" / "config"
COMMAND = re.compile(r"(?:torchrun [^`\n]*?|python )recipes/(\w+)\.py([^`\n]*)")
PLACEHOLDERS = ("...", "|", "<")
PLACEHOLDER_VALUE = re.compile(r"=[^ ]*\b[A-Z][A-Z0-9_]*\b")  # checkpoint=RUN/teacher.pt, eval.nfe=N


def commands() -> list[tuple[str, str, tuple[str, ...]]]:
    found = set()
    for doc in [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]:
        for match in COMMAND.finditer(doc.read_text()):
            args = match.group(2).split("&&")[0].split(">")[0].strip().rstrip(")").rstrip(",;:")
            if any(p in args for p in PLACEHOLDERS) or PLACEHOLDER_VALUE.search(args):
                continue
            overrides = tuple(a for a in shlex.split(args) if "=" in a and not a.startswith("-"))
            found.add((doc.name, match.group(1), overrides))
    return sorted(found)


def test_the_docs_give_commands():
    names = {recipe for _, recipe, _ in commands()}
    assert {"distill_corde", "benchmark", "evaluate"} <= names or {"distill_corde", "benchmark"} <= names


@pytest.mark.parametrize("doc,recipe,overrides", commands(), ids=lambda x: x if isinstance(x, str) else " ".join(x))
def test_a_documented_command_resolves_to_the_settings_it_names(doc, recipe, overrides):
    from corde_rl.builders import Builder, check_top_level_keys, yaml_keys
    from corde_rl.config import validate_config

    if any(o.startswith("task=mt") for o in overrides):
        pytest.importorskip("metaworld")
    with initialize_config_dir(config_dir=str(CONFIG), version_base="1.3"):
        cfg = compose(config_name=recipe, overrides=list(overrides))
    check_top_level_keys(cfg, yaml_keys(CONFIG / f"{recipe}.yaml"))
    validate_config(cfg)
    if recipe != "distill_corde":
        return
    b = Builder(cfg)
    corde, teacher = b.eval_sampling(b.corde_sampling()), b.eval_sampling()
    for override in overrides:
        key, value = override.split("=", 1)
        value = yaml.safe_load(value)
        if key.startswith("distill.eval.") and key.split(".")[-1] in corde:
            assert corde[key.split(".")[-1]] == value, f"{doc}: {override} runs CoRDE with {corde}"
        elif key.startswith("eval.") and key.split(".")[-1] in teacher:
            assert teacher[key.split(".")[-1]] == value, f"{doc}: {override} runs the teacher with {teacher}"
    OmegaConf.to_container(cfg, resolve=True)
