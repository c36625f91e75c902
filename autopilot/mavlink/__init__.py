"""The MAVLink interface of one airship's autopilot, as sans-I/O state machines.

Each protocol object takes decoded pymavlink messages and the present time ``now_s`` from its
caller (the endpoint's monotonic wall clock: the protocols talk to ground stations, which keep
wall time), and returns an :class:`~autopilot.mavlink.effects.Outcome`: the messages to send and
the typed effects on the autopilot. Nothing here opens a socket, starts a thread or reads a clock; the
I/O shell (UDP/TCP links, message streams, the heartbeat timer) feeds them and applies the effects.

* :mod:`~autopilot.mavlink.geo`: local NED <-> WGS-84 around the home, and MAVLink's integer units.
* :mod:`~autopilot.mavlink.mission_protocol`: the mission microservice (MISSION, FENCE, RALLY).
* :mod:`~autopilot.mavlink.param_protocol`: the parameter microservice and its JSON store.
* :mod:`~autopilot.mavlink.command_protocol`: COMMAND_LONG / COMMAND_INT / SET_MODE, PX4 modes.
* :mod:`~autopilot.mavlink.offboard_protocol`: offboard setpoints (SET_POSITION_TARGET_*), their
  stream and its loss failsafe, and follow-me (FOLLOW_TARGET).
* :mod:`~autopilot.mavlink.effects`: the effect types, ``Outcome`` and ``apply_effect``.
"""
