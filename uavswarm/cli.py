"""What the Hydra entry points share: one-line errors for bad config-group choices and values,
and the record of an earlier run kept through a failed one.

Hydra reports an unknown group option (``mode=foo``) or key (``planner.temperature=1``) over
several lines; the entry points check the command line first so that every user mistake is one
line on stderr and exit status 2. Hydra also writes the job's ``.hydra/`` record before the job
runs: :class:`KeepEarlierRecord` puts back an earlier run's record when a job into its folder fails.
"""

from __future__ import annotations

import atexit
import hashlib
import json
import sys
from pathlib import Path
from typing import Any

from hydra import compose, initialize_config_dir
from hydra.core.utils import JobReturn, JobStatus
from hydra.errors import HydraException
from hydra.experimental.callback import Callback
from omegaconf import DictConfig, OmegaConf
from omegaconf.errors import OmegaConfBaseException

from uavswarm.errors import UavswarmError, exit_on_user_error

CONF_DIR = Path(__file__).resolve().parent.parent / "conf"


def group_options(group: str) -> list[str]:
    """The options of config group ``group`` (the YAML files in ``conf/<group>/``)."""
    return sorted(p.stem for p in (CONF_DIR / group).glob("*.yaml"))


def check_group_choices(argv: list[str], groups: list[str]) -> None:
    """Reject ``group=option`` overrides (sweep lists included) naming an option that does not exist."""
    for arg in argv:
        key, sep, value = arg.partition("=")
        key = key.lstrip("+~")
        if not sep or key not in groups:
            continue
        for choice in value.split(","):
            choice = choice.strip()
            if choice and choice not in group_options(key):
                options = ", ".join(group_options(key))
                exit_on_user_error(UavswarmError(f"unknown {key} {choice!r}: choose one of {options}"))


def check_overrides(config_name: str, argv: list[str]) -> None:
    """Compose ``config_name`` with the command line's overrides once before Hydra does, so that a
    key the config lacks (without ``+``) or an override Hydra cannot parse is one error line. A
    sweep (``-m``, ``hydra.mode=MULTIRUN``) is left to Hydra: its lists are not one configuration."""
    overrides = [arg for arg in argv if not arg.startswith("-")]
    if len(overrides) != len(argv) or "hydra.mode=MULTIRUN" in overrides:
        return
    try:
        with initialize_config_dir(str(CONF_DIR), version_base="1.3", job_name="check"):
            compose(config_name, overrides, return_hydra_config=True)
    except (HydraException, OmegaConfBaseException) as error:
        text = " ".join(line.strip() for line in str(error).splitlines() if line.strip())
        exit_on_user_error(UavswarmError(text or type(error).__name__))


class KeepEarlierRecord(Callback):
    """A Hydra callback (``hydra.callbacks`` of ``conf/config.yaml`` and ``conf/plan.yaml``): when
    a single run goes into a folder that already holds a run's ``.hydra/`` record and the job does
    not complete (bad input, a refused folder), the earlier record is written back at exit, so the
    folder still describes the run it holds. Hydra saves the record before the job starts, and a
    job that exits (one error line, ``sys.exit(2)``) never reaches ``on_job_end``: hence ``atexit``.
    A run folder named with ``${hydra:...}`` cannot be resolved this early, and its record is not kept."""

    def __init__(self) -> None:
        self.saved: dict[Path, bytes] = {}

    def on_run_start(self, config: DictConfig, **kwargs: Any) -> None:
        try:
            record = Path(str(OmegaConf.select(config, "hydra.run.dir"))) / str(config.hydra.output_subdir)
            self.saved = {path: path.read_bytes() for path in record.glob("*.yaml")}
        except (OmegaConfBaseException, OSError):
            self.saved = {}  # nothing to keep: the job writes a record where none was
        if self.saved:
            atexit.register(self.restore)

    def on_job_end(self, config: DictConfig, job_return: JobReturn, **kwargs: Any) -> None:
        if job_return.status == JobStatus.COMPLETED:
            self.saved = {}

    def restore(self) -> None:
        for path, data in self.saved.items():
            path.write_bytes(data)


# Keys that cannot change a run's results: runs differing only in them share a folder.
NOT_IN_CONFIG_ID = ("hydra", "progress", "checkpoint_every")


def config_id(*, _root_) -> str:
    """A short hash of the job's composed config, so that every distinct configuration gets its
    own run folder (a sweep over any key, named in the folder or not, loses no job)."""
    values = {
        key: OmegaConf.to_container(node, resolve=True) if OmegaConf.is_config(node) else node
        for key in _root_
        if key not in NOT_IN_CONFIG_ID
        for node in [_root_[key]]
    }
    return hashlib.sha256(json.dumps(values, sort_keys=True).encode()).hexdigest()[:8]


def dqn_default(key: str):
    """The value of ``KEY`` in ``conf/model/dqn.yaml`` (where the sweep's budget rule sets
    nothing, the model's own values, without repeating them)."""
    return OmegaConf.load(CONF_DIR / "model" / "dqn.yaml")[key]


def dqn_budget(key: str, *, _root_):
    """``${dqn_budget:KEY}``: the value of model key ``KEY`` under the sweep's ``budget_rule``
    (:func:`uavswarm.algorithms.dqn.config.sized_budget`) for the job's map; a key the rule
    does not set keeps ``conf/model/dqn.yaml``'s value."""
    from uavswarm.algorithms.dqn.config import sized_budget
    from uavswarm.task.maps import map_from_group

    try:
        layout = map_from_group(OmegaConf.to_container(_root_.map, resolve=True), _root_.uavs)
        rule = _root_.get("budget_rule")
        rule = OmegaConf.to_container(rule, resolve=True) if OmegaConf.is_config(rule) else rule
        return sized_budget(layout.free_cells, rule).get(key, dqn_default(key))
    except UavswarmError as error:
        exit_on_user_error(error)


def register_resolvers() -> None:
    """``${stem:PATH}``: a file's name without its suffix (map files name their runs);
    ``${config_id:}``: :func:`config_id`;
    ``${dqn_budget:KEY}``: :func:`dqn_budget`."""
    OmegaConf.register_new_resolver("stem", lambda path: Path(str(path)).stem, replace=True)
    OmegaConf.register_new_resolver("config_id", config_id, replace=True)
    OmegaConf.register_new_resolver("dqn_budget", dqn_budget, replace=True)


def guard(config_name: str, argv: list[str] | None = None, groups: list[str] | None = None) -> None:
    """Run the checks every entry point makes before handing over to Hydra."""
    register_resolvers()
    args = list(sys.argv[1:] if argv is None else argv)
    check_group_choices(args, groups or [])
    check_overrides(config_name, args)
