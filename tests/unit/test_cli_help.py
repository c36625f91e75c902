"""Every option of every command says what it is: a line of help, with its unit and default."""

from __future__ import annotations

import argparse
import re

import pytest

from airswarm import cli, live


def _options(parser: argparse.ArgumentParser, path: str):
    for action in parser._actions:  # argparse has no public walk over a parser's options
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield from _options(sub, f"{path} {name}")
        elif action.dest != "help":
            yield path, action


ALL = [
    *_options(cli.build_parser(), "airswarm"),
    *_options(live.build_parser(), "python -m airswarm.live"),
]


@pytest.mark.parametrize(("command", "action"), ALL, ids=[f"{c} {a.dest}" for c, a in ALL])
def test_every_option_has_a_line_of_help(command, action):
    assert action.help and len(action.help) > 10, (
        f"{command} {action.option_strings or action.dest}"
    )


def test_a_negative_home_reaches_the_autopilot_as_written():
    argv = live.autopilot_argv(
        sysid=2, connect="tcp/127.0.0.1:7447", home=(-22.8184, -47.0647, 600.0)
    )
    args = live.build_parser().parse_args(["autopilot", *argv])
    assert args.home == (-22.8184, -47.0647, 600.0)
    joined = live.join_negative_values(["up", "--home", "-34.9,-56.16,30", "--airships", "2"])
    assert joined == ["up", "--home=-34.9,-56.16,30", "--airships", "2"]
    up = cli.build_parser().parse_args(joined)
    assert up.home == (-34.9, -56.16, 30.0)


def test_an_option_the_autopilot_does_not_have_is_refused_not_passed_on():
    with pytest.raises(SystemExit):
        live.autopilot_argv(sysid=1, no_such_option=3)


@pytest.mark.parametrize(
    ("text", "reason"),
    [("89.5,0,0", "Home.lat_deg: 89.5 is outside [-89, 89] deg"),
     ("0,0,9500", "Home.alt_amsl_m: 9500 is outside [-400, 9000] m"),
     ("0,nan,0", "Home.lon_deg: expected a finite number, got nan")],
)  # fmt: skip
def test_a_home_out_of_the_homes_bounds_is_refused_with_the_reason(text, reason):
    with pytest.raises(argparse.ArgumentTypeError, match=re.escape(reason)):
        live.parse_home(text)
