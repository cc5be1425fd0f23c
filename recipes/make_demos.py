"""Write a task's demonstration dataset (TensorDict memmap, cached by config), its stats and a picture.

    python recipes/make_demos.py data.n_demos=960
    python recipes/make_demos.py task=reach
    python recipes/make_demos.py task=mt10 export_hdf5=mt10.hdf5   # robomimic-style HDF5, e.g. to edit and
    python recipes/train_teacher.py task=mt10 data.hdf5=mt10.hdf5    # train from (any user's file alike)
    python recipes/make_demos.py task=libero_object export_hdf5=lo  # LIBERO's layout: lo/<task>_demo.hdf5
    python recipes/train_teacher.py task=libero_object data.hdf5=lo  # (LIBERO's human datasets alike)
"""
import json

import hydra
import numpy as np
from omegaconf import DictConfig

from corde_rl.builders import Builder, start_run
from corde_rl.data.dataset import episode_bounds
from corde_rl.metrics.plots import plot_rollouts
from corde_rl.utils.run_record import write_metrics


@hydra.main(config_path="config", config_name="make_demos", version_base="1.3")
def main(cfg: DictConfig) -> dict:
    run_dir, device, _ = start_run(cfg, "make_demos")
    b = Builder(cfg, device=device)
    dataset = b.demos()
    stats = b.demo_stats
    starts, ends = episode_bounds(dataset["episode"].numpy())
    obs = dataset["observation"].numpy()
    if b.task.trajectory(obs[:1]) is not None:
        paths = [b.task.trajectory(obs[s:e]) for s, e in zip(starts, ends)]
        modes = dataset["meta", "mode"].numpy()[starts] if ("meta", "mode") in dataset.keys(True) else None
        plot_rollouts(b.task, paths, success=np.ones(len(paths), dtype=bool), modes=modes,
                      path=run_dir / "demos.png",
                      title=f"{stats['n_demos']} demonstrations, {stats.get('modes_present', '?')} modes")
    if cfg.get("export_hdf5"):
        stats = stats | {"hdf5": [str(p) for p in b.task.write_hdf5(dataset, cfg.export_hdf5)]}
    write_metrics(run_dir, stats | {"task": b.task.name}, b)
    print(json.dumps(stats, indent=2))
    return stats


if __name__ == "__main__":
    main()
