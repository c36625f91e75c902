"""Every ``zenoh.Config`` the project opens, built in one place from frozen options.

Why these keys (docs/contracts.md, "Known traps", measured with eclipse-zenoh 1.10):

- ``mode``: ``peer`` for swarm members that mesh directly, ``client`` for members that reach the
  mesh only through a router, ``router`` for the hub (a Python session in router mode serves in
  tests; ``zenohd`` accepts the same keys, see ``config_document``).
- ``listen/endpoints``, ``connect/endpoints``: on one machine each peer listens on
  ``tcp/127.0.0.1:0`` and connects to a seed.
- ``scouting/multicast/enabled`` off: discovery goes through seeds and gossip only, so nothing
  leaves the machine or namespace unless an endpoint says so.
- ``scouting/gossip/enabled`` on with ``scouting/gossip/autoconnect`` ``{"peer": ["router",
  "peer"]}`` and ``scouting/gossip/autoconnect_strategy`` ``{"peer": {"to_router": "always",
  "to_peer": "greater-zid"}}``: only the peer with the greater zid dials, so two peers never hold
  duplicate links, one of which could outlive a short lease.
- ``transport/link/tx/lease`` (milliseconds) and ``transport/link/tx/keep_alive`` (keep-alives sent
  per lease; Zenoh's documentation asks for 4, after ITU-T G.8013, so a link is declared dead when
  nothing arrived for about 3.5 keep-alive intervals). A SIGKILLed process is seen at once (its
  sockets close), but a frozen process or a cut link only when the lease runs out: 10 s by default,
  ``DEFAULT_LEASE_S`` = 1 s here, so liveliness tokens of a frozen airship or of one behind a cut
  link disappear within about 1.5 s.
- ``connect/retry`` (one object; its members cannot be inserted one by one): how soon a member
  dials again after a link was lost, so a healed partition is rejoined within about a second.
- ``transport/auth/usrpwd/{user, password, dictionary_file}``: user/password authentication. A
  node presents ``user``/``password`` when it connects; a node that accepts connections checks them
  against ``dictionary_file`` (one ``user:password`` per line). A connection whose two ends disagree
  (one side configured for usrpwd, the other not, or a wrong password) is refused in the handshake.
- ``transport/link/tls/{root_ca_certificate, listen_certificate, listen_private_key,
  connect_certificate, connect_private_key, enable_mtls, verify_name_on_connect}`` for ``tls/``
  endpoints; with mutual TLS the certificate's common name identifies the node to the ACL.
- ``access_control`` (``enabled``, ``default_permission: "deny"``, ``rules``, ``subjects``,
  ``policies``): only the listed swarm members (by usrpwd user name or by TLS common name) may put,
  subscribe, query or hold liveliness tokens on the swarm keys; every other message of every other
  node is dropped, both ways. The ACL filters the links of the node that holds it. A user name is
  known only to the side that accepted the link (usrpwd is one-way), so a user-name ACL belongs on a
  router that only accepts, with the members as its clients; a mesh of peers identifies members by
  mutual-TLS common name, which both ends of a link see, and every peer holds the ACL. With
  ``own_keys_only`` each member may write only its own keys (``member_write_keys``: airship k its
  actuators, tokens and swarm state, the world its sensors), and hears everything.

Config values are inserted one key at a time with ``insert_json5(key, json.dumps(value))``, which
raises on a key this Zenoh does not know; opening the session validates the rest.

Many machines: run one router (``router_config``, or ``zenohd -c`` with a file written from
``config_document``) on a host every airship can reach. With user/password: the router holds the
credentials dictionary and the ACL, and every member runs in ``client`` mode with the router as its
only ``connect`` endpoint; every message then goes through the router, which enforces the ACL (the
namespace test runs this layout). With mutual TLS: members may run as ``peer`` with the router as
seed and a ``tls/`` listen endpoint on an address the other machines can reach (their certificates
need that address as subjectAltName); gossip meshes them directly, since Zenoh 1.10 routers do not
relay between peers that cannot reach each other. Open the router before its clients: a client whose
router cannot be reached fails to open. See docs/mesh-security.md. Or one router per machine
(``python -m airswarm.live router``), the routers dialling each other, and each airship's radio a
client of its own machine's router (``--swarm-mode client``; docs/swarm.md, and
tests/integration/test_swarm_routers.py flies three namespaces so).

A node's ``MeshSecurity`` can also come from a JSON file, one for a whole swarm (``{name}`` is each
node's name): ``load_mesh_security``, behind the ``--mesh-config`` option of ``airswarm up`` and of
its world and autopilot processes.
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping
from dataclasses import dataclass
from enum import StrEnum
from pathlib import Path

DEFAULT_LEASE_S = 1.0  # swarm lease: a frozen peer or cut link is noticed within ~1.5 s
ZENOH_DEFAULT_LEASE_S = 10.0  # Zenoh's own default (transport/link/tx/lease = 10000 ms)
# Zenoh's DEFAULT_CONFIG.json5: "send 4 keep_alive messages in a lease period".
KEEP_ALIVES_PER_LEASE = 4
DEFAULT_RECONNECT_S = 1.0  # longest wait between two dials of a lost connect endpoint
SWARM_KEY_EXPR = "airswarm/**"
ROUTER_PORT = 7447  # Zenoh's default router port
# Zenoh's thread pools (the ZENOH_RUNTIME environment variable, RON). Zenoh 1.10 sets SO_LINGER
# 10 s on every TCP link (TCP_LINGER_TIMEOUT, fixed at compile time) and drops a dead link on one
# of its 2 rx (or tx) worker threads: with data still unsent, as after a cut radio, that thread
# blocks in close() for up to 10 s. Two such links (two airships beyond a cut) stopped every link
# of the process for 10 s, the world link too (measured: gdb shows both rx workers in
# drop(LinkUnicastTcp)). With 8 workers a process rides out up to 7 links lost at once.
ZENOH_RUNTIME_ENV = "ZENOH_RUNTIME"
ZENOH_RUNTIME_THREADS = (
    "(rx: (worker_threads: 8), tx: (worker_threads: 8), net: (worker_threads: 4))"
)
# A client of one router (a star's autopilot) has one link: none can stall another, and its 16
# spare workers held 2.3 MiB of each of a hundred processes (measured here).
ZENOH_RUNTIME_THREADS_ONE_LINK = (
    "(rx: (worker_threads: 1), tx: (worker_threads: 1), net: (worker_threads: 1), "
    "acc: (worker_threads: 1), app: (worker_threads: 1))"
)

# Every message kind Zenoh 1.x's ACL knows; members may send and receive all of them on swarm keys.
ACL_MESSAGES = (
    "put",
    "delete",
    "declare_subscriber",
    "query",
    "reply",
    "declare_queryable",
    "liveliness_token",
    "liveliness_query",
    "declare_liveliness_subscriber",
)


class MeshMode(StrEnum):
    PEER = "peer"
    ROUTER = "router"
    CLIENT = "client"


class MeshConfigError(ValueError):
    """Options that Zenoh would refuse, or that would open a mesh other than the one asked for."""


@dataclass(frozen=True, slots=True)
class UserPassword:
    """What this node presents when it connects (``transport/auth/usrpwd/user``, ``password``)."""

    user: str
    password: str

    def __post_init__(self) -> None:
        _check_credential("user", self.user, allow_colon=False)
        _check_credential("password", self.password, allow_colon=True)


@dataclass(frozen=True, slots=True)
class TlsFiles:
    """PEM paths for ``tls/`` endpoints; the same certificate serves listening and connecting.

    With ``mutual`` (``enable_mtls``) a listener asks every connecting node for a certificate signed
    by ``root_ca_certificate``; its common name is what ``SwarmAccessPolicy.member_common_names``
    matches.
    """

    root_ca_certificate: str
    certificate: str
    private_key: str
    mutual: bool = True
    verify_name_on_connect: bool = True


@dataclass(frozen=True, slots=True)
class SwarmAccessPolicy:
    """Who may use the swarm keys: everything else, from anyone, is denied."""

    member_usernames: tuple[str, ...] = ()
    member_common_names: tuple[str, ...] = ()  # TLS certificate common names
    key_exprs: tuple[str, ...] = (SWARM_KEY_EXPR,)
    # Each member may write only its own keys (`member_write_keys`): every member still hears
    # everything on ``key_exprs``, but airship 2 cannot put airship 1's state or actuators, nor
    # hold airship 1's liveliness tokens; only the world writes sensors and targets.
    own_keys_only: bool = False

    def __post_init__(self) -> None:
        if not self.member_usernames and not self.member_common_names:
            raise MeshConfigError("an access policy needs at least one member (user or TLS name)")
        if not self.key_exprs:
            raise MeshConfigError("an access policy needs at least one key expression")
        for names in (self.member_usernames, self.member_common_names, self.key_exprs):
            if isinstance(names, str):
                raise MeshConfigError(f"give a tuple of names, not the string {names!r}")


@dataclass(frozen=True, slots=True)
class MeshSecurity:
    """Authentication and access control of one node.

    ``credentials``: presented when this node connects. ``dictionary_file``: the ``user:password``
    lines this node accepts from nodes that connect to it (routers, and listening peers). ``access``:
    the ACL this node enforces on its own links.
    """

    credentials: UserPassword | None = None
    dictionary_file: str | None = None
    tls: TlsFiles | None = None
    access: SwarmAccessPolicy | None = None

    def __post_init__(self) -> None:
        unauthenticated = self.credentials is None and self.dictionary_file is None
        if unauthenticated and self.tls is None and self.access is not None:
            raise MeshConfigError(
                "an ACL without authentication cannot tell members from outsiders: give "
                "credentials/dictionary_file or TLS"
            )


@dataclass(frozen=True, slots=True)
class MeshOptions:
    """One node of the mesh: its role, endpoints (``proto/address``), timing (s) and security."""

    mode: MeshMode = MeshMode.PEER
    listen: tuple[str, ...] = ()
    connect: tuple[str, ...] = ()
    lease_s: float = DEFAULT_LEASE_S
    reconnect_s: float | None = DEFAULT_RECONNECT_S  # None: Zenoh's own retry (1 s doubling to 4 s)
    gossip: bool = True
    multicast: bool = False
    security: MeshSecurity | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "mode", MeshMode(self.mode))
        for name in ("listen", "connect"):
            endpoints = getattr(self, name)
            if isinstance(endpoints, str):
                raise MeshConfigError(
                    f"{name}: give a tuple of endpoints, not the string {endpoints!r}"
                )
            object.__setattr__(self, name, tuple(endpoints))
            for e in endpoints:
                if "/" not in e:
                    raise MeshConfigError(f"{name}: {e!r} is not a Zenoh endpoint (proto/address)")
        if not 0.1 <= self.lease_s <= 3600.0:
            raise MeshConfigError(f"lease_s {self.lease_s} outside [0.1, 3600] s")
        if self.reconnect_s is not None and not 0.01 <= self.reconnect_s <= 3600.0:
            raise MeshConfigError(f"reconnect_s {self.reconnect_s} outside [0.01, 3600] s")
        if self.mode is MeshMode.CLIENT and not self.connect and not self.multicast:
            raise MeshConfigError("a client without multicast scouting needs a connect endpoint")
        uses_tls = any(e.startswith("tls/") for e in (*self.listen, *self.connect))
        if uses_tls and (self.security is None or self.security.tls is None):
            raise MeshConfigError("tls/ endpoints need MeshSecurity(tls=TlsFiles(...))")
        access = None if self.security is None else self.security.access
        dials = self.mode is not MeshMode.ROUTER or bool(self.connect)
        if access is not None and dials and not access.member_common_names:
            # usrpwd is one-way: the accepting side learns the dialler's user name, never the
            # reverse, so a user-name ACL on a node that dials denies the very links it opens.
            raise MeshConfigError(
                "an ACL by user name works only on a router that accepts and never dials; a "
                "peer, client or dialling router must identify members by TLS common name"
            )


def use_runtime_threads(one_link: bool = False) -> None:
    """Give Zenoh's runtime ``ZENOH_RUNTIME_THREADS`` (``ZENOH_RUNTIME_THREADS_ONE_LINK`` for a
    process whose only session is a client) unless the environment says otherwise.

    Call before the process opens its first session (the runtime reads the variable then).
    """
    threads = ZENOH_RUNTIME_THREADS_ONE_LINK if one_link else ZENOH_RUNTIME_THREADS
    os.environ.setdefault(ZENOH_RUNTIME_ENV, threads)


def _check_credential(what: str, value: str, *, allow_colon: bool) -> None:
    # Zenoh's dictionary reader splits each line at its first ':' and trims both halves.
    if not value or value != value.strip() or "\n" in value or "\r" in value:
        raise MeshConfigError(f"{what} must be non-empty, single-line, without outer spaces")
    if not allow_colon and ":" in value:
        raise MeshConfigError(f"{what} {value!r} must not contain ':'")


def _ms(seconds: float) -> int:
    return max(1, round(seconds * 1000.0))


# What a member sends on its own keys (ingress at the ACL's node), and what it may only receive.
WRITE_MESSAGES = ("put", "delete", "liveliness_token")
READ_MESSAGES = ("declare_subscriber", "declare_liveliness_subscriber", "liveliness_query", "query")


def member_write_keys(name: str) -> tuple[str, ...]:
    """The keys (under any world id) the node called ``name`` writes: the world its sensors,
    targets and status; airship k its actuators, its autopilot token, its swarm state and token,
    and the swarm mission (which every member may publish: an upload on any airship is the
    swarm's). Any other name writes nothing."""
    if name == WORLD_NODE:
        return ("airswarm/*/sensors/*", "airswarm/*/target/*", "airswarm/*/status")
    prefix = airship_node(0)[:-1]  # "airship-"
    tail = name[len(prefix) :] if name.startswith(prefix) else ""
    if not tail.isdigit() or tail != str(int(tail)):
        return ()
    k = int(tail)
    return (f"airswarm/*/actuators/{k}", f"airswarm/*/autopilot/{k}", f"airswarm/*/swarm/state/{k}",
            f"airswarm/*/swarm/alive/{k}", "airswarm/*/swarm/mission")  # fmt: skip


def _own_keys_config(policy: SwarmAccessPolicy) -> dict:
    """Per member: hear everything on the swarm keys, write only its own (``own_keys_only``)."""
    rules = [
        {"id": "swarm_hear", "messages": list(READ_MESSAGES), "flows": ["ingress", "egress"],
         "permission": "allow", "key_exprs": list(policy.key_exprs)},
        {"id": "swarm_deliver", "messages": list(ACL_MESSAGES), "flows": ["egress"],
         "permission": "allow", "key_exprs": list(policy.key_exprs)},
    ]  # fmt: skip
    subjects, policies = [], []
    members = [("usernames", "user", n) for n in policy.member_usernames]
    members += [("cert_common_names", "cert", n) for n in policy.member_common_names]
    for field, kind, name in members:
        subject = f"{kind}_{name}"
        subjects.append({"id": subject, field: [name]})
        granted = ["swarm_hear", "swarm_deliver"]
        if keys := member_write_keys(name):
            rule = f"write_{kind}_{name}"
            rules.append({"id": rule, "messages": list(WRITE_MESSAGES), "flows": ["ingress"],
                          "permission": "allow", "key_exprs": list(keys)})  # fmt: skip
            granted.append(rule)
        policies.append({"id": f"member_{kind}_{name}", "rules": granted, "subjects": [subject]})
    return {"enabled": True, "default_permission": "deny", "rules": rules, "subjects": subjects,
            "policies": policies}  # fmt: skip


def access_control_config(policy: SwarmAccessPolicy) -> dict:
    """The value of Zenoh's ``access_control`` key for a swarm policy (default deny)."""
    if policy.own_keys_only:
        return _own_keys_config(policy)
    subjects = []
    if policy.member_usernames:
        subjects.append({"id": "members_by_user", "usernames": list(policy.member_usernames)})
    if policy.member_common_names:
        subjects.append(
            {"id": "members_by_cert", "cert_common_names": list(policy.member_common_names)}
        )
    # Properties inside one subject are AND-ed by Zenoh, so users and TLS names are two subjects.
    return {
        "enabled": True,
        "default_permission": "deny",
        "rules": [
            {
                "id": "swarm_members",
                "messages": list(ACL_MESSAGES),
                "flows": ["ingress", "egress"],
                "permission": "allow",
                "key_exprs": list(policy.key_exprs),
            }
        ],
        "subjects": subjects,
        "policies": [
            {
                "id": "members_use_swarm_keys",
                "rules": ["swarm_members"],
                "subjects": [s["id"] for s in subjects],
            }
        ],
    }


def config_entries(options: MeshOptions) -> list[tuple[str, object]]:
    """The (key, value) pairs ``build_config`` inserts, in order; pure, for tests and docs."""
    entries: list[tuple[str, object]] = [
        ("mode", options.mode.value),
        ("listen/endpoints", list(options.listen)),
        ("connect/endpoints", list(options.connect)),
        ("scouting/multicast/enabled", options.multicast),
        ("scouting/gossip/enabled", options.gossip),
    ]
    if options.gossip:
        entries += [
            ("scouting/gossip/autoconnect", {"peer": ["router", "peer"]}),
            (
                "scouting/gossip/autoconnect_strategy",
                {"peer": {"to_router": "always", "to_peer": "greater-zid"}},
            ),
        ]
    entries += [
        ("transport/link/tx/lease", _ms(options.lease_s)),
        ("transport/link/tx/keep_alive", KEEP_ALIVES_PER_LEASE),
    ]
    if options.reconnect_s is not None:
        retry_ms = _ms(options.reconnect_s)
        entries.append(
            (
                "connect/retry",
                {
                    "period_init_ms": min(retry_ms, 250),
                    "period_max_ms": retry_ms,
                    "period_increase_factor": 2.0,
                },
            )
        )
    sec = options.security
    if sec is not None:
        if sec.credentials is not None:
            entries += [
                ("transport/auth/usrpwd/user", sec.credentials.user),
                ("transport/auth/usrpwd/password", sec.credentials.password),
            ]
        if sec.dictionary_file is not None:
            entries.append(("transport/auth/usrpwd/dictionary_file", str(sec.dictionary_file)))
        if sec.tls is not None:
            t = sec.tls
            entries += [
                ("transport/link/tls/root_ca_certificate", str(t.root_ca_certificate)),
                ("transport/link/tls/listen_certificate", str(t.certificate)),
                ("transport/link/tls/listen_private_key", str(t.private_key)),
                ("transport/link/tls/connect_certificate", str(t.certificate)),
                ("transport/link/tls/connect_private_key", str(t.private_key)),
                ("transport/link/tls/enable_mtls", t.mutual),
                ("transport/link/tls/verify_name_on_connect", t.verify_name_on_connect),
            ]
        if sec.access is not None:
            entries.append(("access_control", access_control_config(sec.access)))
    return entries


def config_document(options: MeshOptions) -> dict:
    """The same configuration as one nested document, e.g. a ``zenohd -c`` file (json.dump it)."""
    doc: dict = {}
    for key, value in config_entries(options):
        *parents, leaf = key.split("/")
        node = doc
        for p in parents:
            node = node.setdefault(p, {})
        node[leaf] = value
    return doc


def build_config(options: MeshOptions):
    """A ``zenoh.Config`` for the options; ``MeshConfigError`` names a key this Zenoh refuses."""
    import zenoh

    c = zenoh.Config()
    for key, value in config_entries(options):
        try:
            c.insert_json5(key, json.dumps(value))
        except zenoh.ZError as e:
            raise MeshConfigError(f"zenoh refused {key} = {json.dumps(value)}: {e}") from e
    return c


def peer_options(
    listen: list[str] | tuple[str, ...],
    connect: list[str] | tuple[str, ...],
    *,
    lease_s: float = DEFAULT_LEASE_S,
    reconnect_s: float | None = DEFAULT_RECONNECT_S,
    security: MeshSecurity | None = None,
) -> MeshOptions:
    return MeshOptions(
        MeshMode.PEER,
        tuple(listen),
        tuple(connect),
        lease_s=lease_s,
        reconnect_s=reconnect_s,
        security=security,
    )


def peer_config_with_zenoh_timing(
    listen: list[str] | tuple[str, ...], connect: list[str] | tuple[str, ...]
):
    """A peer's ``zenoh.Config`` with Zenoh's own lease (10 s) and retry timing, no security.

    Multicast off and gossip on, as every peer here (the greater-zid autoconnect strategy avoids
    duplicate links that outlive a short lease); the swarm's members use ``peer_options``' 1 s
    lease instead. Tests use this one for links whose timing is not what they test.
    """
    options = peer_options(listen, connect, lease_s=ZENOH_DEFAULT_LEASE_S, reconnect_s=None)
    return build_config(options)


def router_options(
    listen: list[str] | tuple[str, ...] = (f"tcp/0.0.0.0:{ROUTER_PORT}",),
    *,
    connect: list[str] | tuple[str, ...] = (),
    lease_s: float = DEFAULT_LEASE_S,
    security: MeshSecurity | None = None,
) -> MeshOptions:
    return MeshOptions(
        MeshMode.ROUTER, tuple(listen), tuple(connect), lease_s=lease_s, security=security
    )


def router_config(
    listen: list[str] | tuple[str, ...] = (f"tcp/0.0.0.0:{ROUTER_PORT}",),
    *,
    connect: list[str] | tuple[str, ...] = (),
    lease_s: float = DEFAULT_LEASE_S,
    security: MeshSecurity | None = None,
):
    """A router's ``zenoh.Config`` (a Python session opened with it routes as ``zenohd`` does)."""
    return build_config(router_options(listen, connect=connect, lease_s=lease_s, security=security))


def credentials_file_text(users: Mapping[str, str]) -> str:
    """The ``dictionary_file`` contents: one ``user:password`` line per user."""
    lines = []
    for user, password in users.items():
        UserPassword(user, password)  # validates both
        lines.append(f"{user}:{password}\n")
    return "".join(lines)


def write_credentials_file(path: str | os.PathLike, users: Mapping[str, str]) -> Path:
    """Write the dictionary readable by its owner only (it holds clear-text passwords)."""
    p = Path(path)
    fd = os.open(p, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with os.fdopen(fd, "w") as f:
        f.write(credentials_file_text(users))
    return p


def read_credentials_file(path: str | os.PathLike) -> dict[str, str]:
    """The users of a ``dictionary_file``, read as Zenoh reads it: split at the first ':', trimmed."""
    users: dict[str, str] = {}
    text = Path(path).read_text(encoding="utf-8")
    for number, line in enumerate(text.splitlines(), start=1):
        if not line.strip():
            continue
        user, colon, password = line.partition(":")
        if not colon:
            raise MeshConfigError(f"{path}:{number}: not a user:password line")
        users[user.strip()] = password.strip()
    return users


# --- one node's security from a file: the --mesh-config option of `airswarm up` and its processes --

WORLD_NODE = "world"  # the world server's name in credentials, certificates and ACLs
MESH_CONFIG_KEYS = {
    "dictionary_file": None,
    "credentials": ("user", "password"),
    "tls": (
        "root_ca_certificate",
        "certificate",
        "private_key",
        "mutual",
        "verify_name_on_connect",
    ),
    "access": ("member_usernames", "member_common_names", "key_exprs", "own_keys_only"),
}


def airship_node(sysid: int) -> str:
    """Airship k's name in credentials, certificates and ACLs."""
    return f"airship-{sysid}"


def endpoint_protocol(security: MeshSecurity | None) -> str:
    """``tls`` when the node has certificates (its endpoints must then be ``tls/``), else ``tcp``."""
    return "tls" if security is not None and security.tls is not None else "tcp"


def mesh_security_from_document(
    doc: Mapping, name: str, base_dir: str | os.PathLike = "."
) -> MeshSecurity:
    """The ``MeshSecurity`` of the node called ``name`` from a mesh configuration document.

    Every key is optional (docs/mesh-security.md has an example): ``dictionary_file`` (the
    ``user:password`` lines this node accepts), ``credentials`` (``user``, ``password``: what it
    presents; without ``password``, the user's line of ``dictionary_file``), ``tls``
    (``root_ca_certificate``, ``certificate``, ``private_key``, ``mutual``,
    ``verify_name_on_connect``) and ``access`` (``member_usernames``, ``member_common_names``,
    ``key_exprs``). ``{name}`` in any string is replaced by the node's name (``world``,
    ``airship-3``), so one document serves a whole swarm; relative paths are taken from
    ``base_dir``, and every file named must exist.
    """
    if not isinstance(doc, Mapping):
        raise MeshConfigError("a mesh configuration is an object")
    unknown = sorted(set(doc) - set(MESH_CONFIG_KEYS))
    if unknown:
        raise MeshConfigError(f"unknown key(s) {unknown}; known: {sorted(MESH_CONFIG_KEYS)}")
    doc = _with_name(dict(doc), name)
    tables = {k: _table(doc, k) for k, allowed in MESH_CONFIG_KEYS.items() if allowed}

    def path(where: str, value: object) -> str:
        if not isinstance(value, str) or not value:
            raise MeshConfigError(f"{where}: expected a file name")
        p = Path(base_dir, value).absolute()
        if not p.is_file():
            raise MeshConfigError(f"{where}: no file {p}")
        return str(p)

    dictionary = None
    if doc.get("dictionary_file") is not None:
        dictionary = path("dictionary_file", doc["dictionary_file"])
    credentials = None
    if (c := tables["credentials"]) is not None:
        user = _string(c, "user", "credentials")
        password = c.get("password")
        if password is None:
            if dictionary is None:
                raise MeshConfigError("credentials: no password, and no dictionary_file to read it")
            password = read_credentials_file(dictionary).get(user)
            if password is None:
                raise MeshConfigError(f"credentials: user {user!r} is not in {dictionary}")
        if not isinstance(password, str):
            raise MeshConfigError("credentials.password: expected a string")
        credentials = UserPassword(user, password)
    tls = None
    if (t := tables["tls"]) is not None:
        files = {k: path(f"tls.{k}", t.get(k)) for k in MESH_CONFIG_KEYS["tls"][:3]}
        flags = {k: t[k] for k in MESH_CONFIG_KEYS["tls"][3:] if k in t}
        for k, v in flags.items():
            if not isinstance(v, bool):
                raise MeshConfigError(f"tls.{k}: expected true or false")
        tls = TlsFiles(**files, **flags)
    access = None
    if (a := tables["access"]) is not None:
        lists = {k: tuple(_strings(a, k)) for k in MESH_CONFIG_KEYS["access"][:3] if k in a}
        own = a.get("own_keys_only", False)
        if not isinstance(own, bool):
            raise MeshConfigError("access.own_keys_only: expected true or false")
        access = SwarmAccessPolicy(**lists, own_keys_only=own)
    return MeshSecurity(credentials, dictionary, tls, access)


def load_mesh_security(path: str | os.PathLike, name: str) -> MeshSecurity:
    """``mesh_security_from_document`` of a JSON file; ``MeshConfigError`` names file and reason."""
    p = Path(path)
    try:
        doc = json.loads(p.read_text(encoding="utf-8"))
    except OSError as e:
        raise MeshConfigError(f"{p}: cannot read: {e.strerror or e}") from None
    except (UnicodeDecodeError, json.JSONDecodeError) as e:
        raise MeshConfigError(f"{p}: not JSON: {e}") from None
    try:
        return mesh_security_from_document(doc, name, p.parent)
    except MeshConfigError as e:
        raise MeshConfigError(f"{p}: {e}") from None


def _with_name(value, name: str):
    if isinstance(value, str):
        return value.replace("{name}", name)
    if isinstance(value, list):
        return [_with_name(v, name) for v in value]
    if isinstance(value, dict):
        return {k: _with_name(v, name) for k, v in value.items()}
    return value


def _table(doc: dict, key: str) -> dict | None:
    value = doc.get(key)
    if value is None:
        return None
    if not isinstance(value, dict):
        raise MeshConfigError(f"{key}: expected an object")
    unknown = sorted(set(value) - set(MESH_CONFIG_KEYS[key]))
    if unknown:
        raise MeshConfigError(f"{key}: unknown key(s) {unknown}; known: {MESH_CONFIG_KEYS[key]}")
    return value


def _string(table: dict, key: str, where: str) -> str:
    value = table.get(key)
    if not isinstance(value, str):
        raise MeshConfigError(f"{where}.{key}: expected a string")
    return value


def _strings(table: dict, key: str) -> list[str]:
    value = table[key]
    if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
        raise MeshConfigError(f"access.{key}: expected a list of strings")
    return value


def example_secure_router(
    dictionary_file: str = "/etc/airswarm/mesh-users.txt",
    listen: tuple[str, ...] = (f"tcp/0.0.0.0:{ROUTER_PORT}",),
) -> MeshOptions:
    """The router of docs/mesh-security.md: the world and three airships may use the swarm keys."""
    return router_options(
        listen,
        security=MeshSecurity(
            dictionary_file=dictionary_file,
            access=SwarmAccessPolicy(
                member_usernames=("world", "airship-1", "airship-2", "airship-3")
            ),
        ),
    )


def example_users() -> dict[str, str]:
    """The credentials file of docs/mesh-security.md (replace the passwords)."""
    return {
        "world": "change-me-world",
        "airship-1": "change-me-1",
        "airship-2": "change-me-2",
        "airship-3": "change-me-3",
        "visitor": "change-me-visitor",  # authenticates, but is no member: the ACL silences it
    }


if __name__ == "__main__":  # python -m swarm.mesh_config: print the documented example
    print(credentials_file_text(example_users()), end="")
    print(json.dumps(config_document(example_secure_router()), indent=2))
