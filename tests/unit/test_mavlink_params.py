"""The parameter microservice: the whole list with indices and count, reads, sets that apply and
echo, refusals that keep the old value, and a store that survives a restart."""

from __future__ import annotations

import json
import logging

import pytest

from autopilot.core import Autopilot
from autopilot.mavlink.effects import SetParams, apply_effect
from autopilot.mavlink.messages import mavlink
from autopilot.mavlink.param_protocol import (
    PARAM_ID_CHARS,
    ParamProtocol,
    ParamStore,
    param_id_bytes,
)
from autopilot.params import PARAM_DEFS, AutopilotParams
from autopilot.trim import load_trim_table
from sim_bridge.noamay import noamay_params

GCS = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
VEHICLE = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
NAMES = list(PARAM_DEFS)


def wire(msg):
    return mavlink.MAVLink(None).decode(bytearray(msg.pack(GCS)))


def received(outcome):
    return [mavlink.MAVLink(None).decode(bytearray(m.pack(VEHICLE))) for m in outcome.messages]


def param_set(name, value, target=(1, 1)):
    return mavlink.MAVLink_param_set_message(
        *target, name.encode(), value, mavlink.MAV_PARAM_TYPE_REAL32
    )


def read(name="", index=-1):
    return mavlink.MAVLink_param_request_read_message(1, 1, name.encode(), index)


@pytest.fixture
def proto():
    return ParamProtocol(ParamStore())


def test_request_list_sends_every_parameter_with_index_and_count(proto):
    request = mavlink.MAVLink_param_request_list_message(1, 0)  # QGroundControl: component 0
    values = received(proto.handle(wire(request), 0.0))
    assert len(values) == len(PARAM_DEFS) > 0
    assert [v.param_index for v in values] == list(range(len(PARAM_DEFS)))
    assert {v.param_count for v in values} == {len(PARAM_DEFS)}
    assert [v.param_id for v in values] == NAMES
    assert {v.param_type for v in values} == {mavlink.MAV_PARAM_TYPE_REAL32}
    for v in values:
        assert v.param_value == pytest.approx(PARAM_DEFS[v.param_id].default, rel=1e-6)


def test_names_are_nul_padded_to_16_characters():
    assert param_id_bytes("RTL_ALT") == b"RTL_ALT" + b"\0" * 9
    assert len(param_id_bytes("SMC_K_THETA")) == PARAM_ID_CHARS
    assert param_id_bytes("A" * 16) == b"A" * 16  # exactly 16: no terminator, as MAVLink allows
    with pytest.raises(ValueError):
        param_id_bytes("A" * 17)


def test_read_by_name_and_by_index(proto):
    (by_name,) = received(proto.handle(wire(read("GDN_HOVER_RAD")), 0.0))
    index = NAMES.index("GDN_HOVER_RAD")
    assert (by_name.param_id, by_name.param_index, by_name.param_value) == (
        "GDN_HOVER_RAD",
        index,
        20.0,
    )
    (by_index,) = received(proto.handle(wire(read("ignored", index=0)), 0.0))
    assert (by_index.param_id, by_index.param_index) == (NAMES[0], 0)  # the index wins


def test_read_of_an_unknown_parameter_gets_no_reply(proto):
    assert proto.handle(wire(read("COM_RC_IN_MODE")), 0.0).messages == ()
    assert proto.handle(wire(read(index=len(NAMES))), 0.0).messages == ()


def test_set_applies_and_echoes_the_new_value(proto):
    out = proto.handle(wire(param_set("RTL_ALT", 150.0)), 0.0)
    (echo,) = received(out)
    assert (echo.param_id, echo.param_value, echo.param_index) == (
        "RTL_ALT",
        150.0,
        NAMES.index("RTL_ALT"),
    )
    (effect,) = out.effects
    assert isinstance(effect, SetParams) and effect.params["RTL_ALT"] == 150.0
    assert proto.store["RTL_ALT"] == 150.0


def test_set_of_the_present_value_echoes_without_an_effect(proto):
    out = proto.handle(wire(param_set("RTL_ALT", 100.0)), 0.0)
    assert received(out)[0].param_value == 100.0 and out.effects == ()


@pytest.mark.parametrize("value", [5000.0, 1.0, float("nan"), float("inf")])
def test_set_out_of_range_echoes_the_old_value_and_says_why(proto, value):
    out = proto.handle(wire(param_set("RTL_ALT", value)), 0.0)
    echo, text, error = received(out)
    assert (echo.get_type(), echo.param_id, echo.param_value) == ("PARAM_VALUE", "RTL_ALT", 100.0)
    assert text.get_type() == "STATUSTEXT" and text.severity == mavlink.MAV_SEVERITY_WARNING
    assert (error.get_type(), error.param_id, error.param_index, error.error) == (
        "PARAM_ERROR",
        "RTL_ALT",
        NAMES.index("RTL_ALT"),
        mavlink.MAV_PARAM_ERROR_VALUE_OUT_OF_RANGE,
    )
    assert (error.target_system, error.target_component) == (255, 190)  # to the GCS that set it
    assert text.text.startswith("RTL_ALT:") and len(text.text) <= 50
    assert out.effects == () and proto.store["RTL_ALT"] == 100.0


def test_set_out_of_range_names_the_bounds(proto):
    (_, text, _) = received(proto.handle(wire(param_set("RTL_ALT", 5000.0)), 0.0))
    assert text.text == "RTL_ALT: 5000 not in [5, 1000]"


def test_set_of_an_unknown_name_is_ignored_with_a_statustext(proto):
    out = proto.handle(wire(param_set("NOT_A_PARAM", 1.0)), 0.0)
    text, error = received(out)
    assert text.get_type() == "STATUSTEXT" and "NOT_A_PARAM" in text.text
    assert (error.get_type(), error.param_index, error.error) == (
        "PARAM_ERROR",
        -1,
        mavlink.MAV_PARAM_ERROR_DOES_NOT_EXIST,
    )
    assert out.effects == ()


def test_messages_for_another_system_are_ignored(proto):
    assert proto.handle(wire(param_set("RTL_ALT", 150.0, target=(2, 1))), 0.0).messages == ()
    assert proto.handle(wire(param_set("RTL_ALT", 150.0, target=(1, 5))), 0.0).messages == ()
    assert proto.store["RTL_ALT"] == 100.0


def test_set_params_reaches_the_autopilot(proto):
    P = noamay_params()
    autopilot = Autopilot(P, load_trim_table(P))
    out = proto.handle(wire(param_set("SMC_K_U", 0.8)), 0.0)
    assert apply_effect(autopilot, out.effects[0])
    assert (
        autopilot.params["SMC_K_U"]
        == pytest.approx(0.8)
        == pytest.approx(autopilot.smc.gains.k_u_per_s)
    )


# --- persistence ----------------------------------------------------------------------------------


def test_values_survive_a_new_store(tmp_path):
    path = tmp_path / "params.json"
    proto = ParamProtocol(ParamStore())
    proto.handle(wire(param_set("RTL_ALT", 150.0)), 0.0)
    proto.handle(wire(param_set("GDN_CRUISE_SPD", 7.5)), 0.0)
    proto.store.save(path)
    restarted = ParamStore.load(path)
    assert restarted["RTL_ALT"] == 150.0 and restarted["GDN_CRUISE_SPD"] == 7.5
    assert restarted.params == proto.store.params
    saved = json.loads(path.read_text())
    assert saved["values"] == {"GDN_CRUISE_SPD": 7.5, "RTL_ALT": 150.0}  # only what differs
    assert [p.name for p in tmp_path.iterdir()] == ["params.json"]  # no temp file left


def test_save_replaces_the_old_file(tmp_path):
    path = tmp_path / "params.json"
    store = ParamStore()
    store.set("TKO_ALT", 30.0)
    store.save(path)
    store.set("TKO_ALT", 40.0)
    store.save(path)
    assert ParamStore.load(path)["TKO_ALT"] == 40.0


def test_missing_file_gives_the_defaults(tmp_path):
    assert ParamStore.load(tmp_path / "none.json").params == AutopilotParams.defaults()


@pytest.mark.parametrize(
    "content",
    ["{not json", "[1, 2]", '{"format": "other", "values": {}}', '{"format": "airswarm-params"}'],
)
def test_bad_file_gives_the_defaults_and_a_logged_reason(tmp_path, caplog, content):
    path = tmp_path / "params.json"
    path.write_text(content)
    with caplog.at_level(logging.WARNING, logger="autopilot.mavlink.param_protocol"):
        store = ParamStore.load(path)
    assert store.params == AutopilotParams.defaults()
    assert caplog.records and str(path) in caplog.records[0].getMessage()


def test_bad_entries_are_skipped_and_the_rest_kept(tmp_path, caplog):
    path = tmp_path / "params.json"
    values = {"RTL_ALT": 5000.0, "NOT_A_PARAM": 1.0, "TKO_ALT": 30.0, "LND_SPEED": "fast"}
    path.write_text(json.dumps({"format": "airswarm-params", "version": 1, "values": values}))
    with caplog.at_level(logging.WARNING, logger="autopilot.mavlink.param_protocol"):
        store = ParamStore.load(path)
    assert store["TKO_ALT"] == 30.0
    assert store["RTL_ALT"] == PARAM_DEFS["RTL_ALT"].default
    assert store["LND_SPEED"] == PARAM_DEFS["LND_SPEED"].default
    skipped = " ".join(r.getMessage() for r in caplog.records)
    assert all(name in skipped for name in ("RTL_ALT", "NOT_A_PARAM", "LND_SPEED"))
