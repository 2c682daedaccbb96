"""Entry point: ``python -m uavswarm.train map=8x8 uavs=2 mode=local [model=...] [key=value ...]``.

Composes the Hydra config (``conf/config.yaml``), converts it once into a typed
:class:`~uavswarm.config.TrainConfig`, trains, and prints a summary. Artifacts go to the Hydra
output directory under ``outputs/``.
"""

from __future__ import annotations

import time
from pathlib import Path

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, OmegaConf

from uavswarm.cli import guard
from uavswarm.config import train_config_from_dict
from uavswarm.errors import UavswarmError, exit_on_user_error
from uavswarm.results import RESULTS_FILE, config_differences, read_results, write_json_atomic

GROUPS = ["map", "model", "mode", "fidelity"]


@hydra.main(config_path="../conf", config_name="config", version_base="1.3")
def main(cfg: DictConfig) -> float | None:
    try:
        config = train_config_from_dict(OmegaConf.to_container(cfg, resolve=True))
        out_dir = Path(HydraConfig.get().runtime.output_dir)
        # torch and torchrl load only for a valid config
        from uavswarm.algorithms import learner
        from uavswarm.rl.checkpoint import CHECKPOINT_FILE
        from uavswarm.rl.experiment import train
        from uavswarm.rl.outputs import config_record
        from uavswarm.rl.run_lock import RunLock

        with RunLock(out_dir):
            if (out_dir / RESULTS_FILE).exists():
                # a finished job of an interrupted sweep, or a run directory reused by hand: keep it
                finished = finished_results(out_dir, config_record(config))
                print(f"skipping: {out_dir / RESULTS_FILE} exists")
                return finished["summary"]["best_total_actions"]["mean"]
            resuming = (out_dir / CHECKPOINT_FILE).exists()
            if resuming:
                print(f"resuming from {out_dir / CHECKPOINT_FILE}")
            started = time.perf_counter()
            results = train(config, out_dir, learner(config.kind).algorithm_class())
    except UavswarmError as error:
        exit_on_user_error(error)
    # wall-clock time stays out of results.json, which the same command reproduces exactly
    seconds = time.perf_counter() - started
    timing = {"train_seconds": seconds, "seeds": len(config.seeds), "resumed": resuming}
    write_json_atomic(out_dir / "timing.json", timing)
    for name in write_animations(out_dir, results):
        print(f"animation: {out_dir / name}")
    print(summary_text(results, out_dir))
    print(f"training took {seconds:.1f} s" + (" (since the resume)" if resuming else ""))
    return results["summary"]["best_total_actions"]["mean"]


def finished_results(out_dir: Path, config: dict) -> dict:
    """The finished ``results.json`` in ``out_dir``, if it was written by ``config``."""
    try:
        results = read_results(out_dir)  # validated against the schema
    except UavswarmError as error:
        raise UavswarmError(f"{error}; delete it to train again") from None
    recorded = results["config"]
    if recorded != config:
        differ = sorted({key.split(".")[0] for key, _, _ in config_differences(recorded, config)})
        raise UavswarmError(
            f"{out_dir / RESULTS_FILE} holds a run of another configuration (differs in {', '.join(differ)}); "
            "choose another run directory"
        )
    return results


ANIMATIONS = {"best": "best.gif", "eval": "greedy.gif"}


def write_animations(out_dir: Path, results: dict) -> list[str]:
    """``best.gif`` and ``greedy.gif``: the first seed's best training episode and the first
    seed's greedy flight that covered the map, one frame per cycle (:mod:`uavswarm.export`)."""
    try:
        from uavswarm.export.animation import gif_bytes
        from uavswarm.export.flights import read_flight
        from uavswarm.export.output import write_all
    except ImportError:  # the geo extra (imageio) is not installed
        return []
    files = {}
    for flight, name in ANIMATIONS.items():
        seed = next((r["seed"] for r in results["runs"] if r[flight] and r[flight].get("covered", True)), None)
        if seed is not None:
            files[out_dir / name] = gif_bytes(read_flight(out_dir / RESULTS_FILE, flight, seed)[1])
    write_all(files)
    return [path.name for path in files]


def summary_text(results: dict, out_dir: Path) -> str:
    """Per seed the best total actions and the episodes that covered the map; then mean ± std."""
    lines = [f"{'seed':>6} {'best':>8} {'episode':>8} {'covered':>9} {'greedy':>8}"]
    for run in results["runs"]:
        covered = sum(e["covered"] for e in run["episodes"])
        best = run["best"]
        greedy = run["eval"]
        lines.append(
            f"{run['seed']:>6} {best['total_actions'] if best else '-':>8} {best['episode'] if best else '-':>8} "
            f"{covered:>4}/{len(run['episodes']):<4} {greedy['total_actions'] if greedy['covered'] else '-':>8}"
        )
    for label, key in (("best total actions", "best_total_actions"), ("greedy total actions", "eval_total_actions")):
        s = results["summary"][key]
        if s["n"]:
            std = f" ± {s['std']:.1f}" if s["std"] is not None else ""
            lines.append(f"{label}: {s['mean']:.1f}{std} over {s['n']} seed(s)")
        else:
            lines.append(f"{label}: no seed covered the map")
    lines.append(f"results: {out_dir / 'results.json'}")
    return "\n".join(lines)


if __name__ == "__main__":
    guard("config", groups=GROUPS)
    main()
