"""Maps: the paper's five, both file formats, start cells and every validation error."""

from pathlib import Path

import pytest

from uavswarm.errors import MapError
from uavswarm.task.maps import PAPER_MAPS, load_map, make_map, map_from_config, parse_grid


@pytest.mark.parametrize(("name", "free"), [("5x5", 21), ("6x6", 28), ("7x7", 39), ("8x8", 48), ("9x9", 60)])
def test_paper_maps_have_the_papers_free_cell_counts(name, free):
    m = load_map(name)
    size = int(name[0])
    assert m.name == name
    assert len(m.grid) == size and all(len(row) == size for row in m.grid)
    assert m.free_cells == free
    assert m.starts == [(0, 0)]


def test_paper_map_content_matches_the_transcription():
    assert load_map("5x5").grid == [".....", ".#.#.", ".....", ".#.#.", "....."]
    assert load_map("9x9").grid[4] == ".#######."


def test_default_starts_put_every_uav_on_the_origin():
    assert load_map("7x7", n_uavs=3).starts == [(0, 0)] * 3


def test_starts_per_uav_and_shared(tmp_path):
    assert load_map("5x5", n_uavs=2, starts=[[0, 0], [4, 4]]).starts == [(0, 0), (4, 4)]
    assert load_map("5x5", n_uavs=3, starts=[[2, 2]]).starts == [(2, 2)] * 3
    assert load_map("5x5", n_uavs=2, starts=[2, 2]).starts == [(2, 2)] * 2


def test_ascii_and_numeric_files_give_the_same_grid(tmp_path):
    ascii_file = tmp_path / "field.txt"
    ascii_file.write_text("..#\n...\n#..\n")
    numeric_file = tmp_path / "field_num.txt"
    # the authors' files are numpy.savetxt output: floats in scientific notation
    numeric_file.write_text(
        "1.000000000000000000e+00 1.000000000000000000e+00 0.000000000000000000e+00\n1 1 1\n0 1 1\n"
    )
    a, b = load_map(ascii_file), load_map(numeric_file)
    assert a.grid == b.grid == ["..#", "...", "#.."]
    assert a.name == "field" and b.name == "field_num"


def test_map_from_config_reads_a_file_or_an_inline_grid(tmp_path):
    f = tmp_path / "f.txt"
    f.write_text("...\n.#.\n...\n")
    assert map_from_config(None, str(f), None, 2, None).grid == ["...", ".#.", "..."]
    assert map_from_config("inline", None, ["..", ".."], 1, None).free_cells == 4


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("", "empty"),
        ("\n\n", "empty"),
        ("...\n..\n", "ragged rows"),
        ("..x\n...\n", "unknown character 'x'"),
        ("1 1\n1 2\n", "unknown value '2'"),
        ("###\n###\n", "no free cell"),
        ("..#..\n..#..\n", r"cannot be reached from any start: \(0,3\)"),
    ],
)
def test_bad_map_files_raise_one_clear_error(tmp_path, text, message):
    f = tmp_path / "bad.txt"
    f.write_text(text)
    with pytest.raises(MapError, match=message) as info:
        load_map(f)
    assert "\n" not in str(info.value)


def test_missing_file_and_unknown_name():
    with pytest.raises(MapError, match="map file not found"):
        load_map("no/such/file.txt")
    with pytest.raises(MapError, match="unknown map '10x10'"):
        load_map("10x10")


@pytest.mark.parametrize(
    ("starts", "message"),
    [
        ([[5, 0]], r"start \(5,0\) is off the 5x5 map"),
        ([[-1, 0]], "off the"),
        ([[1, 1]], r"start \(1,1\) is on an obstacle"),
        ([[0, 0], [0, 1], [0, 2]], "3 start cells given for 2 UAV"),
        ([["a", 0]], "must be \\[row, col\\] integers"),
    ],
)
def test_bad_starts(starts, message):
    with pytest.raises(MapError, match=message):
        load_map("5x5", n_uavs=2, starts=starts)


def test_bad_uav_count():
    with pytest.raises(MapError, match="positive integer"):
        make_map("m", ["..."], 0)


def test_unreachable_cells_are_named_and_counted():
    grid = ["." + "#" + "." * 8] + ["." + "#" + "." * 8] * 2
    with pytest.raises(MapError, match=r"24 free cell\(s\) .*\(0,2\), \(0,3\).* and 19 more"):
        make_map("walled", grid, 1)


def test_parse_grid_ignores_blank_lines_and_surrounding_space():
    assert parse_grid("  ..#  \n\n #.. \n") == ["..#", "#.."]


def test_paper_map_files_are_bundled_with_the_project():
    conf = Path(__file__).resolve().parent.parent / "conf" / "map"
    assert sorted(p.stem for p in conf.glob("?x?.yaml")) == list(PAPER_MAPS)
