"""The swarm in the fast batch loop: the live agents on an in-process mesh, flying scenarios.

Short scenarios on the pseudo-kinematic model (fast), one on the 6-DOF model; the paper's own
setups are in scenarios/paper/ and run by ``airswarm paper``.
"""

from __future__ import annotations

import math
import textwrap

import numpy as np
import pytest

from airswarm.batch import run_scenario
from airswarm.report import compute_metrics
from airswarm.scenario import ScenarioError, load_scenario

ROUTE = """
[[mission]]
kind = "waypoint"
north_m = 250.0
east_m = 0.0
alt_m = 120.0
acceptance_m = 20.0

[[mission]]
kind = "waypoint"
north_m = 250.0
east_m = 250.0
acceptance_m = 20.0
"""
TARGET = """
[[target]]
north_m = 0.0
east_m = 0.0
  [[target.leg]]
  kind = "straight"
  duration_s = 200.0
  speed_mps = 2.0
  heading_deg = 0.0
"""


def _scenario(tmp_path, controller: str, n: int, *, task: str = "waypoint", model: str = "kinematic",
              duration_s: float = 150.0, extra: str = "", body: str = ROUTE):  # fmt: skip
    v_slots = [(0.0, 0.0), (-26.0, -15.0), (-26.0, 15.0), (-52.0, -30.0), (-52.0, 30.0)]
    ships = "".join(
        f"\n[[airship]]\nnorth_m = {n_m}\neast_m = {e_m}\nalt_m = 120.0\nairspeed_mps = 6.0\n"
        for n_m, e_m in v_slots[:n]
    )  # in the V of 30 m, flying north
    text = textwrap.dedent(f"""
        [scenario]
        name = "test-{controller}-{task}"
        duration_s = {duration_s}
        model = "{model}"
        controller = "{controller}"
        task = "{task}"
        seed = 3

        [wind]
        speed_mps = 2.0
        from_deg = 270.0
        """) + extra + ships + body  # fmt: skip
    path = tmp_path / f"{controller}.toml"
    path.write_text(text)
    return load_scenario(path)


def _events(result, text: str) -> list[str]:
    return [n for n in result.notes if text in n]


def test_a_formation_flies_the_route_uploaded_to_airship_1_and_finishes_together(tmp_path):
    result = run_scenario(_scenario(tmp_path, "formation", 3), progress=False)
    assert len(_events(result, "swarm: mission finished")) == 3, result.notes
    assert _events(result, "airship 2: swarm: task started by airship 1")
    assert set(result.modes[-200, 1:]) == {"FOLLOW"}  # the followers hold their slots
    metrics = compute_metrics(result)
    followers = metrics["errors_m"]["followers"]
    assert followers["mean"] < 10.0, followers  # 7.7 m: kinematic model, 2 m/s wind, no turbulence
    # every member flies its own height: the leader at the mission's, follower k at k steps up
    heights = -result.data["down_m"][-300]
    assert heights[1] - heights[0] == pytest.approx(5.0, abs=1.5)
    assert heights[2] - heights[0] == pytest.approx(10.0, abs=1.5)


def test_the_leader_killed_mid_route_the_next_leads_on_from_its_item_and_the_rest_finish(tmp_path):
    kill = '\n[[fault]]\nkind = "kill"\nt_s = 40.0\nsysid = 1\n'
    result = run_scenario(_scenario(tmp_path, "formation", 3, extra=kill, duration_s=200.0),
                          progress=False)  # fmt: skip
    assert _events(result, "airship 1: killed")
    took_over = _events(result, "airship 2: swarm: this airship leads from item")
    assert took_over and "t =    40." in took_over[0], result.notes
    assert _events(result, "airship 2: swarm: mission finished")
    assert _events(result, "airship 3: swarm: mission finished")
    assert not _events(result, "airship 1: swarm: mission finished")
    # the dead one drifts with the wind (2 m/s toward the east), uncontrolled
    east = result.data["east_m"][:, 0]
    k40 = int(np.searchsorted(result.t_s, 45.0))
    assert east[-1] - east[k40] == pytest.approx(2.0 * (result.t_s[-1] - result.t_s[k40]), rel=0.2)


@pytest.mark.parametrize("controller", ["boids", "rpso"])
def test_boids_and_rpso_fly_the_route_with_the_swarm_centre_measured(tmp_path, controller):
    result = run_scenario(_scenario(tmp_path, controller, 4, duration_s=250.0), progress=False)
    assert len(_events(result, "swarm: mission finished")) == 4, result.notes
    metrics = compute_metrics(result)
    assert set(metrics["errors_m"]) == {"swarm_centre"}
    assert metrics["errors_m"]["swarm_centre"]["mean"] < 25.0  # Boids 16.6 m, RPSO 9.8 m
    assert metrics["swarm_entropy_m"] > 0.0
    assert metrics["min_separation_m"] > 3.0


def test_a_formation_tracks_a_target_the_leader_walks_and_the_followers_keep_their_slots(tmp_path):
    sc = _scenario(tmp_path, "formation", 3, task="target", body=TARGET, duration_s=200.0)
    result = run_scenario(sc, progress=False)
    assert _events(result, "airship 2: swarm: target tracking started by airship 1")
    assert result.modes[-1, 0] == "TARGET" and set(result.modes[-1, 1:]) == {"FOLLOW"}
    leader = result.data["error_m"][:, 0]
    late = result.t_s > 100.0
    assert np.nanmean(leader[late]) < 15.0  # walk-stop-walk: inside the 20 m limit (10 m)
    assert np.nanmean(result.data["error_m"][late, 1:]) < 3.0  # 0.8 m


def test_the_formation_flies_the_6dof_airships_through_their_sliding_mode_loops(tmp_path):
    sc = _scenario(tmp_path, "formation", 3, model="6dof", duration_s=120.0)
    result = run_scenario(sc, progress=False)
    assert len(_events(result, "swarm: mission finished")) == 3, result.notes
    assert compute_metrics(result)["errors_m"]["followers"]["mean"] < 6.0  # 3.8 m, no turbulence


def test_a_swarm_scenario_without_what_its_task_needs_is_refused_in_one_line(tmp_path):
    with pytest.raises(ScenarioError, match="needs \\[\\[mission\\]\\]"):
        _scenario(tmp_path, "boids", 3, body="")
    with pytest.raises(ScenarioError, match="needs a \\[\\[target\\]\\]"):
        _scenario(tmp_path, "rpso", 3, task="target", body="")
    with pytest.raises(ScenarioError, match=r"fault\[0\]\.sysid: there are 3 airships"):
        _scenario(
            tmp_path, "formation", 3, extra='[[fault]]\nkind = "kill"\nt_s = 1.0\nsysid = 4\n'
        )
    with pytest.raises(ScenarioError, match="waypoint or the target task"):
        _scenario(tmp_path, "formation", 3, task="hover")


def test_the_roles_of_a_swarm_are_its_controllers(tmp_path):
    assert [a.role for a in _scenario(tmp_path, "formation", 3).airships] == [
        "leader", "follower", "follower"]  # fmt: skip
    assert {a.role for a in _scenario(tmp_path, "boids", 3).airships} == {"member"}
    assert math.isfinite(_scenario(tmp_path, "boids", 3).duration_s)


def test_a_radio_failed_for_a_while_is_lost_after_the_lease_both_ways_and_joins_again(tmp_path):
    radio = '\n[[fault]]\nkind = "radio_off"\nt_s = 40.0\nsysid = 2\nduration_s = 30.0\n'
    result = run_scenario(_scenario(tmp_path, "formation", 3, extra=radio, duration_s=200.0),
                          progress=False)  # fmt: skip
    assert _events(result, "t =    40.0 s  airship 2: failure injection: swarm radio off")
    # the swarm lease, 1 s, both ends: the airship gives its token up, the others hear it go at
    # their next frame, as the mesh delivers everything (swarm/mesh.py)
    for who, whom, t in ((2, 1, "41.0"), (2, 3, "41.0"), (1, 2, "41.1"), (3, 2, "41.1")):
        assert _events(result, f"t =    {t} s  airship {who}: swarm: lost airship {whom}"), who
    assert _events(result, "airship 2: swarm: this airship leads")  # alone, it flies on
    for who, whom, t in ((2, 1, "70.0"), (1, 2, "70.1")):
        assert _events(result, f"t =    {t} s  airship {who}: swarm: airship {whom} joined")
    assert len(_events(result, "swarm: mission finished")) == 3, result.notes


def test_thrusters_failed_by_a_fault_stop_pushing_and_start_again_when_cleared(tmp_path):
    off = '\n[[fault]]\nkind = "thruster_off"\nt_s = 30.0\nsysid = 3\nduration_s = 40.0\n'
    result = run_scenario(
        _scenario(tmp_path, "formation", 3, model="6dof", extra=off, duration_s=120.0),
        progress=False,
    )
    assert _events(result, "airship 3: failure injection: thrusters 1, 2, 3, 4 off")
    assert _events(result, "t =    70.0 s  airship 3: failure injection: nothing failed")
    airspeed = result.data["airspeed_mps"][:, 2]
    t = result.t_s
    before = airspeed[(t > 25.0) & (t < 30.0)].mean()
    # from about 6 m/s, the hull's drag slows it to the wind's pace over tens of seconds
    assert airspeed[(t > 60.0) & (t < 70.0)].max() < 0.35 * before
    assert airspeed[(t > 70.0) & (t < 100.0)].max() > 0.8 * before  # catching up with its slot


@pytest.mark.parametrize(
    ("fault", "message"),
    [
        ('kind = "kill"\nt_s = 1.0\nsysid = 1\nduration_s = 5.0', "a kill takes no instance"),
        (
            'kind = "thruster_off"\nt_s = 1.0\nsysid = 1\ninstance = 2',
            "the kinematic model has no single thruster",
        ),
        ('kind = "surface_stuck"\nt_s = 1.0\nsysid = 1', "no control surfaces"),
        ('kind = "surface_off"\nt_s = 1.0\nsysid = 1\ninstance = 3', "servo instance 3"),
        ('kind = "melt"\nt_s = 1.0\nsysid = 1', "kind"),
    ],
)
def test_a_fault_the_airship_cannot_have_is_refused_when_the_file_loads(tmp_path, fault, message):
    model = "6dof" if "instance = 3" in fault else "kinematic"
    with pytest.raises(ScenarioError, match=message):
        _scenario(tmp_path, "formation", 3, model=model, extra=f"\n[[fault]]\n{fault}\n")


@pytest.mark.parametrize(("near_m", "stale_s"), [(0.0, 1.5), (20.0, 1.5), (20.0, 0.6)])
def test_members_beyond_swm_near_are_heard_once_a_second_and_the_leader_always(
    tmp_path, monkeypatch, near_m, stale_s
):
    """SWM_NEAR = 20 m in a V of 30 m: each follower hears its leader at 10 Hz and the other
    follower (about 52 m away) once a second, and the leader hears its followers once a second
    (what keeps a hundred airships from each hearing 990 states a second); SWM_NEAR = 0: every
    state of every member. With SWM_STALE = 0.6 s a far member is heard every 0.4 s instead,
    never silent long enough to be taken as lost. The formation finishes the route every way."""
    import collections

    from swarm.agent import SwarmAgent

    heard: collections.Counter = collections.Counter()
    receive = SwarmAgent.receive_state

    def counting(self, state, now_s):
        heard[(self.sysid, state.sysid)] += 1
        return receive(self, state, now_s)

    monkeypatch.setattr(SwarmAgent, "receive_state", counting)
    extra = f"\n[autopilot]\nSWM_NEAR = {near_m}\nSWM_STALE = {stale_s}\n"
    result = run_scenario(_scenario(tmp_path, "formation", 3, extra=extra), progress=False)
    assert len(_events(result, "swarm: mission finished")) == 3, result.notes
    frames = 150.0 * 10
    print(f"\nSWM_NEAR {near_m:g}: heard {dict(heard)}")
    full = [(2, 1), (3, 1)] if near_m else list(heard)
    assert all(heard[pair] >= frames - 2 for pair in full), heard
    if near_m:
        far_period_s = min(1.0, stale_s / 1.5)
        once = round(150.0 / far_period_s)
        for pair in [(1, 2), (1, 3), (2, 3), (3, 2)]:  # once a period, the first period's all
            # (and at the full rate while the pair came within 1.25 SWM_NEAR, on the turns: at
            # most a third more, 498 of 375 for the leader and its left follower at SWM_STALE 0.6)
            assert once <= heard[pair] <= 1.4 * once + 10, (pair, heard)
    lost = _events(result, "lost")
    assert not lost, lost


def test_members_publish_their_state_at_swm_state_hz_and_the_formation_still_flies(
    tmp_path, monkeypatch
):
    """SWM_STATE_HZ = 2: each member's state goes out every fifth frame (what lets a fleet of a
    hundred share a small machine's cores), and the formation still finishes the route."""
    import collections

    from swarm.mesh import LocalMesh

    sent: collections.Counter = collections.Counter()
    send = LocalMesh._send

    def counting(self, sender, kind, value):
        if kind in ("state", "far"):  # on the state key, or the first of a second on the far key
            sent[sender] += 1
        return send(self, sender, kind, value)

    monkeypatch.setattr(LocalMesh, "_send", counting)
    extra = "\n[autopilot]\nSWM_STATE_HZ = 2.0\n"
    result = run_scenario(_scenario(tmp_path, "formation", 3, extra=extra), progress=False)
    assert len(_events(result, "swarm: mission finished")) == 3, result.notes
    duration_s = 150.0
    assert all(abs(sent[k] - 2.0 * duration_s) <= 2 for k in (1, 2, 3)), sent
    followers = compute_metrics(result)["errors_m"]["followers"]
    print(f"\nSWM_STATE_HZ 2: followers {followers['mean']:.2f} m")
    assert followers["mean"] < 15.0, followers  # 10 Hz: 7.7 m (the test above)


def test_the_distance_to_the_route_is_to_its_segments_the_corner_included():
    """The swarm centre's error on the waypoint task (docs/contracts.md): to the nearer of the leg
    flown and the one before, as segments. At a corner the centre is on the route whichever leg
    is current; past the waypoint along the leg's line it is off by its distance to the waypoint;
    abeam of a leg it is the plain cross-track."""
    from autopilot.guidance import path_distance_m

    route = [(0.0, 0.0), (100.0, 0.0), (100.0, 100.0)]  # north 100 m, then east 100 m
    assert path_distance_m((50.0, 3.0), route[:2]) == pytest.approx(3.0)  # abeam the first leg
    assert path_distance_m((99.0, 1.0), route) == pytest.approx(1.0)  # at the corner, on leg 1
    assert path_distance_m((120.0, 0.0), route[:2]) == pytest.approx(20.0)  # past the waypoint
    assert path_distance_m((110.0, 50.0), route) == pytest.approx(10.0)  # abeam the second leg
    assert path_distance_m((5.0, 5.0), [(0.0, 0.0), (0.0, 0.0)]) == pytest.approx(50.0**0.5)
