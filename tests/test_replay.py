"""Replaying recorded plans reports the paper's figures and rejects inconsistent plans."""

import pytest

from uavswarm.errors import UavswarmError
from uavswarm.task.maps import make_map
from uavswarm.task.replay import replay


def test_replay_counts_actions_up_to_the_completing_one():
    layout = make_map("line", ["..."], 3)
    result = replay(layout, [[1, 1], [1], [0]])
    assert result.covered and result.coverage == 1.0
    assert result.total_actions == 4 and result.cycles == 2 and result.invalid_actions == 1


def test_replay_of_an_incomplete_plan():
    layout = make_map("line", ["...."], 1)
    result = replay(layout, [[1, 3]])
    assert not result.covered and result.coverage == 0.5 and result.total_actions == 2


def test_replay_rejects_plans_that_disagree_with_the_environment():
    layout = make_map("line", ["..."], 2)
    with pytest.raises(UavswarmError, match="acted"):
        replay(layout, [[1, 1], [1, 1]])  # UAV 0 completes in cycle 1: UAV 1 cannot act then
    with pytest.raises(UavswarmError, match="goes on after"):
        replay(make_map("l", ["..."], 1), [[1, 1, 1]])
    with pytest.raises(UavswarmError, match="2 action lists for 3"):
        replay(make_map("l", ["..."], 3), [[1], [1]])
