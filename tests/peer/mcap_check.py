#!/usr/bin/env python3
"""Peer check: the official MCAP reader decodes every message of a flight log.

Usage:
    python3 tests/peer/mcap_check.py LOG.mcap [--partial] OUT.json

Reads LOG with the `mcap` package (`mcap.reader.make_reader`; with --partial, the
non-seeking reader, which reads a file cut short up to its last complete record) and decodes
every message with decoder factories: `mcap-protobuf-support` for the protobuf channels (the
Foxglove schemas), and for JSON channels a decoder that parses the message and validates it
against the channel's declared JSON Schema with `jsonschema` (Draft 7, as declared). Any
message that fails to decode or validate, and any channel of another encoding, is an error.

Writes OUT: {"topics": {topic: count}, "encodings": {topic: [message_encoding, schema
encoding, schema name]}, "frames": {message name: count} (from the raw MAVLink channels,
both ways), "location": the last LocationFix's latitude and longitude, "tf": the last
FrameTransforms' first [parent, child], "attachments": [names], "metadata": {name: {key:
value}}}. Exit 1 with
`FAIL: reason` on stdout when anything does not decode.
"""

import json
import sys
from collections import Counter

import jsonschema
from mcap.decoder import DecoderFactory
from mcap.reader import NonSeekingReader, make_reader
from mcap_protobuf.decoder import DecoderFactory as ProtobufDecoderFactory


class JsonSchemaDecoderFactory(DecoderFactory):
    """Decodes `json` messages and validates each against its channel's JSON Schema."""

    def __init__(self):
        self.validators = {}

    def decoder_for(self, message_encoding, schema):
        if message_encoding != "json":
            return None
        if schema is None or schema.encoding != "jsonschema":
            raise ValueError("a json channel without a jsonschema schema")
        if schema.id not in self.validators:
            doc = json.loads(schema.data)
            cls = jsonschema.validators.validator_for(doc, default=jsonschema.Draft7Validator)
            cls.check_schema(doc)
            self.validators[schema.id] = cls(doc)
        validator = self.validators[schema.id]

        def decode(data):
            msg = json.loads(data)
            validator.validate(msg)
            return msg

        return decode


def main():
    args = [a for a in sys.argv[1:] if not a.startswith("--")]
    partial = "--partial" in sys.argv
    if len(args) != 2:
        print(__doc__)
        return 2
    log, out = args
    factories = [ProtobufDecoderFactory(), JsonSchemaDecoderFactory()]
    with open(log, "rb") as f:
        if partial:
            reader = NonSeekingReader(f, decoder_factories=factories, validate_crcs=True)
        else:
            reader = make_reader(f, decoder_factories=factories, validate_crcs=True)
        topics = Counter()
        frames = Counter()
        location, tf = None, None
        encodings = {}
        try:
            # In file order: sorting by log time would read to the end first.
            for schema, channel, message, decoded in reader.iter_decoded_messages(log_time_order=False):
                topics[channel.topic] += 1
                encodings[channel.topic] = [
                    channel.message_encoding,
                    schema.encoding if schema else "",
                    schema.name if schema else "",
                ]
                if channel.topic in ("/mavlink/in", "/mavlink/out"):
                    frames[decoded["name"]] += 1
                elif channel.topic == "/vehicle/location":
                    location = {"latitude": decoded.latitude, "longitude": decoded.longitude}
                elif channel.topic == "/tf":
                    tf = [decoded.transforms[0].parent_frame_id, decoded.transforms[0].child_frame_id]
        except Exception as e:  # noqa: BLE001 - every failure is reported as a FAIL line
            if not partial:
                print(f"FAIL: {type(e).__name__}: {e}")
                return 1
            # A file cut short ends in an incomplete record: what came before it counts.
            if not topics:
                print(f"FAIL: nothing decoded before {type(e).__name__}: {e}")
                return 1
        attachments, metadata = [], {}
        if not partial:
            f.seek(0)
            r = make_reader(f)
            attachments = [a.name for a in r.iter_attachments()]
            metadata = {m.name: dict(m.metadata) for m in r.iter_metadata()}
    with open(out, "w") as o:
        json.dump(
            {
                "topics": topics,
                "encodings": encodings,
                "frames": frames,
                "location": location,
                "tf": tf,
                "attachments": attachments,
                "metadata": metadata,
            },
            o,
            indent=1,
            sort_keys=True,
        )
    print(f"decoded {sum(topics.values())} messages on {len(topics)} topics")
    return 0


if __name__ == "__main__":
    sys.exit(main())
