"""A training run writes the animations of its best and greedy flights; the report links them."""

import imageio.v3 as iio

from uavswarm.algorithms.paper.algorithm import PaperAlgorithm
from uavswarm.analysis.markdown import animation_lines
from uavswarm.analysis.sweep import scan
from uavswarm.export.animation import frames
from uavswarm.export.flights import read_flight
from uavswarm.rl.experiment import train
from uavswarm.train import write_animations

from conftest import make_config


def test_a_run_writes_its_best_flight_and_the_report_links_it(tmp_path):
    out = tmp_path / "sweep" / "run"
    cfg = make_config("map=5x5", "uavs=2", "episodes=3", "max_cycles=200", "seeds=[0,1]")
    results = train(cfg, out, PaperAlgorithm)
    run = next(r for r in results["runs"] if r["best"])  # this budget covers the map
    cycles = run["episodes"][run["best"]["episode"]]["cycles"]
    covering_eval = any(r["eval"]["covered"] for r in results["runs"])
    written = write_animations(out, results)
    assert written == ["best.gif", *(["greedy.gif"] if covering_eval else [])]
    shown = iio.imread(out / "best.gif", index=None)
    expected = frames(read_flight(out / "results.json", "best", run["seed"])[1])
    assert len(expected) == cycles + 1  # the starts, then one frame per cycle
    assert 1 < shown.shape[0] <= cycles + 1  # the GIF merges frames where nothing changed
    assert (shown[-1][..., :3] == expected[-1][..., :3]).all()  # ends on the covered map
    lines = animation_lines(tmp_path / "sweep", scan(tmp_path / "sweep"))
    assert lines == ["- 5x5_2uav_local_proposed: [best training episode](run/best.gif)"]
