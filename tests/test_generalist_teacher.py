"""The teacher flown by itself (``uavswarm.planners.generalist_teacher``) and its development maps."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from uavswarm.planners.generalist_teacher import development_maps, fly_teacher, main
from uavswarm.task.replay import replay
from uavswarm.task.suite import LARGE_SIZES, SMALL_SIZES, UAVS, cases, held_out


@pytest.mark.parametrize("size_class", ["small", "large"])
def test_development_maps_are_drawn_as_the_test_maps_and_are_never_suite_maps(size_class):
    maps = development_maps(size_class, 12)
    sizes = SMALL_SIZES if size_class == "small" else LARGE_SIZES
    assert [(m.height, m.width) for m in maps] == list(sizes[:12])
    assert all(UAVS[size_class][0] <= len(m.starts) <= UAVS[size_class][1] for m in maps)
    assert not any(held_out(m) for m in maps)
    suite_grids = {tuple(c.layout().grid) for c in cases("test") + cases("validation")}
    assert not suite_grids & {tuple(m.grid) for m in maps}
    assert [m.grid for m in development_maps(size_class, 12)] == [m.grid for m in maps]  # fixed by seed


def test_the_teachers_flight_replays_to_its_length_and_the_command_reports_it(capsys):
    maps = development_maps("small", 24)
    flights = [fly_teacher(m) for m in maps]
    for layout, flight in zip(maps[:6], flights, strict=False):
        n = len(layout.starts)
        flown = replay(layout, [flight.actions[i::n] for i in range(n)])
        assert flown.covered and flown.invalid_actions == 0 and flown.total_actions == len(flight.actions)
    main(["--sets", "dev-small"])
    mean = sum(len(f.actions) / m.free_cells for f, m in zip(flights, maps, strict=True)) / len(maps)
    fallback = sum(f.fallback_moves for f in flights)
    assert capsys.readouterr().out.split("\n")[0] == (
        f"[teacher] dev-small  24 maps: {mean:.4f} actions per free cell, {fallback} fallback moves on "
        f"{sum(f.fallback_moves > 0 for f in flights)} map(s)"
    )


def test_an_unknown_set_is_one_line_and_exit_2():
    done = subprocess.run([sys.executable, "-m", "uavswarm.planners.generalist_teacher", "--sets", "test"],
                          capture_output=True, text=True, timeout=120)  # fmt: skip
    assert done.returncode == 2
    assert done.stderr == "error: --sets: unknown set 'test' (choose from validation, dev-small, dev-large)\n"


def test_the_command_flies_a_checkpoints_greedy_policy_instead(capsys, tmp_path):
    """``--policy`` reports the greedy flights of the weights given, each counted as it replays."""
    from uavswarm.algorithms.generalist.policy import fly_policy, load_weights

    shipped = Path(__file__).parents[1] / "uavswarm" / "data" / "generalist.pt"
    net, _ = load_weights(shipped)
    maps = development_maps("small", 24)
    lengths = []
    for layout in maps:
        flight = fly_policy(net, layout)[0]
        n = len(layout.starts)
        flown = replay(layout, [flight.actions[i::n] for i in range(n)])
        assert flown.covered and flown.invalid_actions == 0
        lengths.append(flown.total_actions)
    main(["--sets", "dev-small", "--policy", str(shipped)])
    mean = sum(k / m.free_cells for k, m in zip(lengths, maps, strict=True)) / len(maps)
    assert capsys.readouterr().out.startswith(f"[policy] dev-small  24 maps: {mean:.4f} actions per free cell, ")
    missing = str(tmp_path / "no.pt")
    done = subprocess.run([sys.executable, "-m", "uavswarm.planners.generalist_teacher", "--policy", missing],
                          capture_output=True, text=True, timeout=120)  # fmt: skip
    assert done.returncode == 2 and done.stderr == f"error: policy checkpoint not found: {missing}\n"
