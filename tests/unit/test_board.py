"""The live table of ``airswarm up``: rows from real MAVLink messages, columns aligned, the link's
state from the heartbeat's age, and the children's lines printed above a table redrawn in place."""

from __future__ import annotations

import io

from airswarm.board import LINK_LOST_S, Board, Row, px4_mode_name, render
from autopilot.mavlink.messages import mavlink

M = mavlink


def _decoded(msg):
    mav = M.MAVLink(None, srcSystem=2, srcComponent=1)
    (out,) = M.MAVLink(None).parse_buffer(msg.pack(mav))
    return out


def test_px4_modes_are_named_as_ground_stations_name_them():
    assert px4_mode_name((3 << 24) | (4 << 16)) == "AUTO.LOITER"
    assert px4_mode_name((4 << 24) | (4 << 16)) == "AUTO.MISSION"
    assert px4_mode_name(6 << 16) == "OFFBOARD"


def test_a_row_takes_heartbeat_position_mission_and_battery():
    row = Row(2)
    row.take(_decoded(M.MAVLink_heartbeat_message(M.MAV_TYPE_AIRSHIP, M.MAV_AUTOPILOT_PX4,
                                                  128 | 1, (4 << 24) | (4 << 16), 4, 3)), 10.0)  # fmt: skip
    row.take(_decoded(M.MAVLink_global_position_int_message(0, -228184000, -470647000, 750000,
                                                            150250, 0, 0, 0, 0)), 10.0)  # fmt: skip
    row.take(_decoded(M.MAVLink_mission_current_message(2, 7, M.MISSION_STATE_ACTIVE, 0)), 10.0)
    row.take(_decoded(M.MAVLink_sys_status_message(0, 0, 0, 100, 48000, 300, 87, 0, 0, 0, 0, 0, 0)),
             10.0)  # fmt: skip
    header, line = render([row], now_s=10.5)
    assert line.split() == ["2", "AUTO.MISSION", "-22.818400", "-47.064700", "150.2", "m", "3/7",
                            "87%", "ok"]  # fmt: skip
    assert header.index("mode") == line.index("AUTO.MISSION")  # aligned
    row.take(_decoded(M.MAVLink_mission_current_message(7, 7, M.MISSION_STATE_COMPLETE, 0)), 11.0)
    assert render([row], 11.0)[1].split()[6] == "done"


def test_the_link_is_waiting_then_ok_then_lost():
    row = Row(1)
    assert render([row], 0.0)[1].split()[-1] == "waiting"
    row.heartbeat_wall_s = 5.0
    assert render([row], 5.0 + LINK_LOST_S - 0.1)[1].split()[-1] == "ok"
    assert render([row], 5.0 + LINK_LOST_S + 4.0)[1].split()[-2:] == ["lost", "7s"]


def test_no_mission_is_a_dash_and_a_disarmed_airship_says_so():
    row = Row(3)
    row.take(_decoded(M.MAVLink_heartbeat_message(M.MAV_TYPE_AIRSHIP, M.MAV_AUTOPILOT_PX4, 1,
                                                  (3 << 24) | (4 << 16), 3, 3)), 0.0)  # fmt: skip
    row.take(
        _decoded(M.MAVLink_mission_current_message(0, 65535, M.MISSION_STATE_NO_MISSION, 2)), 0.0
    )
    cells = render([row], 0.0)[1]
    assert "AUTO.LOITER (disarmed)" in cells and " - " in cells


def test_lines_are_printed_above_a_table_redrawn_in_place():
    out = io.StringIO()
    board = Board([Row(1), Row(2)], out=out, clock=lambda: 0.0)
    board.refresh()
    board.say("[airship 2] a line")
    board.refresh()
    text = out.getvalue()
    table = "\n".join(render([Row(1), Row(2)], 0.0)) + "\n"
    # drawn, erased (3 lines up, clear), the line, drawn; erased and drawn again
    assert (
        text == table + "\x1b[3F\x1b[J" + "[airship 2] a line\n" + table + "\x1b[3F\x1b[J" + table
    )
