"""Everything on the wire, defined once: protobuf messages, zenoh keys, MAVLink ids and ports, the codecs."""
