"""Failure injection: MAV_CMD_INJECT_FAILURE judged as PX4 judges it (SYS_FAILURE_EN, UNSUPPORTED
for what is not emulated), the failures' state, and what they do to the actuator commands."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from autopilot.failures import (
    HEALTHY,
    DataLink,
    FailureType,
    FailureUnit,
    MavResult,
    Refusal,
    inject,
)
from autopilot.mavlink.command_protocol import CommandProtocol, VehicleState
from autopilot.mavlink.effects import SetFailures
from autopilot.mavlink.messages import mavlink
from autopilot.params import AutopilotParams
from sim_bridge.noamay import N_ACTUATORS, U_ELEVATOR, U_RUDDER, U_THRUST, U_TILT

M = mavlink
MOTOR, SERVO, LINK = (
    FailureUnit.SYSTEM_MOTOR,
    FailureUnit.SYSTEM_SERVO,
    FailureUnit.SYSTEM_MAVLINK_SIGNAL,
)
OK, OFF, STUCK = FailureType.OK, FailureType.OFF, FailureType.STUCK
GCS = M.MAVLink(None, srcSystem=245, srcComponent=190)
VEHICLE = M.MAVLink(None, srcSystem=1, srcComponent=1)
ENABLED = AutopilotParams.from_values({"SYS_FAILURE_EN": 1})


def test_the_enums_are_mavlinks():
    assert MOTOR == M.FAILURE_UNIT_SYSTEM_MOTOR
    assert SERVO == M.FAILURE_UNIT_SYSTEM_SERVO
    assert LINK == M.FAILURE_UNIT_SYSTEM_MAVLINK_SIGNAL
    for t in FailureType:
        assert getattr(M, f"FAILURE_TYPE_{t.name}") == t
    assert (MavResult.DENIED, MavResult.UNSUPPORTED) == (
        M.MAV_RESULT_DENIED,
        M.MAV_RESULT_UNSUPPORTED,
    )


def test_a_thruster_off_and_back_and_all_of_them():
    two = inject(HEALTHY, MOTOR, OFF, 2, enabled=True)
    assert two.thrusters_off == {2} and two.describe() == "thruster 2 off"
    both = inject(two, MOTOR, OFF, 4, enabled=True)
    assert both.thrusters_off == {2, 4} and both.describe() == "thrusters 2, 4 off"
    assert inject(both, MOTOR, OK, 2, enabled=True).thrusters_off == {4}
    every = inject(HEALTHY, MOTOR, OFF, 0, enabled=True)
    assert every.thrusters_off == {1, 2, 3, 4}
    assert inject(every, MOTOR, OK, 0, enabled=True) == HEALTHY


def test_nothing_is_injected_until_sys_failure_en_but_a_failure_can_always_be_cleared():
    refused = inject(HEALTHY, MOTOR, OFF, 1, enabled=False)
    assert (
        refused == Refusal(MavResult.DENIED, refused.reason) and "SYS_FAILURE_EN" in refused.reason
    )
    failed = inject(HEALTHY, MOTOR, OFF, 1, enabled=True)
    assert inject(failed, MOTOR, OK, 1, enabled=False) == HEALTHY


@pytest.mark.parametrize(
    ("unit", "kind", "instance", "result"),
    [
        (FailureUnit.SYSTEM_MOTOR, FailureType.GARBAGE, 1, MavResult.UNSUPPORTED),
        (M.FAILURE_UNIT_SENSOR_GPS, OFF, 0, MavResult.UNSUPPORTED),  # not emulated
        (M.FAILURE_UNIT_SYSTEM_BATTERY, OFF, 0, MavResult.UNSUPPORTED),
        (999, OFF, 0, MavResult.UNSUPPORTED),
        (MOTOR, 99, 0, MavResult.UNSUPPORTED),
        (MOTOR, OFF, 5, MavResult.DENIED),  # a thruster it does not have
        (MOTOR, OFF, -1, MavResult.DENIED),
        (MOTOR, OFF, 1.5, MavResult.DENIED),
        (MOTOR, OFF, math.nan, MavResult.DENIED),
        (math.nan, OFF, 0, MavResult.DENIED),  # MAVSDK's unset params are NaN
        (MOTOR, math.inf, 0, MavResult.DENIED),
        (SERVO, FailureType.SLOW, 1, MavResult.UNSUPPORTED),
        (SERVO, STUCK, 3, MavResult.DENIED),
        (LINK, STUCK, 0, MavResult.UNSUPPORTED),
        (LINK, OFF, 3, MavResult.DENIED),
    ],
)
def test_what_is_not_emulated_is_unsupported_and_what_makes_no_sense_denied(
    unit, kind, instance, result
):
    refused = inject(HEALTHY, unit, kind, instance, enabled=True)
    assert isinstance(refused, Refusal) and refused.result is result and refused.reason


def test_the_kinematic_model_loses_its_propulsion_whole_and_has_no_surfaces():
    assert inject(HEALTHY, MOTOR, OFF, 0, enabled=True, kinematic=True).thrusters_off == {
        1,
        2,
        3,
        4,
    }
    one = inject(HEALTHY, MOTOR, OFF, 1, enabled=True, kinematic=True)
    assert isinstance(one, Refusal) and one.result is MavResult.UNSUPPORTED
    surface = inject(HEALTHY, SERVO, STUCK, 1, enabled=True, kinematic=True)
    assert isinstance(surface, Refusal) and surface.result is MavResult.UNSUPPORTED
    off = inject(HEALTHY, MOTOR, OFF, 0, enabled=True, kinematic=True)
    assert off.apply_kinematic((6.0, 0.05, -0.5)) == (0.0, 0.0, 0.0)
    assert HEALTHY.apply_kinematic((6.0, 0.05, -0.5)) == (6.0, 0.05, -0.5)


def test_stuck_and_off_surfaces_are_exclusive_per_surface():
    stuck = inject(HEALTHY, SERVO, STUCK, 0, enabled=True)
    assert stuck.surfaces_stuck == {1, 2} and stuck.describe() == "elevator and rudder stuck"
    rudder_off = inject(stuck, SERVO, OFF, 2, enabled=True)
    assert (rudder_off.surfaces_stuck, rudder_off.surfaces_off) == ({1}, {2})
    assert rudder_off.describe() == "rudder off; elevator stuck"
    assert inject(rudder_off, SERVO, OK, 0, enabled=True) == HEALTHY


@pytest.mark.parametrize(
    ("instance", "mavlink_off", "radio_off"),
    [
        (DataLink.ALL, True, True),
        (DataLink.GROUND, True, False),
        (DataLink.SWARM_RADIO, False, True),
    ],
)
def test_the_links_the_instances_name(instance, mavlink_off, radio_off):
    failed = inject(HEALTHY, LINK, OFF, instance, enabled=True)
    assert (failed.mavlink_off, failed.radio_off) == (mavlink_off, radio_off)
    assert inject(failed, LINK, OK, instance, enabled=True) == HEALTHY
    both = inject(HEALTHY, LINK, OFF, 0, enabled=True)
    assert inject(both, LINK, OK, 2, enabled=True) == replace(HEALTHY, mavlink_off=True)


def _command() -> np.ndarray:
    u = np.zeros(N_ACTUATORS)
    u[U_ELEVATOR], u[U_RUDDER] = 0.1, -0.2
    u[U_THRUST] = (10.0, 20.0, 30.0, 40.0)
    u[U_TILT] = (0.5, 0.6, 0.7, 0.8)
    return u


def test_a_thruster_off_gives_no_thrust_and_leaves_its_tilt_and_the_rest():
    failed = inject(HEALTHY, MOTOR, OFF, 3, enabled=True)
    u = _command()
    out = failed.apply_actuators(u, {})
    assert out[U_THRUST].tolist() == [10.0, 20.0, 0.0, 40.0]
    assert out[U_TILT].tolist() == u[U_TILT].tolist()
    assert (out[U_ELEVATOR], out[U_RUDDER]) == (0.1, -0.2)
    assert u[U_THRUST][2] == 30.0, "the controller's command is not written over"


def test_a_stuck_surface_holds_the_deflection_it_had_and_lets_go_when_cleared():
    failed = inject(HEALTHY, SERVO, STUCK, 2, enabled=True)
    held: dict[int, float] = {}
    first = failed.apply_actuators(_command(), held)
    assert first[U_RUDDER] == -0.2
    later = _command()
    later[U_RUDDER], later[U_ELEVATOR] = 0.3, -0.1
    out = failed.apply_actuators(later, held)
    assert (out[U_RUDDER], out[U_ELEVATOR]) == (-0.2, -0.1)  # the rudder held, the elevator free
    assert HEALTHY.apply_actuators(later, held)[U_RUDDER] == 0.3 and held == {}
    off = inject(HEALTHY, SERVO, OFF, 1, enabled=True)
    assert off.apply_actuators(later, {})[U_ELEVATOR] == 0.0


# --- the command ----------------------------------------------------------------------------------


def _run(unit, kind, instance, vehicle):
    msg = M.MAVLink_command_long_message(1, 1, M.MAV_CMD_INJECT_FAILURE, 0, unit, kind, instance,
                                         math.nan, math.nan, math.nan, math.nan)  # fmt: skip
    wired = M.MAVLink(None).decode(bytearray(msg.pack(GCS)))
    out = CommandProtocol().handle(wired, 0.0, vehicle)
    replies = [M.MAVLink(None).decode(bytearray(m.pack(VEHICLE))) for m in out.messages]
    (ack,) = [m for m in replies if m.get_type() == "COMMAND_ACK"]
    assert ack.command == M.MAV_CMD_INJECT_FAILURE
    return ack.result, out.effects, [m.text for m in replies if m.get_type() == "STATUSTEXT"]


def test_the_command_is_denied_with_a_reason_until_sys_failure_en():
    result, effects, texts = _run(MOTOR, OFF, 1, VehicleState())
    assert result == M.MAV_RESULT_DENIED and effects == ()
    assert texts and "SYS_FAILURE_EN" in texts[0]


def test_the_command_accepted_carries_the_new_failures_for_the_shell():
    vehicle = VehicleState(params=ENABLED)
    result, effects, texts = _run(MOTOR, OFF, 2, vehicle)
    assert result == M.MAV_RESULT_ACCEPTED and texts == []
    assert effects == (SetFailures(replace(HEALTHY, thrusters_off=frozenset({2}))),)
    failed = replace(vehicle, failures=effects[0].failures)
    _, effects, _ = _run(MOTOR, OFF, 3, failed)  # from the state the shell holds
    assert effects[0].failures.thrusters_off == {2, 3}
    result, effects, texts = _run(M.FAILURE_UNIT_SENSOR_GPS, OFF, 0, vehicle)
    assert result == M.MAV_RESULT_UNSUPPORTED and effects == () and texts


def test_the_kinematic_airship_says_it_has_no_single_thruster():
    vehicle = VehicleState(params=ENABLED, kinematic=True)
    result, _, texts = _run(MOTOR, OFF, 2, vehicle)
    assert result == M.MAV_RESULT_UNSUPPORTED and "kinematic" in texts[0]


def test_a_schedule_gives_its_failures_in_time_order_and_skips_what_cannot_be():
    from autopilot.failures import FailureSchedule, TimedFailure

    schedule = FailureSchedule(
        [
            TimedFailure(50.0, MOTOR, OK, 2),
            TimedFailure(10.0, MOTOR, OFF, 2),
            TimedFailure(20.0, SERVO, STUCK, 1),  # a kinematic airship has no surfaces: skipped
        ]
    )
    assert schedule
    now = schedule.due(5.0, HEALTHY, kinematic=False)
    assert now == HEALTHY
    now = schedule.due(20.0, now)
    assert now.thrusters_off == {2} and now.surfaces_stuck == {1}
    assert schedule.due(60.0, now).thrusters_off == frozenset()
    assert not schedule
    kinematic = FailureSchedule([TimedFailure(0.0, SERVO, STUCK, 1)])
    assert kinematic.due(1.0, HEALTHY, kinematic=True) == HEALTHY
