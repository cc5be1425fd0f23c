"""Write the demonstration dataset (TensorDict memmap, cached by config): `python recipes/make_demos.py data.n_demos=960`."""
import json
from pathlib import Path

import hydra
import numpy as np
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig

from corde_rl.builders import get_demos
from corde_rl.metrics.plots import plot_rollouts


@hydra.main(config_path="config", config_name="make_demos", version_base="1.3")
def main(cfg: DictConfig) -> dict:
    run_dir = Path(HydraConfig.get().runtime.output_dir)
    dataset, stats = get_demos(cfg.data, cfg.cache_dir, cfg.progress)
    episode = dataset["episode"].numpy()
    xy = dataset["observation"][:, 2:4].numpy()
    starts = np.flatnonzero(np.r_[True, episode[1:] != episode[:-1]])
    paths = np.split(xy, starts[1:])
    modes = dataset["meta", "mode"].numpy()[starts]
    plot_rollouts(paths, np.ones(len(paths), dtype=bool), modes, run_dir / "demos.png",
                  f"{stats['n_demos']} demonstrations, {stats['modes_present']} modes")
    (run_dir / "metrics.json").write_text(json.dumps(stats, indent=2))
    print(json.dumps(stats, indent=2))
    return stats


if __name__ == "__main__":
    main()
