"""Entry point: ``python -m uavswarm.generalist [key=value ...]`` trains the generalist policy.

Composes ``conf/generalist.yaml`` (every key documented there), converts it once into a
:class:`~uavswarm.algorithms.generalist.config.GeneralistConfig` and trains into the run
directory (``outputs/generalist/<config id>/`` unless ``out=DIR``): ``generalist.pt`` (the
weights that flew the validation maps best, or the map tuned on), ``training.json`` (the summary
and the history), ``checkpoint.pt`` while it runs, and TensorBoard logs. The same command into the same directory
resumes a stopped run. With ``init=FILE tune_map=CASE`` it fine-tunes those weights on one case
(``tune_method=search`` by default: :mod:`uavswarm.algorithms.generalist.tuning`); with
``init=FILE method=expert``, expert iteration over random training maps
(:mod:`uavswarm.algorithms.generalist.expert`).
``make generalist`` trains the shipped policy and copies its weights to
``uavswarm/data/generalist.pt``.
"""

from __future__ import annotations

from pathlib import Path

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, OmegaConf

from uavswarm.cli import guard
from uavswarm.errors import UavswarmError, exit_on_user_error


@hydra.main(config_path="../conf", config_name="generalist", version_base="1.3")
def main(cfg: DictConfig) -> None:
    values = OmegaConf.to_container(cfg, resolve=True)
    values.pop("out", None)
    try:
        from uavswarm.algorithms.generalist.config import config_from_dict

        config = config_from_dict(values)
        out_dir = Path(HydraConfig.get().runtime.output_dir)
        import torch

        if config.device.startswith("cuda") and not torch.cuda.is_available():
            raise UavswarmError(f"device={config.device}: no CUDA device is available here")
        from torchrl.record.loggers import get_logger

        from uavswarm.algorithms.generalist.expert import ExpertIteration
        from uavswarm.algorithms.generalist.trainer import (
            SUMMARY_FILE,
            WEIGHTS_FILE,
            GeneralistRun,
            attach_logger,
            finished_run,
        )
        from uavswarm.algorithms.generalist.tuning import SearchTuning
        from uavswarm.rl.run_lock import RunLock

        torch.set_num_threads(config.threads)
        out_dir.mkdir(parents=True, exist_ok=True)
        with RunLock(out_dir):
            if finished_run(out_dir, config):
                print(f"skipping: {out_dir / SUMMARY_FILE} holds this run, finished (delete it to train again)")
                return
            searching = config.tune_map and config.tune_method == "search"
            kind = ExpertIteration if config.method == "expert" else SearchTuning if searching else GeneralistRun
            if kind is SearchTuning:
                from uavswarm.planners.policy import polish_flight

                run = SearchTuning(config, out_dir, polish_flight)
            else:
                run = kind(config, out_dir)
            attach_logger(run, get_logger("tensorboard", logger_name=str(out_dir), experiment_name="tensorboard"))
            if run.step:
                unit = "map" if config.method == "expert" else "round" if searching else "step"
                print(f"resuming from {unit} {run.step}")
            summary = run.run()
    except UavswarmError as error:
        exit_on_user_error(error)
    if config.method == "expert":
        print(
            f"{summary['steps']} maps in {summary['seconds']:.0f} s; "
            f"best validation: {summary['best_validation_actions_per_cell']:.3f} actions per free cell"
        )
    elif searching:
        print(
            f"{summary['steps']} rounds in {summary['seconds']:.0f} s on {config.tune_map}: best flight "
            f"{summary['best_total_actions']} actions, tuned greedy flight {summary['tuned_greedy_total_actions']}"
        )
    else:
        print(
            f"{summary['steps']} steps ({summary['transitions']} transitions) in {summary['seconds']:.0f} s; "
            f"best validation: {summary['best_validation_actions_per_cell']:.3f} actions per free cell"
        )
    print(f"weights: {out_dir / WEIGHTS_FILE}")


if __name__ == "__main__":
    guard("generalist")
    main()
