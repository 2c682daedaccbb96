"""Config-group choices are checked before Hydra runs, sweep lists included."""

import pytest

from uavswarm.cli import check_group_choices, group_options


def test_group_options_list_the_yaml_files():
    assert group_options("mode") == ["global", "local"]
    assert {"5x5", "9x9", "file"} <= set(group_options("map"))


def test_known_choices_pass():
    check_group_choices(["mode=local,global", "map=5x5", "uavs=3", "model.lr=0.1"], ["mode", "map", "model"])


@pytest.mark.parametrize("arg", ["mode=sideways", "mode=local,sideways", "+model=nope"])
def test_unknown_choice_exits_2_with_one_line(capsys, arg):
    with pytest.raises(SystemExit) as info:
        check_group_choices([arg], ["mode", "model"])
    assert info.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: unknown")


def test_a_map_file_names_its_runs_after_the_file(tmp_path):
    from conftest import make_config

    field = tmp_path / "my_field.txt"
    field.write_text("...\n.#.\n...\n")
    cfg = make_config("map=file", f"map.path={field}", "uavs=1")
    assert cfg.layout.name == "my_field" and cfg.layout.free_cells == 8


@pytest.mark.parametrize(
    ("config_name", "args", "words"),
    [("plan", ["planner=policy", "planner.temperature=0.5"], "Could not override 'planner.temperature'"),
     ("config", ["model.lrr=0.1"], "Could not override 'model.lrr'"),
     ("generalist", ["foo=1"], "Could not override 'foo'"),
     ("plan", ["planner.checkpoint=~/x.pt"], "LexerNoViableAltException")],
)  # fmt: skip
def test_an_override_hydra_cannot_take_exits_2_with_one_line(capsys, config_name, args, words):
    from uavswarm.cli import check_overrides

    with pytest.raises(SystemExit) as info:
        check_overrides(config_name, args)
    assert info.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: ") and words in err[0]


def test_overrides_hydra_takes_and_sweeps_pass():
    from uavswarm.cli import check_overrides, register_resolvers

    register_resolvers()
    check_overrides("plan", ["planner=policy", "planner.rollouts=5", "+planner.extra=1", "hydra.run.dir=/tmp/x"])
    check_overrides("config", ["-m", "uavs=1,2", "nonsense=3"])  # a sweep is Hydra's to check
    check_overrides("plan", ["hydra.mode=MULTIRUN", "map=5x5,6x6"])


def test_a_failed_run_into_a_run_folder_keeps_its_record(tmp_path):
    """Hydra writes .hydra/ before the job runs: a job into the folder of an earlier run that
    fails on bad input leaves that run's record as it was; a new folder gets the failed job's."""
    import subprocess
    import sys

    def plan(folder, *args):
        command = [sys.executable, "-m", "uavswarm.plan", "map=5x5", "uavs=2", f"hydra.run.dir={folder}", *args]
        return subprocess.run(command, capture_output=True, text=True, timeout=120)

    folder = tmp_path / "run"
    assert plan(folder, "planner=greedy").returncode == 0
    record = {p.name: p.read_bytes() for p in (folder / ".hydra").iterdir()}
    assert set(record) == {"config.yaml", "hydra.yaml", "overrides.yaml"}
    failed = plan(folder, "planner=greedy", "map=random", "map.density=1.0")
    assert failed.returncode == 2 and "map.density" in failed.stderr
    assert {p.name: p.read_bytes() for p in (folder / ".hydra").iterdir()} == record
    fresh = tmp_path / "fresh"
    assert plan(fresh, "planner=greedy", "map=random", "map.density=1.0").returncode == 2
    assert "map.density=1.0" in (fresh / ".hydra" / "overrides.yaml").read_text()
