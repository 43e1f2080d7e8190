"""A live view of a run for Foxglove: foxglove-sdk's WebSocket server on a Context of its own.

It gets a thinned copy of what the run's MCAP gets: the per-tick channels (truth, /tf, controller
outputs) every LIVE_EVERY-th tick (10 Hz of simulated time at the default 100 Hz), the cables, the
events, and the plan again every PLAN_EVERY_NS so a viewer that connects late still draws it; no MAVLink
(42 000 frames in a quick flight; the MCAP has them). Every message to a client costs CPU in this
process and in the viewer, on the cores the lockstep pair uses: a client fed every tick slowed the
lockstep by about a fifth, so the view is thinned (docs/benchmarks.md, "Review"). The simulated time
is broadcast as the viewer's clock (the Time capability). Loopback only.
"""

from __future__ import annotations

import foxglove
from foxglove.websocket import Capability

from .channels import ProtobufChannels

LIVE_HOST = "127.0.0.1"
LIVE_EVERY = 10  # ticks between two live samples of a per-tick channel
PLAN_EVERY_NS = 5 * 10**9  # simulated time between two sends of the plan


class LiveView:
    """The served channels (protobuf bytes), a clock, and the plan kept for re-sending."""

    def __init__(self, port: int, name: str, channels: list[tuple[str, str, bytes]]) -> None:
        """channels: (topic, schema name, schema data) of every channel known in advance, made before the server
        starts: a channel made while a client connects can reach it advertised yet unknown to its session
        ("Unknown channel ID" on subscribing, seen here), so no stream the view serves is made on first use."""
        self._context = foxglove.Context()
        made = ProtobufChannels(self._context)
        self._served = {topic: made.get(topic, schema_name, schema_data).base
                        for topic, schema_name, schema_data in channels}
        self._server = foxglove.start_server(name=name, host=LIVE_HOST, port=port, capabilities=[Capability.Time],
                                             context=self._context)
        self._plan: tuple[str, bytes] | None = None
        self._plan_sent_ns = 0

    @property
    def url(self) -> str:
        """Where a Foxglove client connects."""
        return f"ws://{LIVE_HOST}:{self._server.port}"

    def log(self, topic: str, data: bytes, ns: int) -> None:
        """Serve one message on a served topic (clients subscribed to it get it); other topics are not served."""
        channel = self._served.get(topic)
        if channel is not None:
            channel.log(data, ns, None)

    def set_plan(self, topic: str, data: bytes) -> None:
        """The plan: served now and again every PLAN_EVERY_NS of simulated time."""
        self._plan = (topic, data)
        self.log(*self._plan, 0)

    def clock(self, ns: int) -> None:
        """The simulated time reached: the viewer's clock, and the plan when it is due again."""
        self._server.broadcast_time(ns)
        if self._plan is not None and ns - self._plan_sent_ns >= PLAN_EVERY_NS:
            self.log(*self._plan, ns)
            self._plan_sent_ns = ns

    def stop(self) -> None:
        """Close every connection and the server."""
        self._server.stop()
