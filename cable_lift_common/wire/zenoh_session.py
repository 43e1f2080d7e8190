"""Opening zenoh sessions the one way every process does: explicit endpoints, no scouting, TLS and access control.

Multicast and gossip scouting are off, so runs on one machine meet only through the endpoints they
are given; the lease is 1 s, so a hung (SIGSTOPped) peer's liveliness token goes within about a second.
In peer mode (one host) the ground station listens and the sim bridge and onboard connect to it and
retry until it is there (so `--attach` works whichever starts first); through a router (several
hosts) every process is a client of the router. With a `TlsIdentity` the session speaks TLS only,
with mutual certificates and the run's access-control list (zenoh_security).
"""

from __future__ import annotations

import json
from dataclasses import dataclass

import zenoh

from ..errors import UserError
from .topics import Topic
from .zenoh_security import TlsIdentity, access_control

RETRY_MS = {"period_init_ms": 100, "period_max_ms": 200, "period_increase_factor": 2}  # a lost link is back within 0.2 s
LEASE_MS = 1000  # what a session announces: its peers drop it after this long without a word from it
LOG_LEASE_MS = 10_000  # the ground station's log session: nothing needs its loss seen fast (docs/design.md)


@dataclass(frozen=True)
class ZenohAccess:
    """How a process joins the run's zenoh network."""

    identity: TlsIdentity | None = None  # None: plain TCP without access control (--no-zenoh-tls)
    router: str | None = None  # the router's endpoint (every session its client); None: peer mode

    def check(self, endpoints: list[str]) -> None:
        """UserError when an endpoint's protocol does not match TLS on or off."""
        for endpoint in endpoints:
            if self.identity is not None and not endpoint.startswith("tls/"):
                raise UserError(f"zenoh endpoint {endpoint!r}: with zenoh TLS on, every endpoint is tls/HOST:PORT; "
                                "give one, or run with --no-zenoh-tls (no encryption, no access control)")
            if self.identity is None and endpoint.startswith("tls/"):
                raise UserError(f"zenoh endpoint {endpoint!r} is TLS, but no certificates were given; pass "
                                "--zenoh-tls DIR, or give a tcp/HOST:PORT endpoint")


PLAIN = ZenohAccess()


def session_config(*, listen: list[str] | None = None, connect: list[str] | None = None,
                   access: ZenohAccess = PLAIN, router: bool = False, lease_ms: int = LEASE_MS) -> zenoh.Config:
    """The JSON5 configuration of docs/design.md ("Runtime", "Security"), as a zenoh.Config; `router`: the
    router's own session (it routes between its clients); `lease_ms`: the lease it announces."""
    mode = "router" if router else "peer"
    if access.router is not None and not router:
        mode, listen, connect = "client", [], [access.router]
    listen, connect = listen or [], connect or []
    access.check(listen + connect)
    link: dict = {"tx": {"lease": lease_ms, "keep_alive": 4}}
    cfg = {
        "mode": mode,
        "listen": {"endpoints": listen},
        "connect": {"endpoints": connect, "timeout_ms": -1, "exit_on_failure": False, "retry": RETRY_MS},
        "scouting": {"multicast": {"enabled": False}, "gossip": {"enabled": False}},
        "transport": {"link": link},
    }
    if access.identity is not None:
        link["protocols"] = ["tls"]  # nothing else is listened on or dialled
        link["tls"] = access.identity.tls_config()
        cfg["access_control"] = access_control()
    return zenoh.Config.from_json5(json.dumps(cfg))


def open_session(*, listen: list[str] | None = None, connect: list[str] | None = None,
                 access: ZenohAccess = PLAIN, router: bool = False, lease_ms: int = LEASE_MS) -> zenoh.Session:
    """A session, or a UserError naming the endpoint when it cannot listen (port taken, bad syntax)."""
    config = session_config(listen=listen, connect=connect, access=access, router=router, lease_ms=lease_ms)
    try:
        return zenoh.open(config)
    except zenoh.ZError as exc:
        where = ", ".join(listen or connect or [access.router or ""])
        raise UserError(f"cannot open a zenoh session on {where} ({exc}); choose another endpoint or "
                        "--port-base") from None


def reliable_publisher(session: zenoh.Session, topic: Topic) -> zenoh.Publisher:
    """A publisher for a stream the log must hold whole: reliable, congestion control BLOCK."""
    return session.declare_publisher(topic.key, congestion_control=zenoh.CongestionControl.BLOCK,
                                     reliability=zenoh.Reliability.RELIABLE)
