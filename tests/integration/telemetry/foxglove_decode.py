"""Decoding Foxglove protobuf messages from the schema a file or a server carries (test helper:
only the schema bytes are used, never the project's encoder)."""

from __future__ import annotations

from typing import Any

from google.protobuf import descriptor_pb2, descriptor_pool, message_factory


def decoder(schema_name: str, schema_data: bytes) -> Any:
    """A function bytes -> protobuf message for the type ``schema_name`` in a FileDescriptorSet."""
    fds = descriptor_pb2.FileDescriptorSet.FromString(schema_data)
    pool = descriptor_pool.DescriptorPool()
    for f in fds.file:
        pool.Add(f)
    cls = message_factory.GetMessageClass(pool.FindMessageTypeByName(schema_name))
    return cls.FromString
