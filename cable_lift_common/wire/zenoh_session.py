"""Opening zenoh sessions the one way every process does: peer mode, explicit endpoints, no scouting.

Multicast and gossip scouting are off, so runs on one machine meet only through the endpoints they
are given; the lease is 1 s, so a hung (SIGSTOPped) peer's liveliness token goes within about a second.
The ground station listens on the run's endpoint; the sim bridge and onboard connect to it and retry
until it is there (so `--attach` works whichever starts first).
"""

from __future__ import annotations

import json

import zenoh

from ..errors import UserError
from .topics import Topic

RETRY_MS = {"period_init_ms": 100, "period_max_ms": 500, "period_increase_factor": 2}


def session_config(*, listen: list[str] | None = None, connect: list[str] | None = None) -> zenoh.Config:
    """The JSON5 configuration of docs/design.md ("Runtime"), as a zenoh.Config."""
    cfg = {
        "mode": "peer",
        "listen": {"endpoints": listen or []},
        "connect": {"endpoints": connect or [], "timeout_ms": -1, "exit_on_failure": False, "retry": RETRY_MS},
        "scouting": {"multicast": {"enabled": False}, "gossip": {"enabled": False}},
        "transport": {"link": {"tx": {"lease": 1000, "keep_alive": 4}}},
    }
    return zenoh.Config.from_json5(json.dumps(cfg))


def open_session(*, listen: list[str] | None = None, connect: list[str] | None = None) -> zenoh.Session:
    """A session, or a UserError naming the endpoint when it cannot listen (port taken, bad syntax)."""
    try:
        return zenoh.open(session_config(listen=listen, connect=connect))
    except zenoh.ZError as exc:
        where = ", ".join(listen or connect or [])
        raise UserError(f"cannot open a zenoh session on {where} ({exc}); choose another endpoint or "
                        "--port-base") from None


def reliable_publisher(session: zenoh.Session, topic: Topic) -> zenoh.Publisher:
    """A publisher for a stream the log must hold whole: reliable, congestion control BLOCK."""
    return session.declare_publisher(topic.key, congestion_control=zenoh.CongestionControl.BLOCK,
                                     reliability=zenoh.Reliability.RELIABLE)
