import statistics
import time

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
