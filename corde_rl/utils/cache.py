"""Artefacts (demos, teachers, encoders) cached under a hash of the config that made them."""
import hashlib
import json
from pathlib import Path


def config_hash(*parts) -> str:
    text = json.dumps(parts, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:12]


def cache_path(cache_dir: str | Path, kind: str, *parts) -> Path:
    return Path(cache_dir) / kind / config_hash(*parts)
