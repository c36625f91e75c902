"""``airswarm sites``' pure parts: how the fleet is split over the sites, and what it refuses."""

from __future__ import annotations

import pytest

from airswarm.cli import build_parser
from airswarm.sites import SitesError, _Sites, site_name, split


@pytest.mark.parametrize(("n", "sites", "sizes"), [(100, 3, [34, 33, 33]), (9, 3, [3, 3, 3]),
                                                   (7, 3, [3, 2, 2]), (3, 3, [1, 1, 1]),
                                                   (5, 1, [5])])  # fmt: skip
def test_the_fleet_is_split_in_contiguous_blocks_the_first_sites_larger(n, sites, sizes):
    blocks = split(n, sites)
    assert [len(b) for b in blocks] == sizes
    assert [k for b in blocks for k in b] == list(range(1, n + 1))  # every airship, once, in order


def test_sites_are_named_by_letter():
    assert [site_name(i) for i in (1, 2, 3, 26, 27)] == ["A", "B", "C", "Z", "S27"]


@pytest.mark.parametrize(
    ("argv", "says"),
    [(["--airships", "2", "--sites", "3"], "cannot fill"),
     (["--airships", "300", "--sites", "3"], "at most 255"),
     (["--net", "10.79.1"], "first two numbers"),
     (["--plan", "no/such.plan"], "no plan")],
)  # fmt: skip
def test_what_cannot_fly_is_refused_in_one_line_before_anything_starts(argv, says, tmp_path):
    args = build_parser().parse_args(["sites", "--state-dir", str(tmp_path), *argv])
    with pytest.raises(SitesError, match=says):
        _Sites(args)._check()
