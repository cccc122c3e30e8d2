"""Seed blocks: which seeds are dev and which are the test block, and how --seeds reads."""

import pytest

from agent.seeds import DEV, MIXED, OUTSIDE, TEST, block_label, block_of, parse_seed_range, seed_range


@pytest.mark.parametrize("split, seed, block", [
    ("seen", 0, DEV), ("seen", 999, DEV), ("seen", 1000, OUTSIDE),
    ("unseen", 99, OUTSIDE), ("unseen", 100, DEV), ("unseen", 999, DEV), ("unseen", 1000, OUTSIDE),
    ("unseen", 9999, OUTSIDE), ("unseen", 10000, TEST), ("unseen", 123456, TEST), ("seen", 10000, OUTSIDE),
])
def test_each_seed_lies_in_the_block_the_protocol_names(split, seed, block):
    assert block_of(split, seed) == block


def test_a_range_is_labelled_by_its_block_or_as_mixed():
    assert block_label("unseen", range(10000, 10100)) == TEST
    assert block_label("unseen", range(100, 130)) == DEV
    assert block_label("unseen", range(990, 1010)) == MIXED
    assert block_label("seen", range(0, 30)) == DEV


def test_seeds_read_as_a_half_open_range_with_seed_and_episodes_as_shorthand():
    assert parse_seed_range("10000:10003") == range(10000, 10003)
    assert seed_range(None, 100, 3) == range(100, 103)
    assert seed_range("5:7", 100, 3) == range(5, 7)
    for bad in ("10", "3:3", "4:2", "-1:3", "a:b", "1:2:3"):
        with pytest.raises(ValueError, match="A:B"):
            parse_seed_range(bad)


def test_a_test_block_episode_line_shows_the_kind_of_failure_not_its_story():
    from agent.commands.evaluate import _why

    record = {"seed": 10004, "reason": "unreachable: no arm pose reaches there (IK residual 3 cm)",
              "kind": "unreachable", "failed_step": "place_on"}
    assert _why(record, "unseen", 100) == "place_on: unreachable"
    assert _why({**record, "seed": 104}, "unseen", 100) == record["reason"]
    assert _why({**record, "seed": 104}, "unseen", 11) == "unreachable"
