#!/usr/bin/env python3
"""Independent check of a swarm recording with the Python MCAP reader.

Reads FILE.mcap (and its split continuations, when given several files)
without any swarm code: every bus channel (JSON with a `swarm.<Type>.v<N>`
JSON Schema) must carry messages that validate against the channel's own
schema; the view channels (Foxglove protobuf) must decode with their own
descriptors; the latest `/view/scene` must hold the scenario's obstacles
(positions from the `swarm.scenario` metadata's TOML) and one entity per
robot. Prints JSON on stdout:

    {"files": [...], "bus_messages": N, "topics": {topic: count},
     "schemas": {topic: schema}, "metadata": {record: {...}},
     "scene": {"obstacles": [[x, y], ...], "robots": n} | null,
     "alert_changes": [{"robot": r, "id": {...}, "change": c}, ...],
     "errors": ["...", ...]}

Exit status: 0 when `errors` is empty, 1 otherwise, 2 when a file cannot
be read as MCAP at all. With --allow-truncated, a file that ends without its
footer is read up to its last complete record instead of failing.
"""

import argparse
import json
import re
import sys
import tomllib

import jsonschema
from mcap.reader import NonSeekingReader, SeekingReader
from mcap_protobuf.decoder import DecoderFactory

WIRE_SCHEMA = re.compile(r"^swarm\.[A-Za-z]+\.v[0-9]+$")
SCENE_TOPIC = "/view/scene"


def read_file(path, allow_truncated, out):
    """Adds the messages of one MCAP file to `out`: through its summary
    when it has one, else (cut short) streamed from the start."""
    validators = {}
    decoder_factory = DecoderFactory()
    decoders = {}
    with open(path, "rb") as f:
        try:
            reader = SeekingReader(f, decoder_factories=[decoder_factory])
            reader.get_summary()
            for record in reader.iter_metadata():
                out["metadata"].setdefault(record.name, dict(record.metadata))
        except Exception:  # no footer or summary: the file was cut short
            f.seek(0)
            reader = NonSeekingReader(f, decoder_factories=[decoder_factory])
            read_metadata_linear(path, out)
        try:
            for schema, channel, message in reader.iter_messages(log_time_order=False):
                check_message(schema, channel, message, validators, decoders, decoder_factory, out)
        except Exception as e:  # a file cut short ends in an incomplete record
            if not allow_truncated:
                out["errors"].append(f"{path}: {type(e).__name__}: {e}")
            else:
                out["truncated"].append(path)


def read_metadata_linear(path, out):
    """The metadata records of a file without a summary (cut short)."""
    from mcap.stream_reader import StreamReader
    from mcap.records import Metadata

    with open(path, "rb") as f:
        try:
            for record in StreamReader(f, skip_magic=False).records:
                if isinstance(record, Metadata):
                    out["metadata"].setdefault(record.name, dict(record.metadata))
        except Exception:
            pass


def check_message(schema, channel, message, validators, decoders, factory, out):
    topic = channel.topic
    if schema is None:
        out["errors"].append(f"{topic}: channel without a schema")
        return
    out["schemas"][topic] = schema.name
    if channel.message_encoding == "json" and schema.encoding == "jsonschema":
        if not WIRE_SCHEMA.match(schema.name):
            out["errors"].append(f"{topic}: JSON channel with schema {schema.name}")
            return
        validator = validators.get(channel.id)
        if validator is None:
            schema_doc = json.loads(schema.data)
            cls = jsonschema.validators.validator_for(schema_doc)
            cls.check_schema(schema_doc)
            validator = validators[channel.id] = cls(schema_doc)
        try:
            decoded = json.loads(message.data)
            validator.validate(decoded)
        except (jsonschema.ValidationError, ValueError) as e:
            out["errors"].append(f"{topic} seq {message.sequence}: {str(e).splitlines()[0]}")
        else:
            if topic.endswith("/station/alerts"):
                out["alert_changes"].append(
                    {"robot": decoded["header"]["robot"], "id": decoded["id"],
                     "change": decoded["change"]}
                )
        out["topics"][topic] = out["topics"].get(topic, 0) + 1
        out["bus_messages"] += 1
    elif channel.message_encoding == "protobuf" and schema.encoding == "protobuf":
        decode = decoders.get(schema.id)
        if decode is None:
            decode = decoders[schema.id] = factory.decoder_for("protobuf", schema)
        try:
            decoded = decode(message.data)
        except Exception as e:
            out["errors"].append(f"{topic}: protobuf does not decode: {e}")
            return
        out["view_topics"][topic] = out["view_topics"].get(topic, 0) + 1
        if topic == SCENE_TOPIC:
            out["last_scene"] = decoded
    else:
        out["errors"].append(
            f"{topic}: unexpected encoding {channel.message_encoding}/{schema.encoding}"
        )


def check_scene(out):
    """The latest scene against the scenario of the metadata."""
    scene = out.pop("last_scene", None)
    toml_text = out["metadata"].get("swarm.scenario", {}).get("toml")
    if scene is None:
        out["errors"].append(f"no {SCENE_TOPIC} message")
        return None
    if toml_text is None:
        out["errors"].append("no swarm.scenario metadata")
        return None
    scenario = tomllib.loads(toml_text)
    entities = {e.id: e for e in scene.entities}
    obstacles = []
    if "obstacles" in entities:
        # Each obstacle is a safety disc and a dark disc at the same position.
        cylinders = entities["obstacles"].cylinders
        obstacles = [[c.pose.position.x, c.pose.position.y] for c in cylinders[1::2]]
    robots = sum(1 for name in entities if re.fullmatch(r"robot [0-9]+", name))
    want_obstacles = [list(map(float, o["position"])) for o in scenario.get("obstacles", [])]
    close = len(obstacles) == len(want_obstacles) and all(
        abs(a[0] - b[0]) < 1e-6 and abs(a[1] - b[1]) < 1e-6
        for a, b in zip(sorted(obstacles), sorted(want_obstacles))
    )
    if not close:
        out["errors"].append(f"scene obstacles {obstacles}, scenario has {want_obstacles}")
    if robots != len(scenario.get("robots", [])):
        out["errors"].append(f"scene has {robots} robots, scenario {len(scenario['robots'])}")
    return {"obstacles": obstacles, "robots": robots}


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("files", nargs="+", help="the recording's files, in order")
    parser.add_argument("--allow-truncated", action="store_true")
    parser.add_argument("--no-scene", action="store_true", help="skip the scene check")
    args = parser.parse_args()
    out = {
        "files": args.files,
        "bus_messages": 0,
        "topics": {},
        "view_topics": {},
        "schemas": {},
        "metadata": {},
        "truncated": [],
        "alert_changes": [],
        "errors": [],
    }
    for path in args.files:
        try:
            read_file(path, args.allow_truncated, out)
        except Exception as e:
            print(f"{path}: not readable as MCAP: {type(e).__name__}: {e}", file=sys.stderr)
            return 2
    out["scene"] = None if args.no_scene else check_scene(out)
    out.pop("last_scene", None)
    print(json.dumps(out, indent=1, sort_keys=True))
    return 1 if out["errors"] else 0


if __name__ == "__main__":
    sys.exit(main())
