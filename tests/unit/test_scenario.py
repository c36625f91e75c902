"""Scenario files: good ones load, broken ones get one line naming the field and the reason."""

from __future__ import annotations

import math
import tomllib
from pathlib import Path

import pytest

from airswarm.params_file import load_params_file
from airswarm.scenario import ScenarioError, load_scenario
from autopilot.mavlink.geo import Home
from sim_bridge.world import AirshipModel

ROOT = Path(__file__).resolve().parents[2]
GOOD = """
[scenario]
name = "t"
duration_s = 10.0

[wind]
speed_mps = 3.0
from_deg = 270.0
turbulence = "light"

[[airship]]
north_m = 1.0
  [[airship.command]]
  thrust_n = [1.0, 2.0, 3.0, 4.0]
  tilt_deg = 90.0
"""


def _write(tmp_path, text):
    path = tmp_path / "s.toml"
    path.write_text(text)
    return path


# scenarios/tuned/ holds parameter files (docs/tuning.md), not scenarios.
TUNED = ROOT / "scenarios" / "tuned"


@pytest.mark.parametrize(
    "path",
    sorted(p for p in (ROOT / "scenarios").glob("**/*.toml") if TUNED not in p.parents),
    ids=lambda p: p.name,
)
def test_every_shipped_scenario_loads(path):
    s = load_scenario(path)
    assert s.airships and s.duration_s > 0


@pytest.mark.parametrize("path", sorted(TUNED.glob("*.toml")), ids=lambda p: p.name)
def test_every_shipped_parameter_file_loads_and_names_the_scenario_it_was_tuned_on(path):
    assert load_params_file(path)
    for scenario in tomllib.loads(path.read_text())["tune"]["scenarios"]:
        assert (ROOT / scenario).is_file()


def test_a_good_file_loads_with_units_converted(tmp_path):
    s = load_scenario(_write(tmp_path, GOOD))
    assert s.model is AirshipModel.SIX_DOF
    assert s.mean_wind_ned_mps == pytest.approx((0.0, 3.0, 0.0))  # from the west blows east
    assert s.w20_mps == pytest.approx(15 * 1852 / 3600)
    (cmd,) = s.airships[0].commands
    assert cmd.u[2:6] == (1.0, 2.0, 3.0, 4.0) and cmd.u[6] == pytest.approx(math.pi / 2)
    assert s.airships[0].start.p_ned_m == (1.0, 0.0, -100.0)


def test_turbulence_from_the_mean_wind_takes_w20_down_the_log_profile(tmp_path):
    text = GOOD.replace('turbulence = "light"', 'turbulence = "mean_wind"')
    s = load_scenario(_write(tmp_path, text.replace("[[airship]]", "[[airship]]\nalt_m = 150.0")))
    # 3 m/s at the airship's 150 m over open ground (z0 = 0.03 m): 3 ln(203.2) / ln(5000)
    assert s.wind_height_m == 150.0
    assert s.w20_mps == pytest.approx(1.871811, rel=1e-6)
    assert s.turbulence_label.startswith("mean_wind (W20 = 1.87 m/s from 3 m/s at 150 m")
    # the old level stays reachable, named as such, and so does the derived one from a preset
    moderate = s.with_turbulence("moderate")
    assert moderate.w20_mps == pytest.approx(30 * 1852 / 3600)
    assert moderate.turbulence_label == "moderate (W20 = 15.4 m/s, MIL-F-8785C preset)"
    assert moderate.with_turbulence("mean_wind").w20_mps == s.w20_mps
    with pytest.raises(ValueError, match="turbulence must be one of"):
        s.with_turbulence("gale")
    rough = load_scenario(_write(tmp_path, text.replace(
        "[wind]", "[wind]\nheight_m = 150.0\nroughness_m = 0.3")))  # fmt: skip
    assert rough.w20_mps == pytest.approx(3 * math.log(6.096 / 0.3) / math.log(500.0), rel=1e-9)


def test_paper_turbulence_levels_are_the_scenarios():
    from airswarm.paper import TURBULENCE_LEVELS
    from airswarm.scenario import TURBULENCE_CHOICES

    assert tuple(c for c in TURBULENCE_CHOICES if c != "none") == TURBULENCE_LEVELS


BROKEN = [
    ("duration_s = 10.0", "duration_s = -1.0", "scenario.duration_s: -1 is outside [0.1, 86400] s"),
    ('name = "t"', "", "scenario.name: missing"),
    (
        'turbulence = "light"',
        'turbulence = "gale"',
        "wind.turbulence: expected one of none, mean_wind, light, moderate, severe",
    ),
    (
        "thrust_n = [1.0, 2.0, 3.0, 4.0]",
        "thrust_n = [1.0, 2.0, 3.0]",
        "airship[0].command[0].thrust_n: expected 4 numbers, got 3",
    ),
    (
        "thrust_n = [1.0, 2.0, 3.0, 4.0]",
        "thrust_n = [1.0, 2.0, 3.0, 40.0]",
        "airship[0].command[0].thrust_n[3]: 40 is outside [0, 30] N",
    ),
    ("north_m = 1.0", 'north_m = "one"', "airship[0].north_m: expected a number"),
    ("north_m = 1.0", "nort_m = 1.0", "airship[0].nort_m: unknown field"),
    ("speed_mps = 3.0", "speed_mps = nan", "wind.speed_mps: expected a finite number"),
    ("[scenario]", "[scenari]", ".scenari: unknown field"),
    ("[[airship]]\nnorth_m = 1.0", "[[airshi]]\nnorth_m = 1.0", ".airshi: unknown field"),
]


@pytest.mark.parametrize(
    ("old", "new", "message"), BROKEN, ids=[b[2].split(":")[0] for b in BROKEN]
)
def test_a_broken_file_gets_one_line_naming_the_field_and_the_reason(tmp_path, old, new, message):
    assert old in GOOD
    path = _write(tmp_path, GOOD.replace(old, new, 1))
    with pytest.raises(ScenarioError) as e:
        load_scenario(path)
    text = str(e.value)
    assert "\n" not in text
    assert text.startswith(str(path)) and message in text


def test_no_airship_is_an_error(tmp_path):
    with pytest.raises(ScenarioError, match="airship: at least one"):
        load_scenario(_write(tmp_path, '[scenario]\nname = "x"\nduration_s = 1.0\n'))


def test_commands_out_of_time_order_are_an_error(tmp_path):
    text = GOOD + "  [[airship.command]]\n  t_s = 0.0\n"
    with pytest.raises(
        ScenarioError, match=r"command\[1\]\.t_s: commands must be in increasing time"
    ):
        load_scenario(_write(tmp_path, text))


def test_invalid_toml_and_missing_files_get_one_line(tmp_path):
    with pytest.raises(ScenarioError, match="not valid TOML"):
        load_scenario(_write(tmp_path, "[scenario\n"))
    with pytest.raises(ScenarioError, match="cannot read"):
        load_scenario(tmp_path / "nope.toml")


def test_target_legs_are_checked(tmp_path):
    text = GOOD + '[[target]]\n  [[target.leg]]\n  kind = "zigzag"\n  duration_s = 1.0\n'
    with pytest.raises(
        ScenarioError, match=r"target\[0\]\.leg\[0\]\.kind: expected one of straight"
    ):
        load_scenario(_write(tmp_path, text))
    text = (
        GOOD
        + '[[target]]\n  [[target.leg]]\n  kind = "straight"\n  duration_s = 1.0\n  speed_mps = 1.0\n'
    )
    with pytest.raises(ScenarioError, match=r"target\[0\]\.leg\[0\]\.heading_deg: missing"):
        load_scenario(_write(tmp_path, text))


def test_the_home_is_the_charts_home_with_its_bounds(tmp_path):
    # one Home (autopilot/mavlink/geo.py): what a scenario loads is what the MAVLink endpoint charts
    s = load_scenario(_write(tmp_path, GOOD + "[home]\nlat_deg = -34.9\nalt_amsl_m = 30.0\n"))
    assert s.home == Home(-34.9, Home().lon_deg, 30.0)
    # a latitude the chart cannot take is refused at load, not when a live autopilot starts
    with pytest.raises(ScenarioError, match=r"home\.lat_deg: 89\.5 is outside \[-89, 89\] deg$"):
        load_scenario(_write(tmp_path, GOOD + "[home]\nlat_deg = 89.5\n"))
