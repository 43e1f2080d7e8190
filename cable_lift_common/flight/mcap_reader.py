"""Reading a run's MCAP back, including one cut short by a crash, and decoding any protobuf channel from it.

Messages stream in file order through mcap's NonSeekingReader, the one reader that yields every
complete chunk of a file without footer (docs: interop notes, section 3); protobuf messages decode
from the FileDescriptorSet stored in their schema, with no project code.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from functools import cache
from pathlib import Path
from typing import IO, Any, NamedTuple

from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
from mcap.exceptions import EndOfFile, RecordLengthLimitExceeded
from mcap.reader import NonSeekingReader, make_reader


class McapMessage(NamedTuple):
    """One logged message: topic, schema name ("" without schema), log time in ns, encoded bytes."""

    topic: str
    schema_name: str
    log_time_ns: int
    data: bytes


class _WholeReads:
    """A file whose short reads raise EndOfFile, so a record cut by the end of the file is never parsed."""

    def __init__(self, f: IO[bytes]) -> None:
        self._f = f

    def read(self, n: int) -> bytes:
        """Exactly n bytes, or EndOfFile."""
        data = self._f.read(n)
        if len(data) < n:
            raise EndOfFile()
        return data


class McapMessages:
    """The messages of one MCAP file in file order; after iterating, `truncated` says the file ended early.

    `schemas` maps each schema name met so far to its data (for `decode_with_schema`).
    """

    def __init__(self, path: str | Path, topics: Iterable[str] | None = None) -> None:
        self.path = Path(path)
        self.topics = None if topics is None else set(topics)
        self.truncated = False
        self.schemas: dict[str, bytes] = {}

    def __iter__(self) -> Iterator[McapMessage]:
        """Every message of the complete chunks; a missing footer or a cut record sets `truncated`.

        A finished file is read through its index (only the chunks and messages of the topics asked
        for: a third faster on a flight's truth and control); one without a summary, message by message.
        """
        with self.path.open("rb") as f:
            try:
                indexed = make_reader(f)
                summary = indexed.get_summary()
            except Exception:  # no footer or a cut summary: the file did not finish
                summary = None
            if summary is not None and summary.chunk_indexes:
                for schema, channel, message in indexed.iter_messages(topics=self.topics, log_time_order=False):
                    yield self._message(schema, channel, message)
                return
            f.seek(0)
            reader = NonSeekingReader(_WholeReads(f))
            try:
                for schema, channel, message in reader.iter_messages(topics=self.topics, log_time_order=False):
                    yield self._message(schema, channel, message)
            except (EndOfFile, RecordLengthLimitExceeded):
                self.truncated = True

    def _message(self, schema: Any, channel: Any, message: Any) -> McapMessage:
        """One record as a McapMessage, noting its schema for `decode_with_schema`."""
        name = schema.name if schema is not None else ""
        if schema is not None:
            self.schemas.setdefault(name, schema.data)
        return McapMessage(channel.topic, name, message.log_time, message.data)


def read_messages(path: str | Path, topics: Iterable[str] | None = None) -> McapMessages:
    """The messages of an MCAP file (optionally only some topics), readable even when the writer was killed."""
    return McapMessages(path, topics)


def read_metadata(path: str | Path) -> dict[str, dict[str, str]]:
    """The file's metadata records by name (the recorder writes "run" and "mission" first), also from a file
    whose writer was killed."""
    found: dict[str, dict[str, str]] = {}
    with Path(path).open("rb") as f:
        try:
            for record in make_reader(f).iter_metadata():
                found[record.name] = dict(record.metadata)
            return found
        except Exception:  # no footer or a cut summary: stream the records instead
            pass
        f.seek(0)
        try:
            for record in NonSeekingReader(_WholeReads(f)).iter_metadata():
                found[record.name] = dict(record.metadata)
        except (EndOfFile, RecordLengthLimitExceeded):
            pass
    return found


def _add_files(pool: descriptor_pool.DescriptorPool, fds: descriptor_pb2.FileDescriptorSet) -> None:
    """Add every file of a set to a pool, each after the files it imports."""
    pending = {f.name: f for f in fds.file}

    def add(name: str) -> None:
        file = pending.pop(name, None)
        if file is not None:
            for dependency in file.dependency:
                add(dependency)
            pool.Add(file)

    for name in list(pending):
        add(name)


@cache
def protobuf_class(schema_data: bytes, schema_name: str) -> Any:
    """The protobuf class of `schema_name` built from a FileDescriptorSet alone (its own pool: no clashes): how
    a file's schema decodes, and how a writer fills a Foxglove schema with protobuf's fast encoder."""
    fds = descriptor_pb2.FileDescriptorSet.FromString(schema_data)
    pool = descriptor_pool.DescriptorPool()
    _add_files(pool, fds)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(schema_name))


def decode_with_schema(schema_data: bytes, schema_name: str, data: bytes) -> Any:
    """Decode one protobuf message from its MCAP schema (a serialized FileDescriptorSet) and schema name."""
    return protobuf_class(bytes(schema_data), schema_name).FromString(bytes(data))
