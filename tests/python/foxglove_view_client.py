#!/usr/bin/env python3
"""An independent viewer of lunar-targetd's live view (issue 18).

Speaks Foxglove's WebSocket protocol (subprotocol `foxglove.sdk.v1`) with the `websockets`
package, subscribes to every advertised channel, and decodes what comes: JSON channels with
`json`, protobuf channels with Google's `protobuf` package built from the FileDescriptorSet the
server advertises (so nothing here knows Foxglove's message layouts). Prints one line `ready`
once subscribed (its first housekeeping message has come), then, when it has seen a scene entity named `--entity` and at least one
telemetry message of that request (or on timeout), one JSON summary on stdout and exits.

--stall: subscribe, then never read again (a viewer that hangs), until killed.
"""

import argparse
import asyncio
import base64
import json
import struct
import sys

import websockets
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory


def protobuf_class(schema_name, schema_b64):
    fds = descriptor_pb2.FileDescriptorSet.FromString(base64.b64decode(schema_b64))
    pool = descriptor_pool.DescriptorPool()
    for f in fds.file:
        pool.Add(f)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(schema_name))


def entity_summary(e):
    lines = [{"points": [[p.x, p.y, p.z] for p in l.points]} for l in e.lines]
    spheres = [
        {"centre": [s.pose.position.x, s.pose.position.y, s.pose.position.z], "diameter": s.size.x}
        for s in e.spheres
    ]
    arrows = [[a.pose.position.x, a.pose.position.y, a.pose.position.z] for a in e.arrows]
    return {"id": e.id, "frame_id": e.frame_id, "lines": lines, "spheres": spheres, "arrows": arrows}


async def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--url", required=True)
    ap.add_argument("--entity", default=None, help="scene entity id to wait for, e.g. request/r1")
    ap.add_argument("--timeout", type=float, default=60.0)
    ap.add_argument("--stall", action="store_true")
    args = ap.parse_args()

    async with websockets.connect(
        args.url, subprotocols=["foxglove.sdk.v1"], max_size=None, open_timeout=args.timeout
    ) as ws:
        channels = {}
        server_name = None
        # serverInfo, then advertise (every channel exists when the daemon starts).
        while len(channels) < 4:
            msg = json.loads(await asyncio.wait_for(ws.recv(), args.timeout))
            if msg["op"] == "serverInfo":
                server_name = msg.get("name")
            elif msg["op"] == "advertise":
                for c in msg["channels"]:
                    channels[c["id"]] = c
        subs = {i + 1: c for i, c in enumerate(channels.values())}
        await ws.send(
            json.dumps({"op": "subscribe", "subscriptions": [{"id": s, "channelId": c["id"]} for s, c in subs.items()]})
        )
        # The protocol does not acknowledge a subscription: the first housekeeping message (the
        # daemon publishes one every period) shows the server has taken it.
        hk_sub = next(s for s, c in subs.items() if c["topic"] == "/housekeeping")
        while True:
            m = await asyncio.wait_for(ws.recv(), args.timeout)
            if isinstance(m, bytes) and m[0] == 1 and struct.unpack_from("<I", m, 1)[0] == hk_sub:
                break
        print("ready", flush=True)
        if args.stall:
            await asyncio.sleep(3600)
            return

        decoders = {}
        for s, c in subs.items():
            if c["encoding"] == "protobuf":
                cls = protobuf_class(c["schemaName"], c["schema"])
                decoders[s] = lambda b, cls=cls: cls.FromString(b)
            else:
                decoders[s] = lambda b: json.loads(b)
        seen = {c["topic"]: 0 for c in channels.values()}
        entities, telemetry, housekeeping, logs = {}, [], [], []
        want = args.entity
        rid = want.split("/", 1)[1] if want else None

        def done():
            return want in entities and any(t["request_id"] == rid for t in telemetry) and housekeeping

        async def read():
            while not done():
                m = await ws.recv()
                if isinstance(m, str):
                    continue
                if m[0] != 1:  # 1: message data
                    continue
                sub, log_time = struct.unpack_from("<IQ", m, 1)
                topic = subs[sub]["topic"]
                seen[topic] += 1
                decoded = decoders[sub](m[13:])
                if topic == "/scene":
                    for e in decoded.entities:
                        entities[e.id] = entity_summary(e)
                elif topic == "/targeting/telemetry":
                    telemetry.append(decoded)
                elif topic == "/housekeeping":
                    housekeeping.append(decoded)
                elif topic == "/events":
                    logs.append({"name": decoded.name, "message": decoded.message, "level": decoded.level})

        timed_out = False
        try:
            await asyncio.wait_for(read(), args.timeout)
        except asyncio.TimeoutError:
            timed_out = True
        print(
            json.dumps(
                {
                    "server_name": server_name,
                    "subprotocol": ws.subprotocol,
                    "channels": [
                        {k: c.get(k) for k in ("topic", "encoding", "schemaName", "schemaEncoding")}
                        for c in channels.values()
                    ],
                    "messages_per_topic": seen,
                    "entities": entities,
                    "telemetry": telemetry,
                    "housekeeping": housekeeping[-1] if housekeeping else None,
                    "logs": logs,
                    "timed_out": timed_out,
                }
            ),
            flush=True,
        )


if __name__ == "__main__":
    try:
        asyncio.run(main())
    except KeyboardInterrupt:
        sys.exit(130)
