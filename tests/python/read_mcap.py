#!/usr/bin/env python3
"""An independent reader of lunar-targetd recordings: the Python `mcap` package with CRC
validation on (chunk and data-section CRCs), reading every message, the metadata record and the
config attachment. Prints a JSON summary; exit status 1 when the file does not validate."""

import json
import sys
from collections import Counter

from mcap.reader import make_reader

try:  # zstd chunks need the decompressor registered by mcap's zstd support
    import zstandard  # noqa: F401
except ImportError:
    pass


def main() -> int:
    path = sys.argv[1]
    with open(path, "rb") as f:
        reader = make_reader(f, validate_crcs=True)
        topics = Counter()
        schemas = {}
        encodings = set()
        sequences = []
        for schema, channel, message in reader.iter_messages():
            topics[channel.topic] += 1
            encodings.add(channel.message_encoding)
            if schema is not None:
                schemas[schema.name] = schema.encoding
            sequences.append(message.sequence)
        metadata = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
        attachments = {a.name: a.data.decode("utf-8", "replace") for a in reader.iter_attachments()}
        summary = reader.get_summary()
        statistics = summary.statistics if summary else None
    out = {
        "messages": sum(topics.values()),
        "topics": dict(topics),
        "schemas": schemas,
        "message_encodings": sorted(encodings),
        "metadata": metadata,
        "attachments": sorted(attachments),
        "config_toml": attachments.get("config.toml", ""),
        "sequences_unique": len(set(sequences)) == len(sequences),
        "statistics_message_count": statistics.message_count if statistics else None,
    }
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
