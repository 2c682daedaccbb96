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
