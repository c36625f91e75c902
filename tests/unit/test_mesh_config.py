"""``--mesh-config`` files and the sessions of one autopilot, without opening any session."""

from __future__ import annotations

import json

import pytest

from airswarm.live import autopilot_mesh_options, build_parser
from swarm.mesh_config import (
    DEFAULT_LEASE_S,
    ZENOH_DEFAULT_LEASE_S,
    MeshConfigError,
    MeshSecurity,
    TlsFiles,
    airship_node,
    endpoint_protocol,
    load_mesh_security,
    write_credentials_file,
)


@pytest.fixture
def users_file(tmp_path):
    return write_credentials_file(
        tmp_path / "users.txt", {"world": "pw-w", "airship-2": "pw: with a colon"}
    )


def _write(tmp_path, doc) -> str:
    path = tmp_path / "mesh.json"
    path.write_text(json.dumps(doc), encoding="utf-8")
    return str(path)


def test_one_file_serves_every_node_with_its_own_user_and_password(tmp_path, users_file):
    path = _write(tmp_path, {"dictionary_file": "users.txt", "credentials": {"user": "{name}"}})
    sec = load_mesh_security(path, airship_node(2))
    assert sec.credentials.user == "airship-2"
    assert sec.credentials.password == "pw: with a colon"  # split at the first ':' only
    assert sec.dictionary_file == str(users_file)  # relative to the file, made absolute
    assert load_mesh_security(path, "world").credentials.password == "pw-w"
    assert endpoint_protocol(sec) == "tcp"


def test_tls_files_and_access_by_common_name(tmp_path):
    for name in ("ca.pem", "airship-1.pem", "airship-1.key"):
        (tmp_path / name).write_text("-", encoding="utf-8")
    doc = {
        "tls": {"root_ca_certificate": "ca.pem", "certificate": "{name}.pem",
                "private_key": "{name}.key", "mutual": True},
        "access": {"member_common_names": ["world", "{name}"]},
    }  # fmt: skip
    sec = load_mesh_security(_write(tmp_path, doc), airship_node(1))
    assert sec.tls.certificate == str(tmp_path / "airship-1.pem")
    assert sec.access.member_common_names == ("world", "airship-1")
    assert endpoint_protocol(sec) == "tls"


@pytest.mark.parametrize(
    ("doc", "reason"),
    [
        ({"passwd": "x"}, "unknown key"),
        ({"credentials": {"user": "airship-1", "pasword": "x"}}, "unknown key"),
        ({"credentials": {"user": "{name}"}}, "no dictionary_file"),
        ({"credentials": {"user": "nobody"}, "dictionary_file": "users.txt"}, "not in"),
        ({"dictionary_file": "missing.txt"}, "no file"),
        ({"tls": {"root_ca_certificate": "ca.pem"}}, "tls.root_ca_certificate"),
        ({"access": {"member_usernames": "airship-1"}}, "list of strings"),
        ({"access": {"member_common_names": ["a"]}}, "without authentication"),
        ([], "an object"),
    ],
)
def test_a_bad_file_is_refused_with_its_name_and_the_reason(tmp_path, users_file, doc, reason):
    path = _write(tmp_path, doc)
    with pytest.raises(MeshConfigError, match=reason) as e:
        load_mesh_security(path, "world")
    assert str(e.value).startswith(path)


def test_a_file_that_is_not_json_is_refused(tmp_path):
    path = tmp_path / "mesh.json5"
    path.write_text("{credentials: {user: 'a'}}  // JSON5", encoding="utf-8")
    with pytest.raises(MeshConfigError, match="not JSON"):
        load_mesh_security(path, "world")
    with pytest.raises(MeshConfigError, match="cannot read"):
        load_mesh_security(tmp_path / "absent.json", "world")


def _autopilot(*argv: str):
    return build_parser().parse_args(["autopilot", "--sysid", "1", *argv])


def test_by_default_one_session_carries_the_world_link_and_the_swarm():
    world, radio = autopilot_mesh_options(_autopilot("--controller", "formation"))
    assert radio is None
    assert world.lease_s == DEFAULT_LEASE_S  # the swarm's lease, as before the radio existed
    world, radio = autopilot_mesh_options(_autopilot())  # no swarm agent: Zenoh's own lease
    assert radio is None and world.lease_s == ZENOH_DEFAULT_LEASE_S


def test_swarm_endpoints_give_the_swarm_its_own_session_with_the_swarm_lease():
    args = _autopilot("--controller", "boids", "--connect", "tcp/10.77.1.1:7447",
                      "--swarm-listen", "tcp/10.78.0.1:7451", "--swarm-connect", "tcp/10.78.0.2:7453",
                      "--swarm-connect", "tcp/10.78.0.1:7452")  # fmt: skip
    world, radio = autopilot_mesh_options(args)
    assert world.connect == ("tcp/10.77.1.1:7447",) and world.listen == ("tcp/127.0.0.1:0",)
    assert world.lease_s == ZENOH_DEFAULT_LEASE_S  # the airship's own wiring, never cut
    assert radio.listen == ("tcp/10.78.0.1:7451",)
    assert radio.connect == ("tcp/10.78.0.2:7453", "tcp/10.78.0.1:7452")
    assert radio.lease_s == DEFAULT_LEASE_S
    tls = MeshSecurity(tls=TlsFiles("ca.pem", "airship-1.pem", "airship-1.key"))
    args = _autopilot("--controller", "rpso", "--swarm-connect", "tls/10.78.0.2:7453")
    _, radio = autopilot_mesh_options(args, tls)
    assert radio.listen == ("tls/127.0.0.1:0",)  # the protocol of the endpoints it dials
    with pytest.raises(MeshConfigError, match="swarm"):  # no agent, no swarm session
        autopilot_mesh_options(_autopilot("--swarm-listen", "tcp/127.0.0.1:0"))
