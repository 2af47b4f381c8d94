#!/usr/bin/env python3
"""An independent client of the live view (Foxglove WebSocket protocol).

Connects to ws://ADDR with the subprotocol foxglove.sdk.v1, reads the
server's serverInfo and its channel advertisements, checks that the server
is read-only (no clientPublish capability, and a channel the client
advertises is refused), subscribes to TOPIC and waits for COUNT binary
messageData frames. The first payload is decoded with the channel's own
advertised schema: JSON for json channels, the advertised protobuf
FileDescriptorSet for protobuf channels (so the schema the server sends is
checked too, without Foxglove's generated classes).

Prints one JSON summary on stdout; exits 0 if every check passed, 1
otherwise (the summary then carries "error").

Usage: live_client.py ADDR TOPIC [--count N] [--timeout S] [--require-topic T ...]
"""

import argparse
import base64
import json
import struct
import sys
import time

from websockets.exceptions import ConnectionClosed
from websockets.sync.client import connect

SUBPROTOCOL = "foxglove.sdk.v1"
MESSAGE_DATA = 0x01


class Failure(Exception):
    pass


def connect_until(uri, deadline):
    """Connects, retrying while the server is not up yet."""
    last = None
    while time.monotonic() < deadline:
        try:
            return connect(
                uri,
                subprotocols=[SUBPROTOCOL],
                open_timeout=2,
                close_timeout=1,
                max_size=None,
                compression=None,
            )
        except (OSError, TimeoutError) as e:
            last = e
            time.sleep(0.1)
    raise Failure(f"cannot connect to {uri}: {last}")


def decode_protobuf(channel, payload):
    """Decodes `payload` with the FileDescriptorSet the server advertised."""
    from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
    from google.protobuf.json_format import MessageToDict

    files = descriptor_pb2.FileDescriptorSet()
    files.ParseFromString(base64.b64decode(channel["schema"]))
    pool = descriptor_pool.DescriptorPool()
    for f in files.file:
        pool.Add(f)
    cls = message_factory.GetMessageClass(pool.FindMessageTypeByName(channel["schemaName"]))
    message = cls()
    message.ParseFromString(payload)
    return MessageToDict(message)


def decode(channel, payload):
    if channel["encoding"] == "json":
        return json.loads(payload)
    if channel["encoding"] == "protobuf" and channel.get("schemaEncoding") == "protobuf":
        return decode_protobuf(channel, payload)
    return {"bytes": len(payload)}


class Session:
    def __init__(self, ws):
        self.ws = ws
        self.server_info = None
        self.channels = {}  # id -> advertised channel
        self.statuses = []
        self.frames = []  # (subscription id, log time, payload)

    def pump(self, deadline):
        """Handles one frame; False at the deadline."""
        left = deadline - time.monotonic()
        if left <= 0:
            return False
        try:
            frame = self.ws.recv(timeout=left)
        except TimeoutError:
            return False
        except ConnectionClosed as e:
            raise Failure(f"the server closed the connection: {e}")
        if isinstance(frame, bytes):
            if len(frame) < 13 or frame[0] != MESSAGE_DATA:
                raise Failure(f"unexpected binary frame (opcode {frame[:1].hex()})")
            sub, log_time = struct.unpack_from("<IQ", frame, 1)
            self.frames.append((sub, log_time, frame[13:]))
            return True
        message = json.loads(frame)
        op = message.get("op")
        if op == "serverInfo":
            self.server_info = message
        elif op == "advertise":
            for c in message["channels"]:
                self.channels[c["id"]] = c
        elif op == "unadvertise":
            for i in message["channelIds"]:
                self.channels.pop(i, None)
        elif op == "status":
            self.statuses.append(message)
        return True

    def wait(self, deadline, done, what):
        while not done():
            if not self.pump(deadline):
                raise Failure(f"timed out waiting for {what}")

    def topics(self):
        return sorted(c["topic"] for c in self.channels.values())

    def channel_of(self, topic):
        return next((c for c in self.channels.values() if c["topic"] == topic), None)


def check_read_only(session, deadline):
    """The server must not offer clientPublish and must refuse a client channel."""
    capabilities = session.server_info.get("capabilities", [])
    if "clientPublish" in capabilities:
        raise Failure(f"the server advertises clientPublish: {capabilities}")
    advertise = {
        "op": "advertise",
        "channels": [{"id": 1, "topic": "/live_client/probe", "encoding": "json", "schemaName": "probe"}],
    }
    session.ws.send(json.dumps(advertise))
    refused = lambda: any("clientPublish" in s.get("message", "") for s in session.statuses)
    session.wait(deadline, refused, "the server to refuse a client channel")


def run(args, sessions):
    deadline = time.monotonic() + args.timeout
    ws = connect_until(f"ws://{args.addr}", deadline)
    with ws:
        if ws.subprotocol != SUBPROTOCOL:
            raise Failure(f"the server chose subprotocol {ws.subprotocol!r}")
        session = Session(ws)
        sessions.append(session)
        session.wait(deadline, lambda: session.server_info is not None, "serverInfo")
        check_read_only(session, deadline)
        wanted = [args.topic, *args.require_topic]
        session.wait(
            deadline,
            lambda: all(session.channel_of(t) for t in wanted),
            f"advertisements of {wanted}",
        )
        channel = session.channel_of(args.topic)
        subscribe = {"op": "subscribe", "subscriptions": [{"id": 1, "channelId": channel["id"]}]}
        ws.send(json.dumps(subscribe))
        received = lambda: sum(1 for f in session.frames if f[0] == 1) >= args.count
        session.wait(deadline, received, f"{args.count} messages on {args.topic}")
        mine = [f for f in session.frames if f[0] == 1]
        return {
            "ok": True,
            "server": session.server_info.get("name"),
            "subprotocol": ws.subprotocol,
            "capabilities": session.server_info.get("capabilities", []),
            "client_publish_refused": True,
            "channels": session.topics(),
            "topic": args.topic,
            "schema_name": channel.get("schemaName"),
            "encoding": channel["encoding"],
            "messages": len(mine),
            "log_times_increase": all(a[1] <= b[1] for a, b in zip(mine, mine[1:])),
            "first_payload": decode(channel, mine[0][2]),
        }


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("addr", help="the server's ip:port")
    parser.add_argument("topic", help="the topic to subscribe to")
    parser.add_argument("--count", type=int, default=10, help="messages to receive (default 10)")
    parser.add_argument("--timeout", type=float, default=20.0, help="seconds for everything")
    parser.add_argument(
        "--require-topic", action="append", default=[], help="a topic that must be advertised"
    )
    args = parser.parse_args()
    sessions = []
    try:
        summary = run(args, sessions)
    except Failure as e:
        seen = {"channels": sessions[0].topics(), "frames": len(sessions[0].frames)} if sessions else {}
        print(json.dumps({"ok": False, "error": str(e), **seen}))
        sys.exit(1)
    print(json.dumps(summary))


if __name__ == "__main__":
    main()
