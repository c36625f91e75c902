"""Offboard setpoints and follow-me: decoding (type_mask, frames, refusals) and the stream's state
machine (live for OFFBOARD, loss failsafe, stale target) against hand-worked sequences. Times are
wall seconds of a clock the test holds."""

from __future__ import annotations

import math

import pytest

from autopilot.core import FlightMode, PositionSetpoint, TargetSetpoint, VelocitySetpoint
from autopilot.mavlink.command_protocol import CommandProtocol, VehicleState
from autopilot.mavlink.effects import (
    EngageFollowTarget,
    EngageOffboard,
    SetMode,
    UpdateSetpoint,
)
from autopilot.mavlink.geo import Home, deg_to_e7, ned_to_geodetic
from autopilot.mavlink.messages import mavlink
from autopilot.mavlink.offboard_protocol import (
    OffboardProtocol,
    Refusal,
    decode_follow_target,
    decode_global_int,
    decode_local_ned,
)
from autopilot.params import AutopilotParams

M = mavlink
NAN = math.nan
HOME = Home()
GCS = mavlink.MAVLink(None, srcSystem=245, srcComponent=190)
CUSTOM = M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
X, Y, Z = (M.POSITION_TARGET_TYPEMASK_X_IGNORE, M.POSITION_TARGET_TYPEMASK_Y_IGNORE,
           M.POSITION_TARGET_TYPEMASK_Z_IGNORE)  # fmt: skip
VX, VY, VZ = (M.POSITION_TARGET_TYPEMASK_VX_IGNORE, M.POSITION_TARGET_TYPEMASK_VY_IGNORE,
              M.POSITION_TARGET_TYPEMASK_VZ_IGNORE)  # fmt: skip
A = (
    M.POSITION_TARGET_TYPEMASK_AX_IGNORE
    | M.POSITION_TARGET_TYPEMASK_AY_IGNORE
    | M.POSITION_TARGET_TYPEMASK_AZ_IGNORE
)
YAW, YAW_RATE = M.POSITION_TARGET_TYPEMASK_YAW_IGNORE, M.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE
# what MAVSDK's offboard plugin sends (cpp/src/mavsdk/plugins/offboard/offboard_impl.cpp)
MAVSDK_VELOCITY_NED = X | Y | Z | A | YAW_RATE
MAVSDK_POSITION_NED = VX | VY | VZ | A | YAW_RATE
MAVSDK_VELOCITY_BODY = X | Y | Z | A | YAW
AIRBORNE = VehicleState((100.0, 50.0, -120.0), mode=FlightMode.HOLD, yaw_rad=math.pi / 2)


def wire(msg):
    """The message as it arrives: packed by a GCS, parsed by the airship."""
    return mavlink.MAVLink(None).decode(bytearray(msg.pack(GCS)))


def local(mask, x=0.0, y=0.0, z=0.0, vx=0.0, vy=0.0, vz=0.0, frame=M.MAV_FRAME_LOCAL_NED):
    return wire(M.MAVLink_set_position_target_local_ned_message(
        0, 1, 1, frame, mask, x, y, z, vx, vy, vz, 0.0, 0.0, 0.0, 0.0, 0.0))  # fmt: skip


def global_int(mask, lat=0.0, lon=0.0, alt=0.0, vx=0.0, vy=0.0, vz=0.0,
               frame=M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT):  # fmt: skip
    return wire(M.MAVLink_set_position_target_global_int_message(
        0, 1, 1, frame, mask, deg_to_e7(lat), deg_to_e7(lon), alt, vx, vy, vz, 0.0, 0.0, 0.0,
        0.0, 0.0))  # fmt: skip


def follow_target(north_m, east_m, vel=(NAN, NAN, NAN)):
    """FOLLOW_TARGET as MAVSDK's follow_me sends it: timestamp 0, est_capabilities 1 (position)."""
    lat, lon, _ = ned_to_geodetic(north_m, east_m, 0.0, HOME)
    return wire(M.MAVLink_follow_target_message(
        0, 1, deg_to_e7(lat), deg_to_e7(lon), 600.0, list(vel), [NAN] * 3, [1.0, NAN, NAN, NAN],
        [NAN] * 3, [NAN] * 3, 0))  # fmt: skip


def text_of(msg) -> str:
    """A STATUSTEXT's words (str, or bytes as constructed)."""
    text = msg.text
    return text if isinstance(text, str) else text.decode("ascii")


def approx(setpoint, abs_=1e-6):
    """A setpoint's fields for pytest.approx (NaN equal to NaN)."""
    return pytest.approx(tuple(getattr(setpoint, f) for f in setpoint.__slots__), abs=abs_,
                         nan_ok=True)  # fmt: skip


def fields(setpoint):
    return tuple(getattr(setpoint, f) for f in setpoint.__slots__)


# --- decoding -------------------------------------------------------------------------------------


def test_mavsdk_velocity_ned_is_a_ground_velocity_holding_the_height_with_a_climb_rate():
    sp = decode_local_ned(local(MAVSDK_VELOCITY_NED, vx=2.0, vy=-1.0, vz=0.0), AIRBORNE)
    assert isinstance(sp, VelocitySetpoint)
    assert fields(sp) == approx(VelocitySetpoint(2.0, -1.0, NAN, 0.0))


def test_mavsdk_position_ned_is_a_position_setpoint():
    sp = decode_local_ned(local(MAVSDK_POSITION_NED, 300.0, -40.0, -130.0), AIRBORNE)
    assert sp == PositionSetpoint(300.0, -40.0, -130.0)


def test_position_with_z_ignored_keeps_the_height():
    sp = decode_local_ned(local(MAVSDK_POSITION_NED | Z, 300.0, -40.0, NAN), AIRBORNE)
    assert fields(sp) == approx(PositionSetpoint(300.0, -40.0))


def test_velocity_with_a_height_holds_that_height_and_the_climb_rate_is_not_used():
    mask = X | Y | A | YAW | YAW_RATE  # z and vz given: the height wins
    sp = decode_local_ned(local(mask, NAN, NAN, -140.0, 1.0, 1.0, 2.0), AIRBORNE)
    assert fields(sp) == approx(VelocitySetpoint(1.0, 1.0, -140.0))


def test_velocity_without_height_or_climb_holds_the_entry_height():
    sp = decode_local_ned(local(X | Y | Z | VZ | A, vx=1.0, vy=0.5, vz=NAN), AIRBORNE)
    assert fields(sp) == approx(VelocitySetpoint(1.0, 0.5))


def test_position_and_velocity_fly_the_position():
    sp = decode_local_ned(local(A | YAW_RATE, 10.0, 20.0, -100.0, 3.0, 3.0, 0.0), AIRBORNE)
    assert sp == PositionSetpoint(10.0, 20.0, -100.0)


def test_ignored_fields_may_hold_anything():
    mask = MAVSDK_VELOCITY_NED
    sp = decode_local_ned(local(mask, NAN, math.inf, NAN, 1.0, 0.0, 0.0), AIRBORNE)
    assert isinstance(sp, VelocitySetpoint)


def test_local_offset_is_relative_to_the_airship():
    frame = M.MAV_FRAME_LOCAL_OFFSET_NED
    sp = decode_local_ned(local(MAVSDK_POSITION_NED, 10.0, -5.0, -2.0, frame=frame), AIRBORNE)
    assert sp == PositionSetpoint(110.0, 45.0, -122.0)


def test_body_offset_is_relative_and_turned_by_the_heading():
    # heading east (90 deg): 10 m forward is 10 m east, 4 m right is 4 m south
    frame = M.MAV_FRAME_BODY_OFFSET_NED
    sp = decode_local_ned(local(MAVSDK_POSITION_NED, 10.0, 4.0, 0.0, frame=frame), AIRBORNE)
    assert fields(sp) == approx(PositionSetpoint(96.0, 60.0, -120.0))


def test_body_ned_velocity_is_forward_right_as_mavsdk_set_velocity_body_sends_it():
    frame = M.MAV_FRAME_BODY_NED
    sp = decode_local_ned(local(MAVSDK_VELOCITY_BODY, vx=3.0, vy=1.0, frame=frame), AIRBORNE)
    assert fields(sp) == approx(VelocitySetpoint(-1.0, 3.0, NAN, 0.0))


def test_body_ned_positions_are_local_ned_positions():
    frame = M.MAV_FRAME_BODY_NED
    sp = decode_local_ned(local(MAVSDK_POSITION_NED, 10.0, 4.0, -50.0, frame=frame), AIRBORNE)
    assert sp == PositionSetpoint(10.0, 4.0, -50.0)


@pytest.mark.parametrize(
    "frame, alt, down",
    [
        (M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, 130.0, -130.0),
        (M.MAV_FRAME_GLOBAL_INT, 730.0, -130.0),  # AMSL, home at 600 m
        (M.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT, 130.0, -130.0),  # the ground is the home's
    ],
)
def test_global_positions_in_each_altitude_frame(frame, alt, down):
    lat, lon, _ = ned_to_geodetic(250.0, -80.0, 0.0, HOME)
    sp = decode_global_int(global_int(MAVSDK_POSITION_NED, lat, lon, alt, frame=frame), HOME)
    assert fields(sp) == approx(PositionSetpoint(250.0, -80.0, down), 0.02)


def test_global_velocity_is_ned():
    sp = decode_global_int(global_int(MAVSDK_VELOCITY_NED, vx=0.0, vy=4.0, vz=-1.0), HOME)
    assert fields(sp) == approx(VelocitySetpoint(0.0, 4.0, NAN, -1.0))


REFUSED_LOCAL = [
    ("NaN where used", local(MAVSDK_VELOCITY_NED, vx=NAN, vy=1.0)),
    ("NaN height", local(MAVSDK_POSITION_NED, 1.0, 1.0, NAN)),
    ("infinite position", local(MAVSDK_POSITION_NED, math.inf, 1.0, -10.0)),
    ("x without y", local(Y | VX | VY | VZ | A, 1.0, 0.0, -100.0)),
    ("vx without vy", local(X | Y | Z | VY | A, vx=1.0)),
    ("frame MISSION", local(MAVSDK_POSITION_NED, 1.0, 1.0, -10.0, frame=M.MAV_FRAME_MISSION)),
    ("frame GLOBAL", local(MAVSDK_POSITION_NED, 1.0, 1.0, -10.0, frame=M.MAV_FRAME_GLOBAL)),
    ("faster than 13 m/s", local(MAVSDK_VELOCITY_NED, vx=10.0, vy=9.0)),
    ("climb of 20 m/s", local(MAVSDK_VELOCITY_NED, vx=1.0, vz=-20.0)),
    ("below the ground", local(MAVSDK_POSITION_NED, 1.0, 1.0, 5.0)),
    ("above 10 km", local(MAVSDK_POSITION_NED, 1.0, 1.0, -10_001.0)),
    ("beyond 100 km", local(MAVSDK_POSITION_NED, 100_001.0, 0.0, -100.0)),
    ("accelerations only", local(X | Y | Z | VX | VY | VZ | YAW | YAW_RATE)),
    ("forces", local(X | Y | Z | M.POSITION_TARGET_TYPEMASK_FORCE_SET, vx=1.0, vy=1.0)),
    ("nothing at all", local(X | Y | Z | VX | VY | VZ | A | YAW | YAW_RATE)),
    ("height only", local(X | Y | VX | VY | VZ | A, z=-100.0)),
]


@pytest.mark.parametrize("what, msg", REFUSED_LOCAL, ids=[w for w, _ in REFUSED_LOCAL])
def test_local_setpoints_refused(what, msg):
    assert isinstance(decode_local_ned(msg, AIRBORNE), Refusal)


def test_offsets_need_a_position_and_body_axes_a_heading():
    offset = local(MAVSDK_POSITION_NED, 1.0, 1.0, 0.0, frame=M.MAV_FRAME_LOCAL_OFFSET_NED)
    assert decode_local_ned(offset, VehicleState()) == Refusal("no position yet")
    body = local(MAVSDK_VELOCITY_BODY, vx=1.0, frame=M.MAV_FRAME_BODY_NED)
    no_heading = VehicleState((0.0, 0.0, -100.0))
    assert decode_local_ned(body, no_heading) == Refusal("no heading yet")


def test_global_setpoints_refused():
    assert isinstance(decode_global_int(global_int(MAVSDK_POSITION_NED, 91.0, 0.0, 100.0), HOME),
                      Refusal)  # fmt: skip
    far = global_int(MAVSDK_POSITION_NED, 0.0, 0.0, 100.0)  # off Africa, not near home
    assert isinstance(decode_global_int(far, HOME), Refusal)
    below = global_int(
        MAVSDK_POSITION_NED, HOME.lat_deg, HOME.lon_deg, 500.0, frame=M.MAV_FRAME_GLOBAL_INT
    )
    assert isinstance(decode_global_int(below, HOME), Refusal)
    local_frame = global_int(MAVSDK_POSITION_NED, HOME.lat_deg, HOME.lon_deg, 100.0,
                             frame=M.MAV_FRAME_LOCAL_NED)  # fmt: skip
    assert decode_global_int(local_frame, HOME) == Refusal("frame 1 not supported")


def test_follow_target_as_mavsdk_sends_it_without_velocity():
    target = decode_follow_target(follow_target(300.0, -200.0), HOME)
    assert fields(target) == approx(TargetSetpoint(300.0, -200.0, 0.0, 0.0), 0.02)


def test_follow_target_velocity_is_used_when_all_of_it_is_finite():
    target = decode_follow_target(follow_target(0.0, 0.0, (1.5, -0.5, 0.0)), HOME)
    assert (target.v_north_mps, target.v_east_mps) == pytest.approx((1.5, -0.5))
    partial = decode_follow_target(follow_target(0.0, 0.0, (1.5, -0.5, NAN)), HOME)
    assert (partial.v_north_mps, partial.v_east_mps) == (0.0, 0.0)  # as PX4's estimator


def test_follow_target_refused_out_of_range():
    bad = follow_target(0.0, 0.0)
    bad.lat = -(2**31)  # MAVSDK's NaN latitude cast to int32
    assert isinstance(decode_follow_target(bad, HOME), Refusal)
    assert isinstance(decode_follow_target(follow_target(0.0, 0.0, (60.0, 0.0, 0.0)), HOME),
                      Refusal)  # fmt: skip


# --- the offboard stream, hand-worked -------------------------------------------------------------

VELOCITY = local(MAVSDK_VELOCITY_NED, vx=2.0, vy=0.0, vz=0.0)
V_SP = VelocitySetpoint(2.0, 0.0, NAN, 0.0)


def state(mode=FlightMode.HOLD, **params):
    return VehicleState((0.0, 0.0, -100.0), mode=mode, params=AutopilotParams.from_values(params),
                        yaw_rad=0.0)  # fmt: skip


def set_offboard(proto: OffboardProtocol, now_s: float, mode=FlightMode.HOLD):
    """DO_SET_MODE OFFBOARD judged as the endpoint judges it: the ACK's result and effects."""
    vehicle = VehicleState(
        (0.0, 0.0, -100.0), mode=mode, offboard_setpoint=proto.offboard_setpoint(now_s, 1.0)
    )
    msg = wire(
        M.MAVLink_command_long_message(1, 1, M.MAV_CMD_DO_SET_MODE, 0, CUSTOM, 6, 0, 0, 0, 0, 0)
    )
    out = CommandProtocol().handle(msg, now_s, vehicle)
    ack = next(m for m in out.messages if m.get_type() == "COMMAND_ACK")
    return ack.result, out.effects


def test_offboard_is_refused_without_a_stream_and_accepted_while_it_is_live():
    proto = OffboardProtocol()
    assert set_offboard(proto, 0.0)[0] == M.MAV_RESULT_TEMPORARILY_REJECTED
    # t = 0: a setpoint outside OFFBOARD is only a proof of life: nothing flies
    assert proto.handle(VELOCITY, 0.0, state()).effects == ()
    # t = 0.5: still live (PX4's 2 Hz)
    result, effects = set_offboard(proto, 0.5)
    assert result == M.MAV_RESULT_ACCEPTED
    assert fields(effects[0].setpoint) == approx(V_SP)
    assert effects[1:] == (EngageOffboard(FlightMode.VELOCITY),)
    # t = 0.51: a stream slower than 2 Hz is not live
    assert set_offboard(proto, 0.51)[0] == M.MAV_RESULT_TEMPORARILY_REJECTED


def test_loss_after_com_of_loss_t_fails_safe_to_hold_once():
    proto = OffboardProtocol()
    proto.handle(VELOCITY, 0.0, state())
    proto.engage_offboard(FlightMode.VELOCITY)  # the shell, once the mode change was applied
    flying = state(FlightMode.VELOCITY)
    assert proto.tick(0.9, flying).effects == ()
    # t = 0.95: the next setpoint is flown at once, the mode's memory kept
    (effect,) = proto.handle(local(MAVSDK_VELOCITY_NED, vx=1.0, vy=1.0), 0.95, flying).effects
    assert isinstance(effect, UpdateSetpoint) and effect.mode is FlightMode.VELOCITY
    assert fields(effect.setpoint) == approx(VelocitySetpoint(1.0, 1.0, NAN, 0.0))
    assert proto.tick(1.95, flying).effects == ()  # 1.00 s of silence: not yet
    out = proto.tick(1.96, flying)  # 1.01 s > COM_OF_LOSS_T = 1 s
    assert out.effects == (SetMode(FlightMode.HOLD),)
    (text,) = out.messages
    assert text.severity == M.MAV_SEVERITY_CRITICAL and "Offboard signal lost" in text_of(text)
    assert proto.offboard_mode is None and not proto.shows_offboard(FlightMode.VELOCITY)
    assert proto.tick(3.0, state(FlightMode.HOLD)).effects == ()  # once


def test_the_loss_timeout_is_the_parameter():
    proto = OffboardProtocol()
    proto.handle(VELOCITY, 0.0, state())
    proto.engage_offboard(FlightMode.VELOCITY)
    slow = state(FlightMode.VELOCITY, COM_OF_LOSS_T=3.0)
    assert proto.tick(2.9, slow).effects == ()
    assert proto.tick(3.1, slow).effects == (SetMode(FlightMode.HOLD),)


def test_a_mode_change_from_elsewhere_ends_offboard_without_a_failsafe():
    proto = OffboardProtocol()
    proto.handle(VELOCITY, 0.0, state())
    proto.engage_offboard(FlightMode.VELOCITY)
    assert proto.shows_offboard(FlightMode.VELOCITY)
    returning = state(FlightMode.RETURN)  # a ground station's RTL, or the geofence's
    assert proto.tick(5.0, returning).effects == () and proto.offboard_mode is None
    # and setpoints go on being a proof of life only
    assert proto.handle(VELOCITY, 6.0, returning).effects == ()


def test_in_offboard_a_position_switches_to_guided_and_the_same_position_changes_nothing():
    proto = OffboardProtocol()
    proto.handle(VELOCITY, 0.0, state())
    proto.engage_offboard(FlightMode.VELOCITY)
    go = local(MAVSDK_POSITION_NED, 300.0, 0.0, -100.0)
    out = proto.handle(go, 0.1, state(FlightMode.VELOCITY))
    assert out.effects == (SetMode(FlightMode.GUIDED, PositionSetpoint(300.0, 0.0, -100.0)),
                           EngageOffboard(FlightMode.GUIDED))  # fmt: skip
    proto.engage_offboard(FlightMode.GUIDED)
    guided = state(FlightMode.GUIDED)
    assert proto.shows_offboard(FlightMode.GUIDED)  # the heartbeat says OFFBOARD, not Hold
    assert proto.handle(go, 0.15, guided).effects == ()  # the approach goes on
    moved = proto.handle(local(MAVSDK_POSITION_NED, 310.0, 0.0, -100.0), 0.2, guided)
    assert moved.effects[0] == SetMode(FlightMode.GUIDED, PositionSetpoint(310.0, 0.0, -100.0))


def test_refused_setpoints_change_nothing_and_say_why_once_a_second():
    proto = OffboardProtocol()
    proto.handle(VELOCITY, 0.0, state())
    bad = local(MAVSDK_VELOCITY_NED, vx=NAN, vy=0.0)
    first = proto.handle(bad, 0.1, state())
    assert first.effects == () and "Offboard: velocity is not finite" in text_of(first.messages[0])
    assert proto.handle(bad, 0.5, state()).messages == ()  # within the second: quiet
    assert len(proto.handle(bad, 1.1, state()).messages) == 1
    # a refused setpoint is no proof of life: the stream from t = 0 is not live at 0.6
    assert proto.offboard_setpoint(0.6) is None


def test_setpoints_for_another_airship_are_ignored():
    proto = OffboardProtocol()
    other = wire(M.MAVLink_set_position_target_local_ned_message(
        0, 2, 1, M.MAV_FRAME_LOCAL_NED, MAVSDK_VELOCITY_NED, 0, 0, 0, 1.0, 0, 0, 0, 0, 0, 0, 0))  # fmt: skip
    proto.handle(other, 0.0, state())
    assert proto.offboard_setpoint(0.1) is None


# --- follow-me, hand-worked -----------------------------------------------------------------------


def set_follow_target(vehicle: VehicleState):
    msg = wire(
        M.MAVLink_command_long_message(1, 1, M.MAV_CMD_DO_SET_MODE, 0, CUSTOM, 4, 8, 0, 0, 0, 0)
    )
    out = CommandProtocol().handle(msg, 0.0, vehicle)
    ack = next(m for m in out.messages if m.get_type() == "COMMAND_ACK")
    return ack.result, out.effects, [m for m in out.messages if m.get_type() == "STATUSTEXT"]


def test_follow_target_mode_tracks_the_target_there_is():
    target = TargetSetpoint(300.0, 0.0, 1.0, 0.0)
    result, effects, _ = set_follow_target(VehicleState((0.0, 0.0, -100.0), follow_target=target))
    assert result == M.MAV_RESULT_ACCEPTED
    assert effects == (SetMode(FlightMode.TARGET, target), EngageFollowTarget())


def test_follow_target_mode_without_a_target_waits_where_it_is_as_px4():
    result, effects, texts = set_follow_target(VehicleState((40.0, -10.0, -100.0)))
    assert result == M.MAV_RESULT_ACCEPTED  # MAVSDK's follow_me.start() needs this
    assert effects == (
        SetMode(FlightMode.TARGET, TargetSetpoint(40.0, -10.0)),
        EngageFollowTarget(),
    )
    assert texts[0].severity == M.MAV_SEVERITY_INFO and "waiting" in text_of(texts[0])
    no_position = set_follow_target(VehicleState())
    assert no_position[0] == M.MAV_RESULT_TEMPORARILY_REJECTED


def test_follow_target_stream_moves_the_target_and_a_silent_one_stops_it():
    proto = OffboardProtocol()
    tracking = state(FlightMode.TARGET)
    # t = 0: heard before FOLLOW_TARGET mode: kept for the mode change, nothing flies
    assert proto.handle(follow_target(100.0, 0.0), 0.0, state()).effects == ()
    assert proto.follow_target(3.0) is not None and proto.follow_target(3.01) is None
    proto.engage_follow_target()
    # t = 1: every message moves the target
    (effect,) = proto.handle(follow_target(120.0, 0.0, (2.0, 0.0, 0.0)), 1.0, tracking).effects
    assert effect.mode is FlightMode.TARGET
    assert fields(effect.setpoint) == approx(TargetSetpoint(120.0, 0.0, 2.0, 0.0), 0.02)
    assert proto.tick(4.0, tracking).effects == ()  # 3.0 s: not stale yet
    out = proto.tick(4.01, tracking)  # stale: PX4 keeps the last position, stops moving it
    (effect,) = out.effects
    assert fields(effect.setpoint) == approx(TargetSetpoint(120.0, 0.0, 0.0, 0.0), 0.02)
    assert "lost" in text_of(out.messages[0])
    assert proto.tick(9.0, tracking).effects == ()  # said once
    again = proto.handle(follow_target(130.0, 0.0), 11.0, tracking)
    assert "found again" in text_of(again.messages[0]) and len(again.effects) == 1


def test_leaving_target_mode_ends_follow_me():
    proto = OffboardProtocol()
    proto.engage_follow_target()
    assert proto.handle(follow_target(10.0, 0.0), 0.0, state(FlightMode.HOLD)).effects == ()
    assert not proto.following


# --- the climb rate of a velocity setpoint, flown ------------------------------------------------


def test_a_velocity_setpoints_climb_rate_moves_the_height_and_zero_holds_it():
    from autopilot.core import Autopilot, Measurement
    from autopilot.trim import load_trim_table
    from sim_bridge.noamay import noamay_params
    from sim_bridge.world import AirshipStart, World, WorldConfig

    params = noamay_params()
    world = World(WorldConfig(starts=(AirshipStart((0.0, 0.0, -100.0), 0.0, 3.0),),
                              mean_wind_ned_mps=(0.0, 2.0, 0.0), w20_mps=0.0, seed=3))  # fmt: skip
    ap = Autopilot(params, load_trim_table(params))

    def fly(seconds: float) -> float:
        for _ in range(round(seconds / 0.1)):
            out = ap.update(Measurement.from_sensors(world.sensors(0)), 0.1)
            world.command(0, out.command.to_array())
            world.step(round(0.1 / world.dt_s))
            lead = ap.smc.gains.vz_max_mps / ap.smc.gains.lambda_z_per_s
            assert abs(out.reference.down_m - world.sensors(0).p_ned_m[2]) <= lead + 1e-6
        return float(world.sensors(0).p_ned_m[2])

    assert ap.set_mode(FlightMode.VELOCITY, VelocitySetpoint(2.0, 0.0, NAN, -1.0))  # climb 1 m/s
    start = fly(0.1)
    climbed = start - fly(40.0)
    assert 30.0 < climbed < 45.0, climbed  # about 1 m/s, less the start of the climb
    ap.update_setpoint(VelocitySetpoint(2.0, 0.0, NAN, 0.0))  # a climb rate of 0 holds the height
    level = fly(5.0)
    assert abs(fly(30.0) - level) < 3.0
