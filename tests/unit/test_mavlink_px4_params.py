"""PX4's parameter names: aliases that read and write one tunable, fixed values that refuse every
write with PARAM_ERROR, and the values QGroundControl's PX4 plugin needs to call the vehicle set up."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from autopilot.mavlink.effects import SetParams
from autopilot.mavlink.messages import mavlink
from autopilot.mavlink.param_protocol import ParamProtocol, ParamStore
from autopilot.mavlink.telemetry import Battery
from autopilot.params import (
    PARAM_DEFS,
    PX4_ALIASES,
    PX4_FIXED,
    FixedParam,
    ParamAlias,
    px4_parameter_table_markdown,
)

GCS = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
VEHICLE = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
FIXED = {f.name: f.value for f in PX4_FIXED}


def wire(msg):
    return mavlink.MAVLink(None).decode(bytearray(msg.pack(GCS)))


def received(outcome):
    return [mavlink.MAVLink(None).decode(bytearray(m.pack(VEHICLE))) for m in outcome.messages]


def param_set(name, value):
    return mavlink.MAVLink_param_set_message(
        1, 1, name.encode(), value, mavlink.MAV_PARAM_TYPE_REAL32
    )


def read(name):
    return mavlink.MAVLink_param_request_read_message(1, 1, name.encode(), -1)


@pytest.fixture
def proto():
    return ParamProtocol(ParamStore(), aliases=PX4_ALIASES, fixed=PX4_FIXED)


def listed(proto):
    request = mavlink.MAVLink_param_request_list_message(1, 0)
    return {v.param_id: v for v in received(proto.handle(wire(request), 0.0))}


def test_the_list_serves_the_schema_then_the_px4_names(proto):
    values = received(proto.handle(wire(mavlink.MAVLink_param_request_list_message(1, 1)), 0.0))
    names = [v.param_id for v in values]
    assert names == [*PARAM_DEFS, *(a.name for a in PX4_ALIASES), *(f.name for f in PX4_FIXED)]
    assert [v.param_index for v in values] == list(range(len(names)))
    assert {v.param_count for v in values} == {len(names)}


def test_aliases_read_their_tunable(proto):
    for a in PX4_ALIASES:
        (v,) = received(proto.handle(wire(read(a.name)), 0.0))
        assert v.param_value == pytest.approx(PARAM_DEFS[a.target].default)
    (takeoff,) = received(proto.handle(wire(read("MIS_TAKEOFF_ALT")), 0.0))
    assert (
        takeoff.param_value == 50.0
    )  # TKO_ALT's default: what MAVSDK's get_takeoff_altitude reads


def test_writing_an_alias_writes_the_tunable_and_announces_both_names(proto, tmp_path):
    out = proto.handle(wire(param_set("MIS_TAKEOFF_ALT", 165.0)), 0.0)
    echo, twin = received(out)
    assert (echo.param_id, echo.param_value) == ("MIS_TAKEOFF_ALT", 165.0)  # the echo comes first
    assert (twin.param_id, twin.param_value) == ("TKO_ALT", 165.0)
    (effect,) = out.effects
    assert isinstance(effect, SetParams) and effect.params["TKO_ALT"] == 165.0
    out = proto.handle(wire(param_set("TKO_ALT", 60.0)), 0.0)
    assert [(v.param_id, v.param_value) for v in received(out)] == [
        ("TKO_ALT", 60.0),
        ("MIS_TAKEOFF_ALT", 60.0),
    ]
    path = tmp_path / "params.json"
    proto.store.save(path)
    assert json.loads(path.read_text())["values"] == {"TKO_ALT": 60.0}  # one value is saved
    assert ParamStore.load(path)["TKO_ALT"] == 60.0


def test_an_alias_has_its_tunables_bounds(proto):
    out = proto.handle(wire(param_set("MIS_TAKEOFF_ALT", 5000.0)), 0.0)
    echo, text, error = received(out)
    assert (echo.param_id, echo.param_value) == ("MIS_TAKEOFF_ALT", 50.0)  # unchanged
    assert text.text == "MIS_TAKEOFF_ALT: 5000 not in [2, 1000]"
    assert (error.param_id, error.error) == (
        "MIS_TAKEOFF_ALT",
        mavlink.MAV_PARAM_ERROR_VALUE_OUT_OF_RANGE,
    )
    assert out.effects == () and proto.store["TKO_ALT"] == 50.0


@pytest.mark.parametrize("name", [f.name for f in PX4_FIXED])
def test_fixed_values_refuse_every_write_with_param_error(proto, name):
    index = proto.names.index(name)
    out = proto.handle(wire(param_set(name, FIXED[name] + 1.0)), 0.0)
    echo, text, error = received(out)
    assert (echo.param_id, echo.param_index) == (name, index)
    assert echo.param_value == pytest.approx(FIXED[name])
    assert text.get_type() == "STATUSTEXT" and "read-only" in text.text
    assert (error.get_type(), error.param_id, error.param_index, error.error) == (
        "PARAM_ERROR",
        name,
        index,
        mavlink.MAV_PARAM_ERROR_READ_ONLY,
    )
    assert (error.target_system, error.target_component) == (255, 190)
    assert out.effects == ()


def test_gf_action_4_flight_termination_is_refused(proto):
    out = proto.handle(wire(param_set("GF_ACTION", 4.0)), 0.0)
    echo, text, error = received(out)
    assert echo.param_value == 2.0 and text.text == "GF_ACTION: 4 is not one of 0, 1, 2, 3, 5"
    assert error.error == mavlink.MAV_PARAM_ERROR_VALUE_OUT_OF_RANGE
    (echo,) = received(proto.handle(wire(param_set("GF_ACTION", 3.0)), 0.0))
    assert echo.param_value == 3.0


def test_without_the_px4_names_none_is_served():
    plain = ParamProtocol(ParamStore())
    assert len(plain) == len(PARAM_DEFS)
    assert plain.handle(wire(read("MIS_TAKEOFF_ALT")), 0.0).messages == ()


def test_names_served_twice_or_aliases_of_nothing_are_refused():
    with pytest.raises(ValueError):
        ParamProtocol(ParamStore(), aliases=(ParamAlias("TKO_ALT", "TKO_ALT", ""),))
    with pytest.raises(ValueError):
        ParamProtocol(ParamStore(), aliases=(ParamAlias("X_ALT", "NOT_A_PARAM", ""),))
    with pytest.raises(ValueError):
        ParamProtocol(ParamStore(), fixed=(FixedParam("RTL_ALT", 1.0, "", ""),))


def test_fixed_values_are_exact_in_real32():
    for f in PX4_FIXED:
        if float(f.value).is_integer():
            assert float(np.float32(f.value)) == f.value, f.name  # device ids survive REAL32


def test_battery_values_are_the_telemetry_pack():
    battery = Battery()
    cells = FIXED["BAT_N_CELLS"]
    assert cells * FIXED["BAT_V_CHARGED"] == pytest.approx(battery.voltage_v)  # full
    battery.energy_wh = 0.0
    assert cells * FIXED["BAT_V_EMPTY"] == pytest.approx(battery.voltage_v)  # empty


def test_qgroundcontrol_px4_plugin_finds_the_vehicle_set_up(proto):
    """The setup checks of QGroundControl's PX4 plugin, over the served values (an airship is
    checked as a fixed wing: airspeed calibration, by the rule of firmware before 1.15, and after)."""
    v = {name: m.param_value for name, m in listed(proto).items()}
    assert v["SYS_AUTOSTART"] != 0  # airframe
    assert v["CAL_GYRO0_ID"] != 0 and v["CAL_ACC0_ID"] != 0  # sensors
    assert not v["SYS_HAS_MAG"] or v["CAL_MAG0_ID"] != 0
    old_rule_ok = v["FW_ARSP_MODE"] or v["CBRK_AIRSPD_CHK"] == 162128 or v["SENS_DPRES_OFF"] != 0
    new_rule_ok = not v["SYS_HAS_NUM_ASPD"] or v["SENS_DPRES_OFF"] != 0
    assert old_rule_ok and new_rule_ok
    assert v["COM_RC_IN_MODE"] == 1  # no radio to calibrate
    assert v["BAT_V_CHARGED"] != 0 and v["BAT_V_EMPTY"] != 0 and v["BAT_N_CELLS"] != 0  # power
    assert not v["SYS_HITL"]
    assert v["GF_MAX_HOR_DIST"] >= 0 and "GF_ACTION" in v and "GF_MAX_VER_DIST" in v  # geofence
    assert v["FW_AIRSPD_MIN"] < v["FW_AIRSPD_TRIM"] < v["FW_AIRSPD_MAX"]


def test_the_documented_px4_table_is_current():
    doc = (Path(__file__).resolve().parents[2] / "docs" / "parameters.md").read_text()
    assert px4_parameter_table_markdown() in doc, "regenerate with: python -m autopilot.params"
