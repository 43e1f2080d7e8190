"""zenoh's mutual TLS and access control (docs/design.md, "Security"): real sessions on loopback TLS ports.

The ground station's session is the hub the others connect to, as in a one-host run; the onboard's
queryables count every query that reaches them, so a refused one is seen not to arrive at all.
Last, a whole flight through a router process, attacked through the router while it flies.
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from contextlib import ExitStack, contextmanager
from pathlib import Path

import pytest
import zenoh
from conftest import REPO
from sitl_helpers import free_port_base, processes_with
from test_sitl import fly_in_background

from cable_lift_common.errors import UserError
from cable_lift_common.flight.mcap_reader import read_messages
from cable_lift_common.wire import topics
from cable_lift_common.wire.messages import decode, encode
from cable_lift_common.wire.zenoh_security import ROLES, TlsIdentity, access_control, create_pki
from cable_lift_common.wire.zenoh_session import PLAIN, ZenohAccess, open_session

COMMAND = topics.ONBOARD_COMMAND
QUERIED = (topics.SETPOINT_UPLOAD, COMMAND, f"{topics.ROOT}/onboard/*", "**")  # exact keys and wildcards
WAIT_S = 5.0


@pytest.fixture(scope="module")
def pki(tmp_path_factory) -> Path:
    """The run's CA with its four roles and one name the access list does not know; and another CA."""
    root = tmp_path_factory.mktemp("pki")
    create_pki(root / "run", roles=(*ROLES, "intruder"))
    create_pki(root / "other", roles=("ground_station",))
    return root


def access(pki: Path, role: str, ca: str = "run", client_of: str | None = None) -> ZenohAccess:
    return ZenohAccess(TlsIdentity.load(pki / ca, role), client_of)


def until(predicate, timeout: float = WAIT_S) -> bool:
    deadline = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > deadline:
            return False
        time.sleep(0.02)
    return True


def replies(session: zenoh.Session, key: str, payload: bytes = b"") -> list[bytes]:
    return [r.ok.payload.to_bytes() for r in session.get(key, payload=payload, timeout=1.0) if r.ok is not None]


@contextmanager
def hub_and_onboard(pki: Path) -> Iterator[tuple[zenoh.Session, zenoh.Session, list[str], str]]:
    """The ground station listening, the onboard connected with its two queryables (each query reaching one is
    logged); yields (ground station, onboard, log, endpoint)."""
    endpoint = f"tls/127.0.0.1:{free_port_base() + 20}"
    reached: list[str] = []
    with ExitStack() as stack:
        gs = open_session(listen=[endpoint], access=access(pki, "ground_station"))
        stack.callback(gs.close)
        onboard = open_session(connect=[endpoint], access=access(pki, "onboard"))
        stack.callback(onboard.close)
        for key in (topics.SETPOINT_UPLOAD, COMMAND):
            onboard.declare_queryable(key, lambda q, key=key: (reached.append(key), q.reply(key, b"onboard")))
        assert until(lambda: replies(gs, COMMAND) == [b"onboard"]), "the ground station never reached the onboard"
        reached.clear()
        yield gs, onboard, reached, endpoint


def test_the_access_list_is_one_zenoh_accepts_and_it_names_every_role():
    acl = access_control()
    assert acl["default_permission"] == "deny" and {s["id"] for s in acl["subjects"]} == set(ROLES)
    zenoh.Config.from_json5(json.dumps({"access_control": acl}))  # zenoh refuses a list it cannot use
    queriers = {p["subjects"][0] for p in acl["policies"] for r in acl["rules"] if r["id"] in p["rules"]
                and r["flows"] == ["ingress"] and "query" in r["messages"]}
    assert queriers == {"ground_station", "router"}  # the router forwards only what it let in


@pytest.mark.parametrize("role, mode", [("sim_bridge", "peer"), ("sim_bridge", "client"), ("intruder", "peer"),
                                        ("intruder", "client")])
def test_only_the_ground_stations_certificate_reaches_the_onboards_queryables(pki, role, mode):
    """A peer routes for its clients, so a client of the hub would reach the onboard if the hub let it."""
    with hub_and_onboard(pki) as (gs, _, reached, endpoint), ExitStack() as stack:
        kw = {"access": access(pki, role, client_of=endpoint)} if mode == "client" else \
            {"connect": [endpoint], "access": access(pki, role)}
        foreign = open_session(**kw)
        stack.callback(foreign.close)
        token = f"{topics.ALIVE}/{role}"
        alive = foreign.liveliness().declare_token(token)  # noqa: F841  (kept: a dropped token is undeclared)
        if role != "intruder":  # its connection is up: the hub sees its token
            assert until(lambda: any(r.ok is not None for r in gs.liveliness().get(token, timeout=0.5)))
        else:
            time.sleep(0.5)
        for key in QUERIED:
            assert replies(foreign, key, encode("CommandRequest", name="abort")) == [], key
        foreign.put(COMMAND, b"a put where only queries belong")
        assert replies(gs, COMMAND) == [b"onboard"]  # after the foreign traffic: it would have arrived by now
        assert reached == [COMMAND]  # the ground station's query alone reached the onboard


def test_a_session_without_the_runs_certificate_cannot_connect(pki):
    with hub_and_onboard(pki) as (gs, _, reached, endpoint), ExitStack() as stack:
        other_ca = open_session(connect=[endpoint], access=access(pki, "ground_station", ca="other"))
        stack.callback(other_ca.close)
        plain = open_session(connect=[endpoint.replace("tls/", "tcp/")], access=PLAIN)
        stack.callback(plain.close)
        time.sleep(0.5)
        for session in (other_ca, plain):
            assert replies(session, COMMAND) == [] and replies(session, "**") == []
        assert replies(gs, COMMAND) == [b"onboard"] and reached == [COMMAND]
    with pytest.raises(UserError, match="every endpoint is tls"):
        open_session(connect=["tcp/127.0.0.1:7447"], access=access(pki, "onboard"))


def test_each_process_publishes_and_answers_only_under_its_own_prefix(pki):
    with hub_and_onboard(pki) as (gs, onboard, _, endpoint), ExitStack() as stack:
        bridge = open_session(connect=[endpoint], access=access(pki, "sim_bridge"))
        stack.callback(bridge.close)
        heard: list[tuple[str, bytes]] = []
        gs.declare_subscriber(f"{topics.ROOT}/**", lambda s: heard.append((str(s.key_expr), s.payload.to_bytes())))
        bridge.declare_queryable(COMMAND, lambda q: q.reply(COMMAND, b"spoofed"))  # an onboard impostor
        impostor = bridge.liveliness().declare_token(topics.alive_key("onboard"))  # noqa: F841  (kept alive)
        time.sleep(0.5)
        bridge.put(topics.STATUS.key, b"spoofed status")
        bridge.put(topics.TRUTH.key, b"truth")
        assert until(lambda: (topics.TRUTH.key, b"truth") in heard)
        onboard.put(topics.STATUS.key, b"status")
        assert until(lambda: (topics.STATUS.key, b"status") in heard)
        assert (topics.STATUS.key, b"spoofed status") not in heard
        assert replies(gs, COMMAND) == [b"onboard"]  # the impostor's queryable never reached the hub
        tokens = [str(r.ok.key_expr) for r in gs.liveliness().get(f"{topics.ALIVE}/*", timeout=0.5) if r.ok]
        assert tokens == []  # the onboard session declares none here: the impostor's "alive/onboard" was refused


def test_a_flight_through_a_router_with_tls_flies_and_refuses_foreign_commands(pki, trajectory,
                                                                               tmp_path):
    base = free_port_base()
    router_endpoint = f"tls/127.0.0.1:{base + 30}"
    router = subprocess.Popen([sys.executable, "-m", "ground_station.cli", "router", router_endpoint, "--zenoh-tls",
                               str(pki / "run")], cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                              text=True)
    run = tmp_path / "run"
    try:
        with fly_in_background(trajectory, run, base, "--zenoh-router", router_endpoint, "--zenoh-tls",
                               str(pki / "run")) as gs, ExitStack() as stack:
            sessions = {role: open_session(access=access(pki, role, client_of=router_endpoint))
                        for role in ("ground_station", "sim_bridge", "intruder")}
            for s in sessions.values():
                stack.callback(s.close)
            state: list[str] = []
            sessions["ground_station"].declare_subscriber(
                topics.STATUS.key, lambda s: state.append(decode("OnboardStatus", s.payload.to_bytes()).state))
            assert until(lambda: "track" in state, 90.0), "the flight never reached TRACK"
            start = encode("CommandRequest", name="start")
            answer = replies(sessions["ground_station"], COMMAND, start)  # harmless: it has started already
            assert len(answer) == 1 and "already started" in decode("CommandReply", answer[0]).reason
            for role in ("sim_bridge", "intruder"):
                assert replies(sessions[role], COMMAND, encode("CommandRequest", name="abort")) == []
                assert replies(sessions[role], topics.SETPOINT_UPLOAD, b"\x00" * 64) == []
            out, err = gs.communicate(timeout=120)
        assert gs.returncode == 0, err
        report = json.loads((run / "fly.json").read_text())
        assert report["runtime"]["faults"]["chunks_refused"] == 0 and report["tracking"]["pos_max_m"] < 0.02
        transitions = [decode("Event", m.data).text for m in read_messages(run / "flight.mcap")
                       if m.topic == "/onboard/events" and decode("Event", m.data).kind == "transition"]
        assert transitions[-1].startswith("track -> done") and not any("abort" in t for t in transitions)
    finally:
        router.send_signal(signal.SIGTERM)
        said, _ = router.communicate(timeout=10)
    assert "router: stopped" in said and not processes_with(f"--port-base {base}")


@pytest.mark.parametrize("command, words", [
    (["-m", "onboard", str(REPO / "missions" / "quick_small.toml"), "--no-signing"], "--zenoh-tls DIR"),
    (["-m", "ground_station.cli", "fly", str(REPO / "missions" / "quick_small.toml"), "--attach"],
     "the same --zenoh-tls DIR"),
    (["-m", "sim_bridge", str(REPO / "missions" / "quick_small.toml"), "--no-signing", "--zenoh-tls", "/nonexistent"],
     "cannot read"),
])
def test_a_process_without_its_zenoh_certificates_is_refused_before_it_starts(command, words, tmp_path):
    proc = subprocess.run([sys.executable, *command], cwd=tmp_path, capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2 and words in proc.stderr.replace("\n", " ") and "Traceback" not in proc.stderr
    assert not list(tmp_path.iterdir())  # nothing written
