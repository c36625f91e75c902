"""What every protocol here shares: the dialect, addresses, addressing checks and STATUSTEXT.

The dialect is pymavlink's ``common`` (MAVLink 2): it has MAV_TYPE_AIRSHIP and every message the
protocols use. Decoded messages of ``ardupilotmega`` (a superset) work as well: the protocols look at
``get_type()`` and field names only.
"""

from __future__ import annotations

from dataclasses import dataclass

from pymavlink.dialects.v20 import common as mavlink

MAVLinkMessage = mavlink.MAVLink_message
STATUSTEXT_MAX_CHARS = 50  # STATUSTEXT.text is char[50]


@dataclass(frozen=True, slots=True)
class Address:
    """A MAVLink endpoint: system id and component id."""

    system_id: int
    component_id: int


AUTOPILOT_COMPONENT = mavlink.MAV_COMP_ID_AUTOPILOT1  # 1: QGroundControl needs component 1
DEFAULT_ADDRESS = Address(1, AUTOPILOT_COMPONENT)  # airship 1; airship k is Address(k, 1)


def sender_of(msg: MAVLinkMessage) -> Address:
    """Who sent a decoded message (from its header)."""
    return Address(msg.get_srcSystem(), msg.get_srcComponent())


def is_for(msg: MAVLinkMessage, own: Address) -> bool:
    """True if ``msg`` is addressed to ``own`` or broadcast (target 0), or carries no target."""
    system = getattr(msg, "target_system", 0)
    component = getattr(msg, "target_component", 0)
    return system in (0, own.system_id) and component in (0, own.component_id)


def statustext(severity: int, text: str) -> mavlink.MAVLink_statustext_message:
    """A STATUSTEXT, cut to MAVLink's 50 characters (ASCII; anything else becomes '?')."""
    raw = text.encode("ascii", errors="replace")[:STATUSTEXT_MAX_CHARS]
    return mavlink.MAVLink_statustext_message(severity, raw)


__all__ = [
    "AUTOPILOT_COMPONENT",
    "DEFAULT_ADDRESS",
    "STATUSTEXT_MAX_CHARS",
    "Address",
    "MAVLinkMessage",
    "is_for",
    "mavlink",
    "sender_of",
    "statustext",
]
