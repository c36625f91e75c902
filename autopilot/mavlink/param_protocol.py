"""The MAVLink parameter microservice (https://mavlink.io/en/services/parameter.html), sans I/O.

Built on autopilot/params.py: ``PARAM_DEFS`` is the list (its order is the index order) and
``check_param`` the judge. Every value goes out as MAV_PARAM_TYPE_REAL32, its name NUL-padded to
MAVLink's 16 characters.

* PARAM_REQUEST_LIST -> one PARAM_VALUE per parameter, index 0..count-1, count in each
  (QGroundControl waits for all of them, so the list is always sent whole).
* PARAM_REQUEST_READ by index (param_index >= 0, which wins) or by name (param_index = -1) -> that
  PARAM_VALUE. An unknown name or index gets no reply, as PX4 and ArduPilot do: a GCS that reads a
  parameter another autopilot has (QGroundControl's PX4 plugin does) times out quietly instead of
  filling the log.
* PARAM_SET: a known name with a value inside its bounds is applied (a ``SetParams`` effect) and
  echoed with the new value; a value out of bounds (or not finite) is echoed with the OLD value,
  as the protocol asks, and a STATUSTEXT says why; an unknown name is ignored with a STATUSTEXT.
  The param_type of a PARAM_SET is not looked at: all values are REAL32.

:class:`ParamStore` keeps the values and persists them: ``ParamStore.load(path)`` at start-up,
``save(path)`` after a change (the I/O shell does that when it sees a ``SetParams``). The file is
JSON holding only the values that differ from their defaults, as PX4 saves, so a new default in
the code reaches every parameter nobody set; it is written to a temporary file in the same
directory and moved over the old one with ``os.replace``, so a crash leaves the old file or the
new one, never half of one. A file that cannot be read gives the defaults and a logged reason; an
entry that is unknown or out of bounds is skipped with a logged reason, the rest are kept.
"""

from __future__ import annotations

import json
import logging
import math
import os
from pathlib import Path

from autopilot.files import write_atomically
from autopilot.mavlink.effects import NOTHING, Outcome, SetParams
from autopilot.mavlink.messages import (
    DEFAULT_ADDRESS,
    Address,
    MAVLinkMessage,
    is_for,
    mavlink,
    statustext,
)
from autopilot.params import PARAM_DEFS, AutopilotParams, check_param

log = logging.getLogger(__name__)

PARAM_ID_CHARS = 16  # PARAM_VALUE.param_id is char[16], NUL-padded, no NUL when 16 long
FILE_FORMAT = "airswarm-params"
FILE_VERSION = 1
_KINDS = ("PARAM_REQUEST_LIST", "PARAM_REQUEST_READ", "PARAM_SET")


def param_id_bytes(name: str) -> bytes:
    """A parameter name as PARAM_VALUE's 16-byte field."""
    raw = name.encode("ascii")
    if len(raw) > PARAM_ID_CHARS:
        raise ValueError(f"parameter name {name!r} is longer than {PARAM_ID_CHARS} characters")
    return raw.ljust(PARAM_ID_CHARS, b"\0")


def param_name(param_id: str | bytes) -> str:
    """The name in a decoded param_id field (str or bytes, NUL-padded or not)."""
    if isinstance(param_id, bytes):
        param_id = param_id.decode("ascii", errors="replace")
    return param_id.split("\0", 1)[0]


class ParamStore:
    """The airship's parameter values, checked against PARAM_DEFS, persisted as JSON."""

    def __init__(self, params: AutopilotParams | None = None) -> None:
        self._params = params or AutopilotParams.defaults()
        self.names: tuple[str, ...] = tuple(PARAM_DEFS)  # index order
        self._index = {name: i for i, name in enumerate(self.names)}

    @property
    def params(self) -> AutopilotParams:
        return self._params

    def __len__(self) -> int:
        return len(self.names)

    def __getitem__(self, name: str) -> float:
        return self._params[name]

    def index_of(self, name: str) -> int | None:
        return self._index.get(name)

    def set(self, name: str, value: float) -> AutopilotParams:
        """Change one value; KeyError (unknown) or ValueError (out of bounds) naming the reason."""
        self._params = self._params.with_value(name, value)
        return self._params

    # --- persistence -----------------------------------------------------------------------------
    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> ParamStore:
        """The values saved at ``path``; the defaults (and a logged reason) if it cannot be used."""
        path = Path(path)
        try:
            document = json.loads(path.read_text(encoding="utf-8"))
        except FileNotFoundError:
            log.info("no parameter file %s: defaults", path)
            return cls()
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
            log.warning("parameter file %s unreadable (%s): defaults", path, exc)
            return cls()
        if not isinstance(document, dict) or document.get("format") != FILE_FORMAT:
            log.warning("parameter file %s is not an %s file: defaults", path, FILE_FORMAT)
            return cls()
        values = document.get("values")
        if not isinstance(values, dict):
            log.warning("parameter file %s has no 'values' table: defaults", path)
            return cls()
        kept: dict[str, float] = {}
        for name, value in values.items():
            try:
                kept[name] = check_param(name, value)
            except (KeyError, ValueError) as exc:
                log.warning("parameter file %s: skipped %s (%s)", path, name, exc)
        return cls(AutopilotParams.from_values(kept))

    def save(self, path: str | os.PathLike[str]) -> None:
        """Write the non-default values to ``path`` atomically (temp file + os.replace)."""
        path = Path(path)
        changed = {
            name: value
            for name, value in self._params.values.items()
            if value != PARAM_DEFS[name].default
        }
        document = {"format": FILE_FORMAT, "version": FILE_VERSION, "values": changed}
        text = json.dumps(document, indent=2, sort_keys=True) + "\n"
        write_atomically(path, lambda f: f.write(text.encode("utf-8")))


class ParamProtocol:
    """The parameter microservice of one airship over a :class:`ParamStore`."""

    def __init__(self, store: ParamStore, own: Address = DEFAULT_ADDRESS) -> None:
        self.store = store
        self.own = own

    def handle(self, msg: MAVLinkMessage, now_s: float) -> Outcome:
        """``now_s`` is not needed by this protocol (it has no timers); every protocol takes it."""
        kind = msg.get_type()
        if kind not in _KINDS or not is_for(msg, self.own):
            return NOTHING
        if kind == "PARAM_REQUEST_LIST":
            return Outcome(tuple(self.value_message(i) for i in range(len(self.store))))
        if kind == "PARAM_REQUEST_READ":
            index = (
                msg.param_index
                if msg.param_index >= 0
                else self.store.index_of(param_name(msg.param_id))
            )
            if index is None or not 0 <= index < len(self.store):
                return NOTHING  # as PX4: no reply for a parameter we do not have
            return Outcome((self.value_message(index),))
        return self._on_set(param_name(msg.param_id), float(msg.param_value))

    def _on_set(self, name: str, value: float) -> Outcome:
        index = self.store.index_of(name)
        if index is None:
            return Outcome((statustext(mavlink.MAV_SEVERITY_WARNING, f"Unknown parameter {name}"),))
        old = self.store[name]
        try:
            params = self.store.set(name, value)
        except ValueError as exc:
            warning = statustext(mavlink.MAV_SEVERITY_WARNING, _short_reason(name, value, exc))
            return Outcome((self.value_message(index), warning))  # echo of the old value
        effects = (SetParams(params),) if params[name] != old else ()
        return Outcome((self.value_message(index),), effects)

    def value_message(self, index: int) -> mavlink.MAVLink_param_value_message:
        name = self.store.names[index]
        return mavlink.MAVLink_param_value_message(
            param_id_bytes(name),
            self.store[name],
            mavlink.MAV_PARAM_TYPE_REAL32,
            len(self.store),
            index,
        )


def _short_reason(name: str, value: float, exc: ValueError) -> str:
    """A refusal that fits STATUSTEXT's 50 characters: name, value, and the bounds."""
    d = PARAM_DEFS[name]
    if not math.isfinite(value):
        return f"{name}: {value} refused"
    if d.min <= value <= d.max:
        return str(exc)[:50]  # in bounds but refused (a whole number expected)
    text = f"{name}: {value:g} not in [{d.min:g}, {d.max:g}]"
    return text if len(text) <= 50 else f"{name}: {value:g} out of bounds"


__all__ = [
    "FILE_FORMAT",
    "PARAM_ID_CHARS",
    "ParamProtocol",
    "ParamStore",
    "param_id_bytes",
    "param_name",
]
