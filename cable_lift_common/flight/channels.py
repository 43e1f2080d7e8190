"""A foxglove Context's protobuf channels by topic, each made on first use (the run's MCAP and its live view)."""

from __future__ import annotations

import foxglove


class ProtobufChannels:
    """Channels carrying protobuf bytes, one per topic, with the schema given when first asked for."""

    def __init__(self, context: foxglove.Context) -> None:
        self._context = context
        self._channels: dict[str, foxglove.Channel] = {}

    def get(self, topic: str, schema_name: str, schema_data: bytes) -> foxglove.Channel:
        """The topic's channel, made now if it is new."""
        channel = self._channels.get(topic)
        if channel is None:
            schema = foxglove.Schema(name=schema_name, encoding="protobuf", data=schema_data)
            channel = foxglove.Channel(topic, schema=schema, message_encoding="protobuf", context=self._context)
            self._channels[topic] = channel
        return channel
