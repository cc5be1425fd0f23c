"""corde_rl.config: every shipped recipe config validates, bad values fail early naming key and value,
the dataclass defaults are the yaml defaults, and dataclass -> dict -> dataclass is the identity."""
import dataclasses
import json
import re
from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

from corde_rl.config import (GROUPS, ConceptsConfig, ConfigError, DistillConfig, DistillEvalConfig, EvalConfig,
                             LoggerConfig, ModelConfig, from_mapping, validate_config)
from corde_rl.config import schema

CONFIG = Path(__file__).resolve().parents[2] / "recipes" / "config"
RECIPES = sorted(p.stem for p in CONFIG.glob("*.yaml"))


def choices(group: str) -> list[str]:
    return sorted(p.stem for p in (CONFIG / group).glob("*.yaml"))


@pytest.fixture(scope="module")
def make():
    """compose(recipe, *overrides) on the shipped config directory."""
    with initialize_config_dir(config_dir=str(CONFIG), version_base="1.3"):
        yield lambda name, *overrides: compose(name, list(overrides), return_hydra_config=False)


def test_the_issue_recipes_are_shipped():
    assert {"train_teacher", "distill_corde", "distill_vdd", "evaluate", "make_demos", "train_concepts",
            "benchmark"} <= set(RECIPES)


def variants(cfg) -> list[list[str]]:
    """Override lists over the config's group choices (distill x concepts crossed), each also with budget=smoke."""
    out = [[]]
    for group in ("task", "model", "logger"):
        if group in cfg:
            # a recipe on MT10 by default: its task yaml pins the transformer, so other models go with Avoiding
            pinned = group == "model" and cfg.get("task", {}).get("name") in ("mt10", "mt1")
            out += [[f"{group}={c}"] + (["task=avoiding"] if pinned else []) for c in choices(group)]
    if "distill" in cfg and "concepts" in cfg:
        out += [[f"distill={d}", f"concepts={c}"] for d in choices("distill") for c in choices("concepts")]
    elif "concepts" in cfg:
        out += [[f"concepts={c}"] for c in choices("concepts")]
    return out + [o + ["budget=smoke"] for o in out[:: 2 if len(out) > 8 else 1]]


def identity_mismatch(cfg) -> bool:
    """distill=identity_pce needs C = K: a concepts choice with another C must fail (checked below)."""
    return ("distill" in cfg and "concepts" in cfg and cfg.distill.get("mapping_init") == "identity"
            and cfg.concepts.get("n_concepts", 8) != cfg.distill.n_experts)


def flat(tree: dict, prefix: str = "") -> dict:
    """{"a": {"b": 1}} -> {"a.b": 1}"""
    out = {}
    for k, v in tree.items():
        out |= flat(v, f"{prefix}{k}.") if isinstance(v, dict) else {f"{prefix}{k}": v}
    return out


@pytest.mark.parametrize("recipe", RECIPES)
def test_every_shipped_config_validates(make, recipe):
    for overrides in variants(make(recipe)):
        cfg = make(recipe, *overrides)
        if identity_mismatch(cfg):
            with pytest.raises(ConfigError, match=r"^distill\.mapping_init=identity: needs concepts\.n_concepts="):
                validate_config(cfg)
            continue
        out = validate_config(cfg)
        assert isinstance(out["run"], schema.RunConfig), overrides
        for name in GROUPS:
            assert (name in out) == (name in cfg), (overrides, name)
        for name, built in out.items():  # round trip, and the given keys keep their values
            if name in GROUPS:
                given = flat(OmegaConf.to_container(cfg[name], resolve=True))
                plain = built.to_dict()
                assert json.loads(json.dumps(plain)) == plain
                assert {k: flat(plain)[k] for k in given} == given, (overrides, name)
                assert type(built).from_mapping(plain, name) == built, (overrides, name)


# (group, recipe whose composed default config holds it, fields its default yaml leaves out: logger.mode is
# wandb's, those of concepts himacon's, see test_learnt_concept_defaults_are_the_yaml_defaults)
HIMACON_ONLY = ("d_concept", "horizons", "modalities", "coherence")
DEFAULTS = [("data", "distill_corde", ()), ("model", "distill_corde", ()), ("diffusion", "distill_corde", ()),
            ("optim", "distill_corde", ()), ("concepts", "distill_corde", HIMACON_ONLY),
            ("distill", "distill_corde", ()), ("eval", "train_teacher", ()), ("logger", "distill_corde", ("mode",)),
            ("vdd", "distill_vdd", ("backbone", "net.rank", "net.alpha", "net.lora_mlp", "net.start"))]



@pytest.mark.parametrize("group,recipe,optional", DEFAULTS)
def test_dataclass_defaults_are_the_yaml_defaults(make, group, recipe, optional):
    yaml = OmegaConf.to_container(make(recipe)[group], resolve=True)
    plain, given = flat(GROUPS[group]().to_dict()), flat(yaml)
    assert {k: plain[k] for k in given} == given
    assert set(plain) - set(given) <= set(optional)
    assert GROUPS[group]() == from_mapping(GROUPS[group], yaml, group)


def test_top_level_defaults_are_the_yaml_defaults(make):
    defaults = dataclasses.asdict(schema.RunConfig())
    for recipe in ("train_teacher", "distill_corde", "distill_vdd"):
        cfg = make(recipe)
        given = {name: cfg[name] for name in defaults if name in cfg}
        assert given == {name: defaults[name] for name in given}, recipe
    assert set(defaults) - set(make("train_teacher")) == {"diagnostic_windows"}  # the distilling recipes' own
    assert "diagnostic_windows" in make("distill_corde") and "diagnostic_windows" in make("distill_vdd")


@pytest.mark.parametrize("kind", choices("model"))
def test_model_kind_defaults_are_the_yaml_defaults(make, kind):
    assert ModelConfig(kind=kind).to_dict() == OmegaConf.to_container(make("train_teacher", f"model={kind}").model)


@pytest.mark.parametrize("kind", sorted(schema.LEARNT_CONCEPTS))
def test_learnt_concept_defaults_are_the_yaml_defaults(make, kind):
    yaml = OmegaConf.to_container(make("train_concepts", f"concepts={kind}").concepts)
    plain = ConceptsConfig(kind=kind).to_dict()
    assert {k: plain[k] for k in yaml} == yaml


@pytest.mark.parametrize("kind", schema.CONCEPT_KINDS)
def test_a_concept_kind_keys_its_encoder_by_its_own_yaml_settings(make, kind):
    """What keys an encoder is what its kind's yaml sets: another kind's setting changes nothing."""
    yaml = OmegaConf.to_container(make("train_concepts", f"concepts={kind}").concepts)
    cfg = ConceptsConfig.from_mapping(yaml)
    assert cfg.own_settings() == yaml
    other = "goal_offset" if kind != "autocgp" else "coherence"
    changed = ConceptsConfig.from_mapping(yaml | {other: 0.25 if other == "coherence" else 7})
    assert changed.own_settings() == cfg.own_settings()


def test_choices_match_the_modules():
    from corde_rl.diffusion import NoiseSchedule
    from corde_rl.modules.pipeline import FRESH_TARGETS
    from corde_rl.modules.routing import PosteriorNet
    from corde_rl.objectives.corde import CoRDELoss
    from corde_rl.policies.vdd import VDDPolicy
    from corde_rl.utils.logging import BACKENDS

    from corde_rl.utils.cache import ARTEFACT_VERSIONS

    assert set(schema.CONCEPT_KINDS) == set(schema.CONCEPT_SETTINGS) and set(schema.BACKENDS) == set(BACKENDS)
    assert set(schema.ARTEFACT_KINDS) == set(ARTEFACT_VERSIONS)
    from corde_rl.evaluation.parallel import BACKENDS as EVAL_BACKENDS

    assert set(schema.EVAL_BACKENDS) == set(EVAL_BACKENDS)
    assert set(schema.LAMBDA_MODES) == set(PosteriorNet.LAMBDA_MODES)
    assert set(schema.LOSS_WEIGHTINGS) == set(CoRDELoss.WEIGHTINGS)
    assert set(schema.ROUTER_TARGETS) == set(CoRDELoss.ROUTER_TARGETS)
    assert set(schema.FRESH_TARGETS) == set(FRESH_TARGETS)
    from corde_rl.modules.energy_steps import EVIDENCE_MEASURES
    assert set(schema.ENERGY_EVIDENCE) == set(EVIDENCE_MEASURES)
    assert set(schema.VDD_GATES) == set(VDDPolicy.GATES)
    assert set(schema.VDD_BACKBONES) == set(VDDPolicy.BACKBONES)
    for kind in schema.SCHEDULES:
        NoiseSchedule(4, kind)


# (recipe, overrides, the message's start) -- each must fail before any training, naming key and value
BAD = [
    ("train_teacher", ["eval.nfe=0"], "eval.nfe=0: must be an integer >= 1 (null: the schedule's full chain)"),
    ("train_teacher", ["eval.sampler=ddmi"], "eval.sampler=ddmi: must be one of ['ancestral', 'ddim']"),
    ("train_teacher", ["eval.seeds=[]"], "eval.seeds=[]: must be a non-empty list of integers >= 0"),
    ("train_teacher", ["eval.n_episodes=0"], "eval.n_episodes=0: must be an integer >= 1"),
    ("distill_corde", ["distill.n_experts=0"], "distill.n_experts=0: must be an integer >= 1"),
    ("distill_corde", ["distill.eval.nfe_sweep=[0]"],
     "distill.eval.nfe_sweep=[0]: every entry must be an integer >= 1"),
    ("distill_corde", ["distill.eval.nfe=100"],
     "distill.eval.nfe=100: must be an integer in [1, 51]: only 51 steps remain below distill.fresh_start=0.8 "
     "(the chain starts at step 50 of diffusion.num_steps=64)"),
    ("distill_corde", ["distill.eval.nfe_sweep=[2,52]"], "distill.eval.nfe_sweep[1]=52: must be an integer in [1, 51]"),
    ("distill_corde", ["distill.top_k=9"], "distill.top_k=9: must be an integer in [1, distill.n_experts=8]"),
    ("train_teacher", ["eval.n_action_steps=17"],
     "eval.n_action_steps=17: must be an integer in [1, data.horizon=16] (null: data.n_action_steps)"),
    ("distill_corde", ["distill.eval.n_action_steps=17"], "distill.eval.n_action_steps=17: must be an integer in [1, "),
    ("train_teacher", ["eval.warm_start=0"], "eval.warm_start=0.0: must be a number in (0, 1] (null: every plan from"),
    ("train_teacher", ["eval.warm_start=1.5"], "eval.warm_start=1.5: must be a number in (0, 1]"),
    ("train_teacher", ["eval.noise_persistence=1.5"],
     "eval.noise_persistence=1.5: must be a number in [0, 1] (null: every plan draws its own noise)"),
    ("distill_corde", ["distill.eval.noise_persistence=-0.1"], "distill.eval.noise_persistence=-0.1: must be a number in [0, 1]"),
    ("train_teacher", ["logger.backend=foo"], "logger.backend=foo: must be one of ['csv', 'tensorboard', 'wandb']"),
    ("train_teacher", ["device=gpu0"], "device=gpu0: must be auto or a torch device"),
    ("distill_corde", ["concepts.kind=xyz"],
     "concepts.kind=xyz: must be one of ['autocgp', 'himacon', 'none', 'oracle']"),
    ("train_teacher", ["data.n_action_steps=17"], "data.n_action_steps=17: must be an integer in [1, data.horizon=16]"),
    ("distill_corde", ["distill.lambda_max=-1"], "distill.lambda_max=-1.0: must be a number >= 0"),
    ("distill_corde", ["distill.evidence_temperature=0"], "distill.evidence_temperature=0.0: must be a number > 0"),
    # unknown keys and wrong types
    ("distill_corde", ["+distill.foo=1"], "distill.foo=1: not a setting of distill; known: [alpha, batch_size,"),
    ("distill_corde", ["+distill.eval.foo=1"], "distill.eval.foo=1: not a setting of distill.eval; known: ["),
    ("train_teacher", ["eval.nfe=abc"], "eval.nfe=abc: must be an integer or null, not a string"),
    ("distill_corde", ["distill.lora_mlp=3"], "distill.lora_mlp=3: must be true or false, not an integer"),
    ("train_teacher", ["eval.seeds=[0,a]"], "eval.seeds[1]=a: must be an integer, not a string"),
    ("train_teacher", ["optim.steps=1.5"], "optim.steps=1.5: must be an integer, not a number"),
    ("train_teacher", ["+model.hidden=8"], "model.hidden=8: not a setting of model; known: [d_model, kind, mlp_mult,"),
    ("train_teacher", ["model.n_heads=5"], "model.d_model=64: must be a multiple of model.n_heads=5"),
    ("train_teacher", ["task.name=3"], "task.name=3: must be a string"),
    # more checks across groups
    ("train_teacher", ["eval.nfe=65"], "eval.nfe=65: must be an integer in [1, diffusion.num_steps=64]"),
    ("train_teacher", ["eval.fresh_start=0.5", "eval.nfe=40"], "eval.nfe=40: must be an integer in [1, 32]: only 32"),
    ("distill_vdd", ["vdd.t_range=[1,65]"], "vdd.t_range=[1, 65]: the high end must be <= diffusion.num_steps=64"),
    ("distill_corde", ["distill=identity_pce", "concepts=oracle"],
     "distill.mapping_init=identity: needs concepts.n_concepts=4 == distill.n_experts=8"),
    ("distill_corde", ["distill.mapping_init_peak=0.1"], "distill.mapping_init_peak=0.1: must be a number in (1/K, 1]"),
    ("distill_corde", ["distill.fresh_target=noise"],
     "distill.fresh_target=noise: must be one of ['fresh_start', 'pure_noise']"),
    ("distill_corde", ["distill.fresh_target=pure_noise", "distill.target_steps=1"],
     "distill.fresh_target=pure_noise: =pure_noise needs distill.target_steps > 1"),
    ("distill_corde", ["distill.replan_fraction=0.6"],
     "distill.replan_fraction=0.6: + distill.fresh_fraction=0.5 must be <= 1"),
    ("distill_corde", ["distill.replan_start=0"], "distill.replan_start=0.0: must be a number in (0, 1]"),
    ("distill_vdd", ["vdd.net.min_std=0.5"], "vdd.net.init_std=0.3: must be a number > vdd.net.min_std=0.5"),
]


@pytest.mark.parametrize("recipe,overrides,message", BAD, ids=[" ".join(o) for _, o, _ in BAD])
def test_bad_values_fail_naming_key_and_value(make, recipe, overrides, message):
    with pytest.raises(ConfigError, match="^" + re.escape(message)) as err:
        validate_config(make(recipe, *overrides))
    assert err.value.key == message.split("=", 1)[0]


def test_checks_across_groups_skip_keys_the_config_does_not_give():
    # no diffusion group: the checkpoint's schedule decides; a partial data group (budget=smoke's, say)
    # says nothing of the horizon
    validate_config({"data": {"n_demos": 4}, "eval": {"nfe": 500, "n_action_steps": 30}})
    with pytest.raises(ConfigError, match=r"^eval\.n_action_steps=30: "):
        validate_config({"data": {"horizon": 16}, "eval": {"nfe": 500, "n_action_steps": 30}})


def test_plain_dicts_interpolations_and_missing_values():
    out = validate_config({"seed": 3, "checkpoint": "???", "part": "table", "diffusion": {"num_steps": 8},
                           "eval": {"nfe": 8}, "task": {"name": "reach", "demo": {"anything": [1]}}})
    assert out["run"].seed == 3 and out["eval"].nfe == 8 and out["task"]["name"] == "reach"
    cfg = OmegaConf.create({"cache_dir": "${hydra:runtime.output_dir}/cache", "diffusion": {"num_steps": 8},
                            "eval": {"nfe": "${diffusion.num_steps}", "seeds": "${oc.decode:'[4, 5]'}"}})
    out = validate_config(cfg)  # hydra's resolvers only work inside a hydra app: such values stay as text
    assert out["eval"].nfe == 8 and out["eval"].seeds == (4, 5) and out["run"].cache_dir.startswith("${hydra:")
    with pytest.raises(ConfigError, match=r"^eval\.nfe=\?\?\?: must be given \(an integer or null\)"):
        validate_config(OmegaConf.create({"eval": {"nfe": "???"}}))
    with pytest.raises(ConfigError, match=r"^eval\.nfe=\$\{nowhere\}: cannot be resolved"):
        validate_config(OmegaConf.create({"eval": {"nfe": "${nowhere}"}}))
    with pytest.raises(ConfigError, match=r"^eval=3: must be a mapping"):
        validate_config({"eval": 3})


def test_dataclasses_check_on_construction_and_are_frozen_keyword_only():
    with pytest.raises(ConfigError, match=r"^eval\.nfe=0: "):
        EvalConfig(nfe=0)
    with pytest.raises(ConfigError, match=r"^distill\.eval\.nfe=0: "):
        DistillConfig(eval={"nfe": 0})
    with pytest.raises(ConfigError, match=r"^teacher_eval\.nfe=0: "):  # validated at another key
        from_mapping(EvalConfig, {"nfe": 0}, "teacher_eval")
    with pytest.raises(ConfigError, match=r"^model\.kind=null: must be given"):
        ModelConfig.from_mapping({"d_model": 64})
    cfg = DistillConfig(eval={"nfe": 2, "nfe_sweep": [4, 8]})
    assert cfg.eval == DistillEvalConfig(nfe=2, nfe_sweep=(4, 8)) and isinstance(EvalConfig().seeds, tuple)
    with pytest.raises(dataclasses.FrozenInstanceError):
        cfg.steps = 3
    with pytest.raises(TypeError):
        LoggerConfig("csv")
    assert EvalConfig(nfe=None, warm_start=None).to_dict()["nfe"] is None


def test_evidence_only_differs_from_corde_in_lambda_alone(make):
    corde = OmegaConf.to_container(make("distill_corde", "distill=corde").distill, resolve=True)
    evidence = OmegaConf.to_container(make("distill_corde", "distill=evidence_only").distill, resolve=True)
    differ = {k for k in corde.keys() | evidence.keys() if corde.get(k) != evidence.get(k)}
    assert differ == {"lambda_max"} and evidence["lambda_max"] == 0.0


def test_the_paper_preset_validates(make):
    built = validate_config(make("distill_corde", "distill=paper"))
    assert built["distill"].score_evidence and built["distill"].eval.nfe == 64


def test_a_corde_cache_key_is_derived_from_the_schema():
    """Every DistillConfig field is keyed unless the schema marks it inference-only, and every field belongs
    to one concern (the module it configures)."""
    import dataclasses as dc

    from corde_rl.config.schema import DistillConfig

    base = DistillConfig()
    concerns = {f.metadata.get("concern") for f in dc.fields(DistillConfig)}
    assert None not in concerns and {"lora", "posterior", "optim", "mapping", "inference"} <= concerns
    unkeyed = {f.name for f in dc.fields(DistillConfig) if not f.metadata["key"]}
    assert unkeyed == {"seed", "beta", "top_k", "eval"}
    once_set = {"tasks", "fuse_steps", "replan_lead"}  # keyed once set
    energy = {f.name for f in dc.fields(DistillConfig) if f.metadata["concern"] == "energy"}  # keyed by objective=energy
    assert energy == {"objective", "energy_samples", "energy_targets", "energy_bank", "energy_evidence"}
    assert set(base.cache_key()) == {f.name for f in dc.fields(DistillConfig)} - unkeyed - once_set - energy
    assert energy <= set(dc.replace(base, objective="energy").cache_key())
    assert base.cache_key() != dc.replace(base, rank=2).cache_key()
    assert base.cache_key() == dc.replace(base, beta=0.0, top_k=2).cache_key()
    assert dc.replace(base, tasks=("reach-v3",)).cache_key()["tasks"] == ["reach-v3"]
    assert dc.replace(base, replan_lead=(0, 4)).cache_key()["replan_lead"] == [0, 4]
    assert base.part("lora") == {"n_experts": 8, "rank": 3, "alpha": 8.0, "lora_mlp": False, "init_b_std": 0.0}


def test_the_energy_objective_validates_its_settings(make):
    from corde_rl.config import validate_config

    built = validate_config(make("distill_corde", "distill=one_step"))
    d = built["distill"]
    assert (d.objective, d.replan_start, d.eval.warm_start, d.eval.n_action_steps, d.eval.fresh_nfe) == \
        ("energy", 0.3, 0.3, 4, 1)
    for override, message in (("distill.objective=mean", r"^distill\.objective=mean: must be one of"),
                              ("distill.energy_samples=1", r"^distill\.energy_samples=1: must be an integer >= 2"),
                              ("distill.router_target=score", r"^distill\.router_target=score: must be responsibility")):
        with pytest.raises(ConfigError, match=message):
            validate_config(make("distill_corde", "distill=one_step", override))
    with pytest.raises(ConfigError, match=r"^distill\.objective=energy: its replan rows .* eval\.warm_start is null"):
        validate_config(make("distill_corde", "distill=one_step", "eval.warm_start=null"))
    validate_config(make("distill_corde", "distill=one_step", "eval.warm_start=null", "distill.fresh_fraction=1.0"))


def test_sampling_merges_a_policys_own_scheme_over_the_runs(make):
    """eval.* is every policy's scheme; a CoRDE's distill.eval.* wins where set, and a null leaves eval.*'s value."""
    from corde_rl.config import EvalConfig, SamplingConfig

    run = EvalConfig(warm_start=0.3, nfe=64, sampler="ancestral").sampling()
    cfg = DistillConfig.from_mapping(OmegaConf.to_container(make("distill_corde").distill))
    merged = run.merge(cfg.sampling())
    assert (merged.nfe, merged.sampler, merged.warm_start, merged.fresh_start) == (1, "ddim", 0.2, 0.8)
    fresh = DistillConfig.from_mapping(OmegaConf.to_container(make("distill_corde").distill)
                                       | {"eval": {"warm_start": None, "nfe": 1}})
    assert run.merge(fresh.sampling()).warm_start == 0.3  # null: the run's value stays
    assert EvalConfig(warm_start=None).sampling().merge(fresh.sampling()).warm_start is None
    with pytest.raises(ConfigError, match=r"^sampling\.warm_start=1\.5: must be a number in \(0, 1\]"):
        run.merge({"warm_start": 1.5})
    assert SamplingConfig().merge(None) == SamplingConfig()


@pytest.mark.parametrize("suite", ["libero_object", "libero_spatial", "libero_goal", "libero_10"])
def test_a_libero_suite_plans_every_policy_from_noise(make, suite):
    """On LIBERO warm replans lost grasps (docs/libero.md): the suite's yaml makes the teacher's plans and
    CoRDE's (4 actions a plan, one refine) start from noise in the main job, over distill/*'s warm default."""
    from corde_rl.config import validate_config

    for distill in ("corde", "cadence"):
        s = validate_config(make("distill_corde", f"task={suite}", f"distill={distill}"))
        corde = s.eval.sampling().merge(s.distill.sampling()).to_dict()
        assert (s.eval.warm_start, corde["warm_start"]) == (None, None)
        assert (corde["n_action_steps"], corde["refine_start"], corde["nfe"]) == (4, 0.2, 1)
    avoiding = validate_config(make("distill_corde", "task=avoiding"))
    assert avoiding.eval.sampling().merge(avoiding.distill.sampling()).warm_start == 0.2


@pytest.mark.parametrize("choice", ["default", "trunk"])
def test_a_vdd_backbone_reads_its_own_yaml_net_settings(make, choice):
    from corde_rl.config import VDDConfig

    yaml = OmegaConf.to_container(make("distill_vdd", f"vdd={choice}").vdd)
    cfg = VDDConfig.from_mapping(yaml)
    assert cfg.net_settings() == yaml["net"]
    assert "gate" not in cfg.cache_key() and cfg.cache_key()["net"] == yaml["net"]
