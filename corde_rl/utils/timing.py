import contextlib
import json
import statistics
import time
from pathlib import Path

import torch


def median_ms(fn, repeats: int = 20, warmup: int = 3, device=None) -> float:
    """Median wall time of ``fn()`` in milliseconds (synchronising CUDA around each call)."""
    sync = torch.cuda.synchronize if device is not None and torch.device(device).type == "cuda" else (lambda: None)
    with torch.inference_mode():
        for _ in range(warmup):
            fn()
        times = []
        for _ in range(repeats):
            sync()
            start = time.perf_counter()
            fn()
            sync()
            times.append((time.perf_counter() - start) * 1000)
    return statistics.median(times)


TRAINING_RECORD = "training.json"  # in an artefact's directory: how long its training took


@contextlib.contextmanager
def timed_training(directory, **facts):
    """Writes ``directory/training.json`` {"seconds": wall time of the block, "threads", **facts} when the
    block finishes (an artefact built before this record existed has none: ``training_seconds`` -> None)."""
    start = time.perf_counter()
    yield
    record = {"seconds": time.perf_counter() - start, "threads": torch.get_num_threads()} | facts
    from corde_rl.utils.run_record import write_json

    write_json(Path(directory) / TRAINING_RECORD, record)


def training_record(directory) -> dict | None:
    path = Path(directory) / TRAINING_RECORD
    return json.loads(path.read_text()) if path.exists() else None
