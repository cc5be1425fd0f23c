"""Structured, validated recipe configs: one frozen dataclass per config group, ``from_mapping`` to
build one from a dict / DictConfig, ``validate_config`` for a whole recipe config (before training)."""
from corde_rl.config.base import ConfigError, from_mapping
from corde_rl.config.schema import (ConceptsConfig, DataConfig, DiffusionConfig, DistillConfig, DistillEvalConfig,
                                    EvalConfig, LoggerConfig, ModelConfig, OptimConfig, RunConfig, SamplingConfig,
                                    VDDConfig, VDDNetConfig)
from corde_rl.config.validate import GROUPS, Settings, validate_config

__all__ = ["ConfigError", "from_mapping", "validate_config", "GROUPS", "RunConfig", "DataConfig", "ModelConfig",
           "DiffusionConfig", "OptimConfig", "ConceptsConfig", "DistillConfig", "DistillEvalConfig", "EvalConfig",
           "LoggerConfig", "SamplingConfig", "Settings", "VDDConfig", "VDDNetConfig"]
