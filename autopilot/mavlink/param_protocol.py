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
  echoed with the new value; a value out of bounds (or not finite, or not one of an enumeration's)
  is echoed with the OLD value, as the protocol asks, a STATUSTEXT says why and a PARAM_ERROR
  (VALUE_OUT_OF_RANGE) tells the GCS; an unknown name gets a STATUSTEXT and a PARAM_ERROR
  (DOES_NOT_EXIST, index -1), and nothing else. The param_type of a PARAM_SET is not looked at:
  all values are REAL32, so the C-cast and byte-wise encodings of MAVLink agree on every one.
* PX4's names (``aliases`` and ``fixed``, autopilot.params' PX4_ALIASES and PX4_FIXED, given when
  the heartbeat says MAV_AUTOPILOT_PX4) are served after the schema's, in the same list. An alias
  reads and writes its tunable: one value, the tunable's bounds, and a change is announced with a
  PARAM_VALUE for every name of that value (the one set first). A fixed value is read-only: a
  PARAM_SET of it is echoed unchanged with a STATUSTEXT and a PARAM_ERROR (READ_ONLY).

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
from collections.abc import Sequence
from pathlib import Path

from autopilot.files import write_atomically
from autopilot.mavlink.effects import NOTHING, Outcome, SetParams
from autopilot.mavlink.messages import (
    DEFAULT_ADDRESS,
    Address,
    MAVLinkMessage,
    is_for,
    mavlink,
    sender_of,
    statustext,
)
from autopilot.params import (
    PARAM_DEFS,
    AutopilotParams,
    FixedParam,
    ParamAlias,
    check_param,
)
from sim_bridge.param_schema import Field

log = logging.getLogger(__name__)

PARAM_ID_CHARS = 16  # PARAM_VALUE.param_id is char[16], NUL-padded, no NUL when 16 long
FILE_FORMAT = "airswarm-params"
FILE_VERSION = 1
_KINDS = ("PARAM_REQUEST_LIST", "PARAM_REQUEST_READ", "PARAM_SET")


def param_id_bytes(name: str) -> bytes:
    """A parameter name as PARAM_VALUE's 16-byte field; a character that is not ASCII (a hostile
    PARAM_SET's name, echoed in its PARAM_ERROR) goes out as '?'."""
    raw = name.encode("ascii", errors="replace")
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
        text = self.file_text()
        write_atomically(Path(path), lambda f: f.write(text.encode("utf-8")))

    def file_text(self) -> str:
        """The parameter file's text: the non-default values, as ``save`` writes them."""
        changed = {
            name: value
            for name, value in self._params.values.items()
            if value != PARAM_DEFS[name].default
        }
        document = {"format": FILE_FORMAT, "version": FILE_VERSION, "values": changed}
        return json.dumps(document, indent=2, sort_keys=True) + "\n"


class ParamProtocol:
    """The parameter microservice of one airship over a :class:`ParamStore`."""

    def __init__(
        self,
        store: ParamStore,
        own: Address = DEFAULT_ADDRESS,
        aliases: Sequence[ParamAlias] = (),
        fixed: Sequence[FixedParam] = (),
    ) -> None:
        """``aliases`` and ``fixed``: further names served after the store's (the endpoint gives
        autopilot.params' PX4_ALIASES and PX4_FIXED when the heartbeat says MAV_AUTOPILOT_PX4)."""
        self.store = store
        self.own = own
        self._target = {name: name for name in store.names}  # served name -> the tunable
        self._target.update({a.name: a.target for a in aliases})
        self._fixed = {f.name: f.value for f in fixed}
        self.names: tuple[str, ...] = (*store.names, *(a.name for a in aliases), *self._fixed)
        if len(set(self.names)) != len(self.names):
            raise ValueError("a parameter name is served twice")
        if any(t not in store.names for t in self._target.values()):
            raise ValueError("an alias names no parameter of the store")
        self._index = {name: i for i, name in enumerate(self.names)}

    def __len__(self) -> int:
        return len(self.names)

    def value_of(self, name: str) -> float:
        """The value served under ``name`` (a tunable, an alias of one, or a fixed value)."""
        fixed = self._fixed.get(name)
        return fixed if fixed is not None else self.store[self._target[name]]

    def definition(self, name: str) -> Field | None:
        """The schema's definition behind ``name`` (an alias's is its tunable's); None for a
        fixed value (it has no bounds but itself)."""
        return None if name in self._fixed else PARAM_DEFS[self._target[name]]

    def default_of(self, name: str) -> float:
        """The default served under ``name`` (a fixed value is its own default)."""
        d = self.definition(name)
        return self._fixed[name] if d is None else d.default

    def handle(self, msg: MAVLinkMessage, now_s: float) -> Outcome:
        """``now_s`` is not needed by this protocol (it has no timers); every protocol takes it."""
        kind = msg.get_type()
        if kind not in _KINDS or not is_for(msg, self.own):
            return NOTHING
        if kind == "PARAM_REQUEST_LIST":
            return Outcome(tuple(self.value_message(i) for i in range(len(self))))
        if kind == "PARAM_REQUEST_READ":
            index = (
                msg.param_index
                if msg.param_index >= 0
                else self._index.get(param_name(msg.param_id))
            )
            if index is None or not 0 <= index < len(self):
                return NOTHING  # as PX4: no reply for a parameter we do not have
            return Outcome((self.value_message(index),))
        return self._on_set(param_name(msg.param_id), float(msg.param_value), sender_of(msg))

    def _on_set(self, name: str, value: float, partner: Address) -> Outcome:
        index = self._index.get(name)
        if index is None:
            text = statustext(mavlink.MAV_SEVERITY_WARNING, f"Unknown parameter {name}")
            error = _param_error(partner, name, -1, mavlink.MAV_PARAM_ERROR_DOES_NOT_EXIST)
            return Outcome((text, error))
        if name in self._fixed:
            text = statustext(mavlink.MAV_SEVERITY_WARNING, f"{name} is read-only"[:50])
            error = _param_error(partner, name, index, mavlink.MAV_PARAM_ERROR_READ_ONLY)
            return Outcome((self.value_message(index), text, error))  # echo of the value kept
        target = self._target[name]
        old = self.store[target]
        try:
            params = self.store.set(target, value)
        except ValueError as exc:
            warning = statustext(
                mavlink.MAV_SEVERITY_WARNING, _short_reason(name, target, value, exc)
            )
            error = _param_error(partner, name, index, mavlink.MAV_PARAM_ERROR_VALUE_OUT_OF_RANGE)
            return Outcome((self.value_message(index), warning, error))  # echo of the old value
        if params[target] == old:
            return Outcome((self.value_message(index),))
        # the echo, then every other name of the same value, so that each GCS's cache stays true
        twins = [i for i, n in enumerate(self.names) if n != name and self._target.get(n) == target]
        messages = tuple(self.value_message(i) for i in (index, *twins))
        return Outcome(messages, (SetParams(params),))

    def value_message(self, index: int) -> mavlink.MAVLink_param_value_message:
        name = self.names[index]
        return mavlink.MAVLink_param_value_message(
            param_id_bytes(name),
            self.value_of(name),
            mavlink.MAV_PARAM_TYPE_REAL32,
            len(self),
            index,
        )


def _param_error(partner: Address, name: str, index: int, error: int) -> MAVLinkMessage:
    """PARAM_ERROR to the GCS whose PARAM_SET was refused (MAVLink's newer param protocol)."""
    return mavlink.MAVLink_param_error_message(
        partner.system_id, partner.component_id, param_id_bytes(name), index, error
    )


def _short_reason(name: str, target: str, value: float, exc: ValueError) -> str:
    """A refusal that fits STATUSTEXT's 50 characters: name, value, and the bounds."""
    d = PARAM_DEFS[target]
    if not math.isfinite(value):
        return f"{name}: {value} refused"
    if d.min <= value <= d.max:  # in bounds but refused (a whole number, one of a list expected)
        return str(exc).replace(target, name, 1)[:50]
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
