"""The Zenoh mesh as the swarm uses it: real sessions and processes, no mocks.

- liveliness on loopback with the swarm's 1 s lease: a SIGKILLed peer is seen at once, a frozen
  (SIGSTOPped) one after the lease, and it comes back on SIGCONT;
- security: a router with user/password authentication and a default-deny ACL lets members use the
  swarm keys and refuses or silences everyone else (and the same with mutual TLS, by common name);
- three network namespaces around a hub with the router: messages cross, a cut link is noticed
  after the lease, and the partition heals.

Every process and namespace is removed at teardown, also when a test fails. Detection times are
printed (run with ``-s`` to see them).
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import threading
import time
from pathlib import Path

import pytest
import zenoh
from zenoh_helpers import Agent, NetnsLab, free_port, netns_unusable_reason

from swarm.mesh_config import (
    DEFAULT_LEASE_S,
    MeshConfigError,
    MeshMode,
    MeshOptions,
    MeshSecurity,
    SwarmAccessPolicy,
    TlsFiles,
    UserPassword,
    access_control_config,
    build_config,
    config_document,
    credentials_file_text,
    example_secure_router,
    example_users,
    peer_options,
    router_options,
    write_credentials_file,
)

ROOT = Path(__file__).resolve().parents[2]
LEASE_MARGIN_S = 2.0  # detection bound: lease + margin (the brief's 3 s for a 1 s lease)
ARRIVAL_WINDOW_S = 1.5  # how long a refused message is given to arrive anyway


class Watcher:
    """An in-process liveliness subscriber: (monotonic time, kind, key) per event, thread-safe."""

    def __init__(self, session, key_expr: str) -> None:
        self.events: list[tuple[float, str, str]] = []
        self._cond = threading.Condition()
        self._sub = session.liveliness().declare_subscriber(key_expr, self._on, history=True)

    def _on(self, sample) -> None:
        kind = "alive" if sample.kind == zenoh.SampleKind.PUT else "gone"
        with self._cond:
            self.events.append((time.monotonic(), kind, str(sample.key_expr)))
            self._cond.notify_all()

    def wait(self, kind: str, key: str, timeout_s: float, after: float = 0.0) -> float:
        deadline = time.monotonic() + timeout_s
        with self._cond:
            while True:
                for t, k, key_seen in self.events:
                    if k == kind and key_seen == key and t >= after:
                        return t
                left = deadline - time.monotonic()
                if left <= 0:
                    raise AssertionError(f"no {kind} for {key} within {timeout_s} s: {self.events}")
                self._cond.wait(left)


class Inbox:
    """An in-process subscriber collecting (key, payload) pairs that came over the network."""

    def __init__(self, session, key_expr: str) -> None:
        self.samples: list[tuple[str, str]] = []
        self._lock = threading.Lock()
        self._sub = session.declare_subscriber(
            key_expr, self._on, allowed_origin=zenoh.Locality.REMOTE
        )

    def _on(self, sample) -> None:
        with self._lock:
            self.samples.append((str(sample.key_expr), sample.payload.to_string()))

    def payloads(self) -> set[str]:
        with self._lock:
            return {p for _, p in self.samples}


@pytest.fixture
def agents():
    """Start agents through this list; all are killed at teardown."""
    started: list[Agent] = []

    def start(*args, **kwargs) -> Agent:
        a = Agent(*args, **kwargs)
        started.append(a)
        return a

    try:
        yield start
    finally:
        for a in started:
            a.close()  # SIGKILL, which also ends a stopped (frozen) child


# --- configuration -----------------------------------------------------------------------------


def test_every_key_is_known_to_this_zenoh(tmp_path):
    """build_config inserts each key one by one (Zenoh raises on unknown ones) for every variant."""
    users = write_credentials_file(tmp_path / "users.txt", example_users())
    tls = TlsFiles(str(tmp_path / "ca.pem"), str(tmp_path / "n.pem"), str(tmp_path / "n.key"))
    security = MeshSecurity(
        credentials=UserPassword("airship-1", "pw:with:colons"),
        dictionary_file=str(users),
        tls=tls,
        access=SwarmAccessPolicy(("airship-1",), ("airship-1.swarm",)),
    )
    for mode in MeshMode:
        opts = MeshOptions(mode, ("tls/127.0.0.1:0",), ("tcp/127.0.0.1:7447",), security=security)
        c = build_config(opts)
        assert json.loads(c.get_json("transport/link/tx/lease")) == 1000
        assert json.loads(c.get_json("transport/link/tx/keep_alive")) == 4
        assert json.loads(c.get_json("access_control/default_permission")) == "deny"
    assert DEFAULT_LEASE_S == 1.0


def test_refuses_options_zenoh_would_misread():
    with pytest.raises(MeshConfigError):
        MeshOptions(listen="tcp/127.0.0.1:0")  # a string, not a tuple of endpoints
    with pytest.raises(MeshConfigError):
        MeshOptions(MeshMode.CLIENT)  # a client with nowhere to connect
    with pytest.raises(MeshConfigError):
        MeshOptions(listen=("tls/127.0.0.1:0",))  # TLS endpoint without certificates
    with pytest.raises(MeshConfigError):
        UserPassword("air:ship", "pw")  # the dictionary splits at the first ':'
    with pytest.raises(MeshConfigError):
        SwarmAccessPolicy()  # a policy with no member denies everyone
    with pytest.raises(MeshConfigError):
        MeshSecurity(access=SwarmAccessPolicy(("airship-1",)))  # ACL without authentication
    with pytest.raises(MeshConfigError):
        MeshOptions(lease_s=0.01)
    by_user = MeshSecurity(
        credentials=UserPassword("airship-1", "pw"), access=SwarmAccessPolicy(("airship-1",))
    )
    with pytest.raises(MeshConfigError):  # usrpwd is one-way: a dialling node cannot match names
        MeshOptions(MeshMode.PEER, connect=("tcp/127.0.0.1:7447",), security=by_user)
    router_options(["tcp/127.0.0.1:7447"], security=by_user)  # a router that only accepts: fine


def test_access_control_document_matches_policy():
    acl = access_control_config(SwarmAccessPolicy(("airship-1",), ("airship-1.swarm",)))
    assert acl["default_permission"] == "deny"
    # users and TLS names are separate subjects: Zenoh ANDs the properties inside one subject
    assert [s.get("usernames") or s.get("cert_common_names") for s in acl["subjects"]] == [
        ["airship-1"],
        ["airship-1.swarm"],
    ]


def test_docs_show_the_generated_example():
    """docs/mesh-security.md quotes exactly what the dataclasses generate."""
    doc = (ROOT / "docs" / "mesh-security.md").read_text()
    assert credentials_file_text(example_users()) in doc
    assert json.dumps(config_document(example_secure_router()), indent=2) in doc


# --- liveliness on loopback --------------------------------------------------------------------


def _observer(port: int):
    """The test's own peer, the seed the child connects to."""
    return zenoh.open(build_config(peer_options([f"tcp/127.0.0.1:{port}"], [])))


def test_sigkill_is_seen_at_once(agents):
    port = free_port()
    with _observer(port) as session:
        token = session.liveliness().declare_token("airswarm/test/alive/observer")
        watcher = Watcher(session, "airswarm/test/alive/**")
        child = agents(
            "peer",
            peer_options(["tcp/127.0.0.1:0"], [f"tcp/127.0.0.1:{port}"]),
            token="airswarm/test/alive/child",
            watch="airswarm/test/alive/**",
        )
        child.wait_for("ready", 10)
        watcher.wait("alive", "airswarm/test/alive/child", 5)
        child.wait_for("alive", 5, key="airswarm/test/alive/observer")  # both ways

        t_kill = time.monotonic()
        os.kill(child.pid, signal.SIGKILL)
        t_gone = watcher.wait("gone", "airswarm/test/alive/child", 5, after=t_kill)
        dt = t_gone - t_kill
        print(f"\n[zenoh mesh] SIGKILL of a peer seen by liveliness after {dt * 1000:.1f} ms")
        assert dt < 1.0
        del token


def test_frozen_peer_is_seen_after_the_lease_and_returns_on_sigcont(agents):
    port = free_port()
    with _observer(port) as session:
        watcher = Watcher(session, "airswarm/test/alive/**")
        child = agents(
            "peer",
            peer_options(["tcp/127.0.0.1:0"], [f"tcp/127.0.0.1:{port}"]),
            token="airswarm/test/alive/frozen",
        )
        child.wait_for("ready", 10)
        watcher.wait("alive", "airswarm/test/alive/frozen", 5)

        t_stop = time.monotonic()
        os.kill(child.pid, signal.SIGSTOP)
        try:
            t_gone = watcher.wait("gone", "airswarm/test/alive/frozen", 5, after=t_stop)
        finally:
            t_cont = time.monotonic()
            os.kill(child.pid, signal.SIGCONT)
        dt = t_gone - t_stop
        print(f"\n[zenoh mesh] frozen peer seen after {dt:.2f} s (lease {DEFAULT_LEASE_S} s)")
        assert dt < DEFAULT_LEASE_S + LEASE_MARGIN_S
        assert dt > 0.5 * DEFAULT_LEASE_S  # it was the lease, not a closed socket

        t_back = watcher.wait("alive", "airswarm/test/alive/frozen", 10, after=t_cont)
        print(f"[zenoh mesh] its token is back {(t_back - t_cont) * 1000:.0f} ms after SIGCONT")


# --- security: user/password and ACL -------------------------------------------------------------

MEMBERS = ("airship-1", "airship-2")
SWARM_KEY = "airswarm/{}/swarm/state"


def _client(endpoint: str, user: str | None, password: str | None = None) -> MeshOptions:
    security = None if user is None else MeshSecurity(credentials=UserPassword(user, password))
    return MeshOptions(MeshMode.CLIENT, connect=(endpoint,), security=security)


def test_usrpwd_and_acl_admit_members_only(tmp_path):
    """The documented router (docs/mesh-security.md), on loopback, with the documented users."""
    users = example_users()
    dictionary = write_credentials_file(tmp_path / "mesh-users.txt", users)
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    router = example_secure_router(str(dictionary), listen=(endpoint,))
    with zenoh.open(build_config(router)) as _router:
        # Outsiders without valid credentials are refused in the handshake: the client cannot open.
        for user, password in ((None, None), ("airship-1", "wrong"), ("nobody", "x")):
            with pytest.raises(zenoh.ZError):
                zenoh.open(build_config(_client(endpoint, user, password))).close()

        with (
            zenoh.open(build_config(_client(endpoint, "airship-2", users["airship-2"]))) as sub,
            zenoh.open(build_config(_client(endpoint, "airship-1", users["airship-1"]))) as pub,
            zenoh.open(build_config(_client(endpoint, "visitor", users["visitor"]))) as visitor,
        ):
            inbox = Inbox(sub, "airswarm/**")
            watcher = Watcher(sub, "airswarm/**")
            visitor_inbox = Inbox(visitor, "airswarm/**")
            visitor_token = visitor.liveliness().declare_token("airswarm/visitor/alive")
            member_token = pub.liveliness().declare_token("airswarm/1/alive")
            time.sleep(0.2)  # declarations reach the router

            t0 = time.monotonic()
            while time.monotonic() - t0 < ARRIVAL_WINDOW_S:
                pub.put(SWARM_KEY.format(1), "member")
                visitor.put(SWARM_KEY.format(9), "visitor")
                time.sleep(0.05)

            assert "member" in inbox.payloads()  # positive control, same window
            assert "visitor" not in inbox.payloads()
            assert visitor_inbox.payloads() == set()  # nor does the visitor hear the swarm
            watcher.wait("alive", "airswarm/1/alive", 0.1)
            assert not [e for e in watcher.events if e[2] == "airswarm/visitor/alive"]
            print(
                f"\n[zenoh mesh] usrpwd ACL: {len(inbox.samples)} member samples in "
                f"{ARRIVAL_WINDOW_S} s, 0 from the authenticated non-member; no credentials, a "
                "wrong password and an unknown user refused at open"
            )
            del visitor_token, member_token


def test_own_keys_only_lets_a_member_write_only_its_own_keys(tmp_path):
    """Secure mode per member: a router with user/password and ``own_keys_only``; airship 2 tries
    to speak for airship 1 (its state, its actuators, its liveliness token) and for the world (a
    sensor frame). None of that reaches anyone; what airship 2 writes on its own keys, and what
    airship 1 and the world write on theirs, does."""
    users = {"world": "w-secret", "airship-1": "one-secret", "airship-2": "two-secret"}
    dictionary = write_credentials_file(tmp_path / "mesh-users.txt", users)
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    policy = SwarmAccessPolicy(member_usernames=tuple(users), own_keys_only=True)
    router = router_options([endpoint], security=MeshSecurity(dictionary_file=str(dictionary),
                                                              access=policy))  # fmt: skip
    with (
        zenoh.open(build_config(router)) as _router,
        zenoh.open(build_config(_client(endpoint, "world", users["world"]))) as world,
        zenoh.open(build_config(_client(endpoint, "airship-1", users["airship-1"]))) as one,
        zenoh.open(build_config(_client(endpoint, "airship-2", users["airship-2"]))) as two,
    ):
        world_inbox = Inbox(world, "airswarm/**")
        one_inbox = Inbox(one, "airswarm/**")
        watcher = Watcher(world, "airswarm/**")
        tokens = [
            two.liveliness().declare_token("airswarm/w/swarm/alive/1"),  # airship 1's
            two.liveliness().declare_token("airswarm/w/swarm/alive/2"),  # its own
            one.liveliness().declare_token("airswarm/w/swarm/alive/1"),
        ]
        time.sleep(0.2)  # declarations reach the router
        forged = {"airswarm/w/swarm/state/1": "forged-state", "airswarm/w/actuators/1":
                  "forged-actuators", "airswarm/w/sensors/1": "forged-sensors"}  # fmt: skip
        own = {(two, "airswarm/w/swarm/state/2"): "two-state",
               (two, "airswarm/w/swarm/mission"): "two-mission",
               (one, "airswarm/w/actuators/1"): "one-actuators",
               (world, "airswarm/w/sensors/1"): "world-sensors"}  # fmt: skip
        t0 = time.monotonic()
        while time.monotonic() - t0 < ARRIVAL_WINDOW_S:
            for key, payload in forged.items():
                two.put(key, payload)
            for (session, key), payload in own.items():
                session.put(key, payload)
            time.sleep(0.05)
        heard = world_inbox.payloads() | one_inbox.payloads()
        print(f"\n[zenoh mesh] own keys only: heard {sorted(heard)}")
        assert {"two-state", "two-mission", "one-actuators"} <= world_inbox.payloads()
        assert {"two-state", "world-sensors"} <= one_inbox.payloads()
        assert heard.isdisjoint(forged.values())
        watcher.wait("alive", "airswarm/w/swarm/alive/2", 1.0)
        alive_1 = [e for e in watcher.events if e[2] == "airswarm/w/swarm/alive/1"]
        assert len(alive_1) == 1  # airship 1's own token; airship 2's copy never arrived
        tokens[2].undeclare()
        time.sleep(0.5)
        assert [e[1] for e in watcher.events if e[2] == "airswarm/w/swarm/alive/1"] == [
            "alive",
            "gone",
        ]  # airship 1's token gone, although airship 2 still declares one on its key
        del tokens


def test_own_keys_only_document_names_each_members_keys():
    acl = access_control_config(
        SwarmAccessPolicy(("world", "airship-3", "visitor"), own_keys_only=True)
    )
    writes = {r["id"]: r["key_exprs"] for r in acl["rules"] if r["id"].startswith("write_")}
    assert writes == {
        "write_user_world": ["airswarm/*/sensors/*", "airswarm/*/target/*", "airswarm/*/status"],
        "write_user_airship-3": ["airswarm/*/actuators/3", "airswarm/*/autopilot/3",
                                 "airswarm/*/swarm/state/3", "airswarm/*/swarm/alive/3",
                                 "airswarm/*/swarm/mission"],
    }  # fmt: skip
    visitor = next(p for p in acl["policies"] if p["subjects"] == ["user_visitor"])
    assert visitor["rules"] == ["swarm_hear", "swarm_deliver"]  # hears, writes nothing


def _openssl(*args: str, cwd: Path) -> None:
    subprocess.run(["openssl", *args], cwd=cwd, check=True, capture_output=True)


def _make_cert(d: Path, name: str, ca: str, san: str | None, usage: str) -> TlsFiles:
    ext = d / f"{name}.ext"
    lines = [f"extendedKeyUsage={usage}", "basicConstraints=CA:FALSE"]
    if san:
        lines.append(f"subjectAltName={san}")
    ext.write_text("\n".join(lines) + "\n")
    _openssl(
        "req",
        "-newkey",
        "ec",
        "-pkeyopt",
        "ec_paramgen_curve:P-256",
        "-nodes",
        "-keyout",
        f"{name}.key",
        "-out",
        f"{name}.csr",
        "-subj",
        f"/CN={name}",
        cwd=d,
    )
    _openssl(
        "x509",
        "-req",
        "-in",
        f"{name}.csr",
        "-CA",
        f"{ca}.pem",
        "-CAkey",
        f"{ca}.key",
        "-CAcreateserial",
        "-days",
        "2",
        "-out",
        f"{name}.pem",
        "-extfile",
        ext.name,
        cwd=d,
    )
    return TlsFiles(str(d / f"{ca}.pem"), str(d / f"{name}.pem"), str(d / f"{name}.key"))


def _make_ca(d: Path, name: str) -> None:
    _openssl(
        "req",
        "-x509",
        "-newkey",
        "ec",
        "-pkeyopt",
        "ec_paramgen_curve:P-256",
        "-nodes",
        "-keyout",
        f"{name}.key",
        "-out",
        f"{name}.pem",
        "-days",
        "2",
        "-subj",
        f"/CN={name}",
        cwd=d,
    )


@pytest.mark.skipif(
    shutil.which("openssl") is None, reason="openssl CLI needed to make certificates"
)
def test_mutual_tls_peer_mesh_admits_members_by_common_name(tmp_path):
    """Peers meshing directly over mTLS, each holding the ACL; the router is only their seed."""
    _make_ca(tmp_path, "swarm-ca")
    _make_ca(tmp_path, "other-ca")
    san = "DNS:localhost,IP:127.0.0.1"  # peers dial each other at 127.0.0.1: names are checked
    tls = {
        n: _make_cert(tmp_path, n, "swarm-ca", san, "serverAuth,clientAuth")
        for n in ("router", *MEMBERS, "intruder")
    }
    foreign = _make_cert(tmp_path, "foreign", "other-ca", None, "clientAuth")
    acl = SwarmAccessPolicy(member_common_names=("router", *MEMBERS))
    seed = f"tls/127.0.0.1:{free_port()}"

    def peer(name: str, access: SwarmAccessPolicy | None) -> MeshOptions:
        return peer_options(
            ["tls/127.0.0.1:0"], [seed], security=MeshSecurity(tls=tls[name], access=access)
        )

    router = router_options([seed], security=MeshSecurity(tls=tls["router"], access=acl))
    with zenoh.open(build_config(router)) as _router:
        foreign_tls = TlsFiles(
            tls["router"].root_ca_certificate, foreign.certificate, foreign.private_key
        )
        with pytest.raises(zenoh.ZError):  # a certificate of another CA fails the handshake
            zenoh.open(
                build_config(
                    MeshOptions(
                        MeshMode.CLIENT, connect=(seed,), security=MeshSecurity(tls=foreign_tls)
                    )
                )
            ).close()
        with (
            zenoh.open(build_config(peer("airship-2", acl))) as sub,
            zenoh.open(build_config(peer("airship-1", acl))) as pub,
            zenoh.open(build_config(peer("intruder", None))) as intruder,
        ):
            inbox = Inbox(sub, "airswarm/**")
            intruder_inbox = Inbox(intruder, "airswarm/**")
            time.sleep(0.3)
            assert intruder.info.peers_zid()  # it did connect: it is the ACL that silences it
            t0 = time.monotonic()
            while time.monotonic() - t0 < ARRIVAL_WINDOW_S:
                pub.put(SWARM_KEY.format(1), "member")
                intruder.put(SWARM_KEY.format(9), "intruder")
                time.sleep(0.05)
            assert "member" in inbox.payloads()
            assert "intruder" not in inbox.payloads()
            assert intruder_inbox.payloads() == set()
            print(
                f"\n[zenoh mesh] mTLS peer ACL: {len(inbox.samples)} member samples, 0 from or "
                "to the intruder; another CA's certificate refused at open"
            )


# --- three namespaces around a router ----------------------------------------------------------


@pytest.fixture
def lab():
    reason = netns_unusable_reason()
    if reason:
        pytest.skip(reason)
    lab = NetnsLab(3)
    try:
        yield lab
    finally:
        lab.close()


@pytest.mark.netns
def test_partition_across_namespaces_is_noticed_and_heals(lab, agents):
    router = agents("router", router_options(["tcp/0.0.0.0:7447"]), netns=lab.hub)
    router.wait_for("ready", 10)
    names = ("a", "b", "c")
    nodes = {}
    for i, name in enumerate(names, start=1):
        opts = MeshOptions(MeshMode.CLIENT, connect=(f"tcp/{lab.hub_addr(i)}:7447",))
        nodes[name] = agents(
            name,
            opts,
            netns=lab.spokes[i - 1],
            token=f"airswarm/lab/alive/{name}",
            subscribe="airswarm/lab/msg/**",
            watch="airswarm/lab/alive/**",
        )
    for node in nodes.values():
        node.wait_for("ready", 10)
    for node in nodes.values():
        for other in names:
            node.wait_for("alive", 5, key=f"airswarm/lab/alive/{other}")

    def send_until_received(
        sender: str, receivers: tuple[str, ...], payload: str, timeout_s: float
    ) -> float:
        marks = {n: nodes[n].mark() for n in receivers}
        key = f"airswarm/lab/msg/{sender}"
        t0 = time.monotonic()
        while True:
            nodes[sender].send(cmd="put", key=key, payload=payload)
            if all(nodes[n].find("sample", since=m, payload=payload) for n, m in marks.items()):
                return time.monotonic() - t0
            if time.monotonic() - t0 > timeout_s:
                raise AssertionError(f"{payload!r} from {sender} did not reach {receivers}")
            time.sleep(0.05)

    send_until_received("a", ("b", "c"), "before the cut", 3.0)

    marks = {n: nodes[n].mark() for n in ("b", "c")}
    t_cut = time.monotonic()
    lab.set_link(1, up=False)
    gone = {
        n: nodes[n].wait_for(
            "gone", DEFAULT_LEASE_S + LEASE_MARGIN_S + 2, since=m, key="airswarm/lab/alive/a"
        )
        for n, m in marks.items()
    }
    dt_cut = {n: ev["t"] - t_cut for n, ev in gone.items()}
    print(
        f"\n[zenoh mesh] cut link of a noticed by b after {dt_cut['b']:.2f} s, by c after "
        f"{dt_cut['c']:.2f} s (lease {DEFAULT_LEASE_S} s)"
    )
    assert max(dt_cut.values()) < DEFAULT_LEASE_S + LEASE_MARGIN_S

    marks = {n: nodes[n].mark() for n in ("b", "c")}
    t_heal = time.monotonic()
    lab.set_link(1, up=True)
    back = {
        n: nodes[n].wait_for("alive", 10, since=m, key="airswarm/lab/alive/a")
        for n, m in marks.items()
    }
    dt_back = max(ev["t"] for ev in back.values()) - t_heal
    dt_msg = send_until_received("a", ("b", "c"), "after the heal", 5.0)
    send_until_received("b", ("a", "c"), "to a after the heal", 5.0)  # a's subscription is back
    print(
        f"[zenoh mesh] partition healed: a's token back {dt_back:.2f} s after the link came up, "
        f"messages flowing {dt_msg:.2f} s later"
    )


@pytest.mark.slow
def test_own_keys_only_across_namespaces_holds_a_member_that_tries(lab, agents, tmp_path):
    """The per-member ACL across machines: the router in the hub with passwords and
    ``own_keys_only``; the world, airship 1 and airship 2 each in a spoke namespace of their own,
    clients of the router. Airship 2 tries to speak for airship 1 and for the world."""
    users = {"world": "w-secret", "airship-1": "one-secret", "airship-2": "two-secret"}
    dictionary = write_credentials_file(tmp_path / "mesh-users.txt", users)
    policy = SwarmAccessPolicy(member_usernames=tuple(users), own_keys_only=True)
    security = MeshSecurity(dictionary_file=str(dictionary), access=policy)
    router = agents(
        "router", router_options(["tcp/0.0.0.0:7447"], security=security), netns=lab.hub
    )
    router.wait_for("ready", 10)
    nodes = {}
    for i, name in enumerate(users, start=1):
        opts = MeshOptions(MeshMode.CLIENT, connect=(f"tcp/{lab.hub_addr(i)}:7447",),
                           security=MeshSecurity(credentials=UserPassword(name, users[name])))  # fmt: skip
        nodes[name] = agents(name, opts, netns=lab.spokes[i - 1], subscribe="airswarm/**",
                             watch="airswarm/**")  # fmt: skip
    for node in nodes.values():
        node.wait_for("ready", 10)
    two = nodes["airship-2"]
    two.send(cmd="token", key="airswarm/lab/swarm/alive/1")  # airship 1's
    two.send(cmd="token", key="airswarm/lab/swarm/alive/2")  # its own
    forged = {"airswarm/lab/swarm/state/1": "forged-state", "airswarm/lab/actuators/1":
              "forged-actuators", "airswarm/lab/sensors/1": "forged-sensors"}  # fmt: skip
    own = {("airship-2", "airswarm/lab/swarm/state/2"): "two-state",
           ("airship-1", "airswarm/lab/actuators/1"): "one-actuators",
           ("world", "airswarm/lab/sensors/1"): "world-sensors"}  # fmt: skip
    t0 = time.monotonic()
    while time.monotonic() - t0 < ARRIVAL_WINDOW_S:
        for key, payload in forged.items():
            two.send(cmd="put", key=key, payload=payload)
        for (name, key), payload in own.items():
            nodes[name].send(cmd="put", key=key, payload=payload)
        time.sleep(0.05)
    nodes["world"].wait_for("alive", 5, key="airswarm/lab/swarm/alive/2")
    heard = {n: {e["payload"] for e in nodes[n].find("sample")} for n in ("world", "airship-1")}
    print(f"\n[zenoh mesh] own keys only, across namespaces: heard {heard}")
    assert {"two-state", "one-actuators"} <= heard["world"]
    assert {"two-state", "world-sensors"} <= heard["airship-1"]
    assert all(h.isdisjoint(forged.values()) for h in heard.values())
    for n in ("world", "airship-1"):
        assert not nodes[n].find("alive", key="airswarm/lab/swarm/alive/1")
