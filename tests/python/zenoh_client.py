#!/usr/bin/env python3
"""An independent client of lunar-targetd: the Python `eclipse-zenoh` package and a postcard
encoder/decoder written by hand from proto/README.md (no Rust code, no generated bindings).

It waits for the daemon's liveliness token, sends a request (a TLI like seed-000's nominal case,
a DE421 free return, or an LOI in the CRTBP or DE421), and decodes the ack, every telemetry
message, the result, the burn command and the burn plan, as proto/README.md's
client protocol says: the ack is asked for by query before the request goes out (the daemon
holds it for the next ack), the result by query after (replied when published), so an answer
published before a subscription reached the daemon is not lost; a request the daemon cannot read
an id from is recognised on the event stream by the FNV-1a digest of its bytes. It prints what
it decoded as one JSON object on stdout; the Rust test compares that with the engine's own
answer. Exit status 0 when the request succeeded and its plan (and, for every kind but LOI, its
burn command) arrived, 2 when it was rejected before an id could be read, 3 when --verify-key is
given and the burns' Ed25519 signatures (guidance/signature/<vehicle>) do not verify over the
exact bytes received, 1 otherwise.
"""

import argparse
import json
import math
import queue
import struct
import sys
import threading

import zenoh


# ---- postcard, as proto/README.md specifies it -------------------------------------------

def varint(n: int) -> bytes:
    out = bytearray()
    while True:
        b = n & 0x7F
        n >>= 7
        if n:
            out.append(b | 0x80)
        else:
            out.append(b)
            return bytes(out)


def zigzag(n: int) -> int:
    return (n << 1) ^ (n >> 63)


def string(s: str) -> bytes:
    b = s.encode("utf-8")
    return varint(len(b)) + b


def f64(x: float) -> bytes:
    return struct.pack("<d", x)


def option(value, encode) -> bytes:
    return b"\x00" if value is None else b"\x01" + encode(value)


def header(sequence: int, stamp_ns: int, source: str) -> bytes:
    return varint(1) + varint(sequence) + varint(zigzag(stamp_ns)) + string(source)


def request_prefix(request_id: str, vehicle: str) -> bytes:
    """TargetRequestMsg::V1 up to its spec: envelope, header, ids, no deadline."""
    return (
        varint(0)  # TargetRequestMsg::V1
        + header(0, 0, "py-client")
        + string(request_id)
        + string(vehicle)
        + option(None, None)  # deadline_ns
    )


def tli_request(request_id: str, vehicle: str) -> bytes:
    """TargetRequestMsg::V1 for seed-000's nominal case (proto/README.md, worked example)."""
    return (
        request_prefix(request_id, vehicle)
        + varint(0)  # TargetSpec::Tli
        + varint(0)  # TliDeparture::Coplanar
        + f64(947764800.0)  # epoch_tdb_s: 2030-01-13T00:00:00 TDB (after the wall clock: the daemon never burns in the past)
        + f64(300.0)  # parking_altitude_km
        + option(2605.5, f64)  # targets.radius_km
        + option(3.0, f64)  # targets.latitude_deg
        + option(None, None)  # targets.inclination_deg
        + varint(0)  # GravityModel::PointMass
        + varint(3)  # Corrector::Dogleg
        + option(None, None)  # branch
    )


class Reader:
    def __init__(self, data: bytes):
        self.data = data
        self.pos = 0

    def u8(self) -> int:
        b = self.data[self.pos]
        self.pos += 1
        return b

    def varint(self) -> int:
        n, shift = 0, 0
        while True:
            b = self.u8()
            n |= (b & 0x7F) << shift
            shift += 7
            if not b & 0x80:
                return n

    def i64(self) -> int:
        z = self.varint()
        return (z >> 1) ^ -(z & 1)

    def f64(self) -> float:
        (x,) = struct.unpack_from("<d", self.data, self.pos)
        self.pos += 8
        return x

    def f64x3(self):
        return [self.f64(), self.f64(), self.f64()]

    def bytes(self) -> bytes:
        n = self.varint()
        b = self.data[self.pos:self.pos + n]
        self.pos += n
        return bytes(b)

    def string(self) -> str:
        n = self.varint()
        s = self.data[self.pos:self.pos + n].decode("utf-8")
        self.pos += n
        return s

    def option(self, decode):
        tag = self.u8()
        if tag == 0:
            return None
        if tag != 1:
            raise ValueError(f"bad Option tag {tag}")
        return decode()

    def header(self) -> dict:
        return {
            "proto_version": self.varint(),
            "sequence": self.varint(),
            "stamp_ns": self.i64(),
            "source": self.string(),
        }

    def envelope(self):
        version = self.varint()
        if version != 0:
            raise ValueError(f"envelope version {version} is not v1")

    def end(self):
        if self.pos != len(self.data):
            raise ValueError(f"{len(self.data) - self.pos} trailing bytes")


ACK_STATUS = ["Accepted", "FormatError", "ValidationError", "Busy", "Duplicate", "ExecutionError", "NotOwner"]
GOAL_STATE = ["Succeeded", "Canceled", "Aborted"]


def fnv1a64(b: bytes) -> int:
    h = 0xCBF29CE484222325
    for x in b:
        h = ((h ^ x) * 0x100000001B3) & 0xFFFFFFFFFFFFFFFF
    return h


def decode_event(b: bytes) -> dict:
    r = Reader(b)
    r.envelope()
    m = {"header": r.header(), "severity": r.varint(), "code": r.string(), "message": r.string()}
    r.end()
    return m


def decode_ack(b: bytes) -> dict:
    r = Reader(b)
    r.envelope()
    m = {"header": r.header(), "request_id": r.string(), "status": ACK_STATUS[r.varint()],
         "field": r.option(r.string), "message": r.string()}
    r.end()
    return m


def decode_telemetry(b: bytes) -> dict:
    r = Reader(b)
    r.envelope()
    m = {"header": r.header(), "request_id": r.string(), "iteration": r.varint(),
         "residual_norm": r.f64(), "tolerance_ratio": r.f64(), "step_norm": r.f64(),
         "function_evaluations": r.varint(), "jacobian_evaluations": r.varint()}
    r.end()
    return m


def decode_result(b: bytes) -> dict:
    r = Reader(b)
    r.envelope()
    m = {"header": r.header(), "request_id": r.string(), "state": GOAL_STATE[r.varint()],
         "message": r.string(), "iterations": r.varint(), "propagations": r.varint()}

    def perilune():
        return {"epoch_tdb_s": r.f64(), "radius_km": r.f64(), "latitude_deg": r.f64(),
                "inclination_deg": r.f64(), "position_me_km": r.f64x3()}

    m["perilune"] = r.option(perilune)
    r.end()
    return m


def decode_burn(b: bytes) -> dict:
    r = Reader(b)
    r.envelope()
    m = {"header": r.header(), "request_id": r.string(), "vehicle": r.string(),
         "ignition_epoch_tdb_s": r.f64(), "dv_icrf_km_s": r.f64x3(), "dv_vnc_km_s": r.f64x3()}
    r.end()
    return m


def free_return_request(request_id: str, vehicle: str) -> bytes:
    """TargetRequestMsg::V1 for a DE421 free return (proto/README.md, FreeReturnSpec): a planar
    100 km circumlunar flyby on 2030-01-20T00:00:00 TDB, TLI 350 km at 0°, EEI 121 km at -6°."""
    return (
        request_prefix(request_id, vehicle)
        + varint(2)  # TargetSpec::FreeReturn
        + f64(948369600.0)  # flyby_epoch_tdb_s
        + f64(100.0) + f64(0.0) + f64(270.0)  # flyby: altitude_km, latitude_deg, azimuth_deg
        + f64(350.0) + f64(0.0)  # tli: altitude_km, flight_path_angle_deg
        + f64(121.0) + f64(-6.0)  # eei: altitude_km, flight_path_angle_deg
    )


def loi_request(request_id: str, vehicle: str, de421: bool) -> bytes:
    """TargetRequestMsg::V1 for an LOI into seed-001's example LLO, 100 km at (225°, 120°)
    (proto/README.md, LoiSpec): in the CRTBP, or in DE421 with the flyby at the seed's
    free-return epoch 2024-12-31T06:00:00 TDB and each impulse converted into a 35 kN, Isp 320 s
    finite burn delivering 20000 kg."""
    if de421:
        model = varint(1) + f64(788896800.0) + b"\x00" + b"\x00"  # De421 { epoch, earth_j2, srp }
        finite = option((35000.0, 320.0, 20000.0), lambda t: f64(t[0]) + f64(t[1]) + f64(t[2]))
    else:
        model = varint(0)  # LoiModel::Crtbp
        finite = option(None, None)
    return (
        request_prefix(request_id, vehicle)
        + varint(3)  # TargetSpec::Loi
        + f64(100.0) + f64(225.0) + f64(120.0)  # llo: altitude_km, node_longitude_deg, inclination_deg
        + model
        + finite
    )


def steered_loi_request(request_id: str, vehicle: str) -> bytes:
    """TargetRequestMsg::V1 for a steered one-burn LOI (proto/README.md, SteeredLoiSpec):
    seed-001 section 6.2.5's LLO, 100 km at (130 deg, 90 deg), the flyby at the seed's
    2024-12-31T06:00:00 TDB, no J2, no SRP, a 35 kN, Isp 320 s engine delivering 20000 kg, and
    LunarBurnCount::One."""
    return (
        request_prefix(request_id, vehicle)
        + varint(7)  # TargetSpec::SteeredLoi
        + f64(100.0) + f64(130.0) + f64(90.0)  # llo: altitude_km, node_longitude_deg, inclination_deg
        + f64(788896800.0)  # free_return_epoch_tdb_s
        + b"\x00" + b"\x00"  # earth_j2, solar_radiation_pressure
        + f64(35000.0) + f64(320.0) + f64(20000.0)  # engine: thrust_n, specific_impulse_s, delivered_mass_kg
        + varint(1)  # LunarBurnCount::One
    )


def scan_request(request_id: str, vehicle: str) -> bytes:
    """TargetRequestMsg::V1 for a 10 x 10 CRTBP LOI scan (proto/README.md, ScanSpec): node
    longitudes 180..270 deg and inclinations 90..180 deg in 10 deg steps, 100 km LLO, from the
    fixed 0Ai free return."""
    return (
        request_prefix(request_id, vehicle)
        + varint(4)  # TargetSpec::Scan
        + f64(100.0)  # llo_altitude_km
        + f64(180.0) + f64(10.0) + varint(10)  # node_longitudes: first_deg, step_deg, count
        + f64(90.0) + f64(10.0) + varint(10)  # inclinations
        + varint(0)  # ScanFreeReturn::Fixed
    )


def de421_scan_request(request_id: str, vehicle: str) -> bytes:
    """TargetRequestMsg::V1 for a 1 x 2 DE421 LOI scan (proto/README.md, De421ScanSpec): node
    longitude 225 deg, inclinations 110 and 120 deg, 100 km LLO, the flyby at seed-001's
    2024-12-31T06:00:00 TDB, no J2, no SRP."""
    return (
        request_prefix(request_id, vehicle)
        + varint(6)  # TargetSpec::De421Scan
        + f64(100.0)  # llo_altitude_km
        + f64(225.0) + f64(10.0) + varint(1)  # node_longitudes: first_deg, step_deg, count
        + f64(110.0) + f64(10.0) + varint(2)  # inclinations
        + f64(788896800.0)  # free_return_epoch_tdb_s
        + b"\x00" + b"\x00"  # earth_j2, solar_radiation_pressure
    )


def map_request(request_id: str, vehicle: str) -> bytes:
    """TargetRequestMsg::V1 for a 5 x 5 CRTBP feasibility map (proto/README.md,
    FeasibilityMapSpec): flyby 100 km, latitudes -20..20 deg and azimuths 250..290 deg in 10 deg
    steps, TLI 350 km at 0 deg, EEI 121 km at -6 deg."""
    return (
        request_prefix(request_id, vehicle)
        + varint(8)  # TargetSpec::FeasibilityMap
        + f64(100.0)  # flyby_altitude_km
        + f64(-20.0) + f64(10.0) + varint(5)  # latitudes: first_deg, step_deg, count
        + f64(250.0) + f64(10.0) + varint(5)  # azimuths
        + f64(350.0) + f64(0.0)  # tli: altitude_km, flight_path_angle_deg
        + f64(121.0) + f64(-6.0)  # eei
    )


def cancel_request(request_id: str) -> bytes:
    """CancelRequestMsg::V1."""
    return varint(0) + header(1, 0, "py-client") + string(request_id)


def decode_progress(b: bytes) -> dict:
    r = Reader(b)
    r.envelope()
    m = {"header": r.header(), "request_id": r.string(), "cell_index": r.varint(), "cell_count": r.varint(),
         "node_longitude_deg": r.f64(), "inclination_deg": r.f64(), "total_dv_km_s": r.option(r.f64),
         "failure": r.option(r.string)}
    r.end()
    return m


def decode_map_cell(r) -> dict:
    """MapCell: 0 Reached {...}, 1 NotReached, 2 Canceled."""
    tag = r.varint()
    if tag == 0:
        return {"reached": {"tli_impulse_rotating_km_s": r.f64(), "round_trip_s": r.f64(),
                            "flyby_flight_path_deg": r.f64(), "eei_speed_inertial_km_s": r.f64()}}
    if tag == 1:
        return "not_reached"
    if tag == 2:
        return "canceled"
    raise ValueError(f"unknown map cell {tag}")


def decode_map_progress(b: bytes) -> dict:
    r = Reader(b)
    r.envelope()
    m = {"header": r.header(), "request_id": r.string(), "cell_index": r.varint(), "cell_count": r.varint(),
         "latitude_deg": r.f64(), "azimuth_deg": r.f64(), "cell": decode_map_cell(r)}
    r.end()
    return m


def decode_map(b: bytes) -> dict:
    r = Reader(b)
    r.envelope()

    def axis():
        return {"first_deg": r.f64(), "step_deg": r.f64(), "count": r.varint()}

    m = {"header": r.header(), "request_id": r.string(), "flyby_altitude_km": r.f64(), "latitudes": axis(),
         "azimuths": axis()}
    m["cells"] = [decode_map_cell(r) for _ in range(r.varint())]
    r.end()
    if len(m["cells"]) != m["latitudes"]["count"] * m["azimuths"]["count"]:
        raise ValueError("a map without one cell per (latitude, azimuth)")
    return m


def decode_grid(b: bytes) -> dict:
    r = Reader(b)
    r.envelope()

    def axis():
        return {"first_deg": r.f64(), "step_deg": r.f64(), "count": r.varint()}

    def cell():
        tag = r.varint()
        if tag == 0:
            return {"solved_total_dv_km_s": r.f64()}
        if tag == 1:
            return {"failed_reason_index": r.varint()}
        if tag == 2:
            return "canceled"
        raise ValueError(f"unknown cell outcome {tag}")

    m = {"header": r.header(), "request_id": r.string(), "node_longitudes": axis(), "inclinations": axis()}
    m["cells"] = [cell() for _ in range(r.varint())]
    m["reasons"] = [r.string() for _ in range(r.varint())]
    r.end()
    if len(m["cells"]) != m["node_longitudes"]["count"] * m["inclinations"]["count"]:
        raise ValueError("a grid without one outcome per cell")
    return m


BURN_FRAME = ["IcrfEarth", "IcrfMoon", "CrtbpRotatingMoon", "CrtbpRotatingEarth"]


def decode_plan(b: bytes) -> dict:
    r = Reader(b)
    r.envelope()
    m = {"header": r.header(), "request_id": r.string(), "vehicle": r.string(), "burn_count": r.varint()}

    def steering():
        law = r.varint()
        if law != 0:
            raise ValueError(f"unknown steering law {law}")
        return {"law": "Linear", "right_ascension_rad": r.f64(), "declination_rad": r.f64(),
                "right_ascension_rate_rad_s": r.f64(), "declination_rate_rad_s": r.f64()}

    def finite():
        return {"start_epoch_tdb_s": r.f64(), "duration_s": r.f64(), "thrust_n": r.f64(),
                "specific_impulse_s": r.f64(), "steering": steering(), "mass_before_kg": r.f64(),
                "mass_after_kg": r.f64()}

    burns = []
    for _ in range(r.varint()):
        burns.append({"index": r.varint(), "label": r.string(), "epoch_tdb_s": r.option(r.f64),
                      "time_from_tli_s": r.option(r.f64), "frame": BURN_FRAME[r.varint()],
                      "position_km": r.f64x3(), "velocity_km_s": r.f64x3(), "dv_km_s": r.f64x3(),
                      "dv_vnc_km_s": r.f64x3(), "finite": r.option(finite)})
    m["burns"] = burns
    r.end()
    if m["burn_count"] != len(burns) or [x["index"] for x in burns] != list(range(len(burns))):
        raise ValueError("an incomplete or misnumbered plan")
    return m


# ---- the exchange ------------------------------------------------------------------------

def decode_signature(b: bytes) -> dict:
    r = Reader(b)
    r.envelope()
    m = {"header": r.header(), "request_id": r.string(), "vehicle": r.string(), "signed_key": r.string(),
         "public_key": r.bytes(), "signature": r.bytes()}
    r.end()
    return m


def verify_signatures(public_key_hex: str, signed: dict, signatures: list) -> str | None:
    """None when every signed payload (key -> exact bytes received) has a signature by this key
    that verifies (Ed25519, RFC 8032); else the reason. The key is the consumer's own copy."""
    from cryptography.exceptions import InvalidSignature
    from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PublicKey
    key = Ed25519PublicKey.from_public_bytes(bytes.fromhex(public_key_hex))
    for signed_key, payload in signed.items():
        found = [s for s in signatures if s["signed_key"] == signed_key]
        if not found:
            return f"{signed_key}: no signature received"
        try:
            key.verify(found[-1]["signature"], payload)
        except InvalidSignature:
            return f"{signed_key}: the signature does not verify over the bytes received"
    return None


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--connect", required=True)
    ap.add_argument("--namespace", default=None)
    ap.add_argument("--root", default="lunar")
    ap.add_argument("--request-id", default="py-0001")
    ap.add_argument("--vehicle", default="sc1")
    ap.add_argument("--timeout-s", type=float, default=120.0)
    ap.add_argument("--kind", choices=["tli", "free-return", "loi-crtbp", "loi-de421", "loi-steered", "scan", "scan-de421", "map"],
                    default="tli")
    ap.add_argument("--cancel-after-cells", type=int, default=None,
                    help="scan: publish a cancel once this many progress messages have arrived")
    ap.add_argument("--verify-key", default=None,
                    help="the daemon's Ed25519 public key (hex): wait for the burns' signatures and verify them")
    ap.add_argument("--owner", default=None,
                    help="send as this owner: targeting/request/<owner>, answers under …/<owner>/<id> (proto/README.md, Owners)")
    ap.add_argument("--user", default=None, help="Zenoh user/password authentication: the user")
    ap.add_argument("--password-file", default=None, help="…and a file holding its password (one line)")
    ap.add_argument("--mode", default="peer", choices=["peer", "client"])
    ap.add_argument("--alter-burn-byte", type=int, default=None,
                    help="flip this byte of the received burn command before verifying (tests the verify step)")
    a = ap.parse_args()
    prefix = (a.namespace + "/" if a.namespace else "") + a.root + "/v1"

    conf = zenoh.Config()
    conf.insert_json5("mode", json.dumps(a.mode))
    conf.insert_json5("listen/endpoints", "[]")
    conf.insert_json5("connect/endpoints", json.dumps([a.connect]))
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("scouting/gossip/enabled", "false")
    if a.user is not None:
        with open(a.password_file, encoding="utf-8") as f:
            password = f.readline().rstrip("\n")
        conf.insert_json5("transport/auth/usrpwd/user", json.dumps(a.user))
        conf.insert_json5("transport/auth/usrpwd/password", json.dumps(password))
    session = zenoh.open(conf)

    inbox: "queue.Queue[tuple[str, bytes]]" = queue.Queue()

    def on(kind):
        return lambda sample: inbox.put((kind, bytes(sample.payload.to_bytes())))

    def on_reply(kind):
        def handle(reply):
            if reply.ok is not None:
                inbox.put((kind, bytes(reply.ok.payload.to_bytes())))
        return handle

    alive = threading.Event()

    def on_alive(sample):
        if sample.kind == zenoh.SampleKind.PUT:
            alive.set()

    rid = a.request_id
    # An owned exchange's keys carry the owner as one more chunk (proto/README.md, "Owners").
    x = f"{a.owner}/{rid}" if a.owner else rid
    subs = [
        session.liveliness().declare_subscriber(f"{prefix}/targeting/*/alive", on_alive, history=True),
        session.declare_subscriber(f"{prefix}/targeting/ack/{x}", on("ack")),
        session.declare_subscriber(f"{prefix}/targeting/feedback/{x}", on("telemetry")),
        session.declare_subscriber(f"{prefix}/targeting/result/{x}", on("result")),
        session.declare_subscriber(f"{prefix}/guidance/burn/{a.vehicle}", on("burn")),
        session.declare_subscriber(f"{prefix}/guidance/plan/{a.vehicle}", on("plan")),
        session.declare_subscriber(f"{prefix}/guidance/signature/{a.vehicle}", on("signature")),
        session.declare_subscriber(f"{prefix}/targeting/progress/{x}", on("progress")),
        session.declare_subscriber(f"{prefix}/targeting/grid/{x}", on("grid")),
        session.declare_subscriber(f"{prefix}/targeting/map_progress/{x}", on("map_progress")),
        session.declare_subscriber(f"{prefix}/targeting/map/{x}", on("map")),
        session.declare_subscriber(f"{prefix}/targeting/*/event", on("event")),
    ]
    if not alive.wait(a.timeout_s):
        print("no daemon liveliness token", file=sys.stderr)
        return 1

    owned = f"/{a.owner}" if a.owner else ""
    publisher = session.declare_publisher(f"{prefix}/targeting/request{owned}")
    matched = threading.Event()
    listener = publisher.declare_matching_listener(lambda status: matched.set() if status.matching else None)
    if publisher.matching_status.matching:
        matched.set()
    if not matched.wait(a.timeout_s):
        print("no subscriber on the request key", file=sys.stderr)
        return 1
    if a.kind == "free-return":
        payload = free_return_request(rid, a.vehicle)
    elif a.kind == "scan":
        payload = scan_request(rid, a.vehicle)
    elif a.kind == "scan-de421":
        payload = de421_scan_request(rid, a.vehicle)
    elif a.kind == "map":
        payload = map_request(rid, a.vehicle)
    elif a.kind == "loi-steered":
        payload = steered_loi_request(rid, a.vehicle)
    elif a.kind.startswith("loi-"):
        payload = loi_request(rid, a.vehicle, de421=a.kind == "loi-de421")
    else:
        payload = tli_request(rid, a.vehicle)
    # proto/README.md: an LOI's burns go out as the plan only, every other kind also as a BurnCommand.
    expects_burn_command = not (a.kind.startswith("loi-") or a.kind.startswith("scan") or a.kind == "map")
    # A scan's grid (a map's cells) follows its result when that is Succeeded or Canceled.
    expects_grid = a.kind.startswith("scan")
    expects_map = a.kind == "map"
    canceler = session.declare_publisher(f"{prefix}/targeting/cancel{owned}") if a.cancel_after_cells else None
    digest = f"fnv1a64 {fnv1a64(payload):016x}"
    # Held by the daemon for the next ack on this id: sent before the request.
    session.get(f"{prefix}/targeting/ack/{x}", on_reply("ack"), timeout=a.timeout_s)
    publisher.put(payload)
    # Replied with the result as soon as it is published (or at once if it already is).
    session.get(f"{prefix}/targeting/result/{x}", on_reply("result"), timeout=a.timeout_s)

    out = {"ack": None, "telemetry": [], "result": None, "burn": None, "plan": None, "progress": [], "grid": None,
           "map_progress": [], "map": None, "rejected_unread": None}
    signed: dict = {}       # key -> the exact bytes received, for --verify-key
    signatures: list = []

    def complete() -> bool:
        # Callbacks of different subscribers may run on different threads: the burn can be
        # queued before the result it follows on the wire, so wait for both, in any order.
        ack, result = out["ack"], out["result"]
        if out["rejected_unread"] is not None:
            return True
        if ack is not None and ack["status"] != "Accepted":
            return True
        if result is None:
            return False
        if expects_grid:
            return out["grid"] is not None or result["state"] == "Aborted"
        if expects_map:
            return out["map"] is not None or result["state"] == "Aborted"
        answered = out["plan"] is not None and (out["burn"] is not None or not expects_burn_command)
        if a.verify_key is not None:
            answered = answered and len(signatures) >= len(signed)
        return result["state"] != "Succeeded" or answered

    try:
        while not complete():
            kind, payload = inbox.get(timeout=a.timeout_s)
            if kind == "ack":
                if out["ack"] is None:
                    out["ack"] = decode_ack(payload)
            elif kind == "event":
                event = decode_event(payload)
                if digest in event["message"]:
                    out["rejected_unread"] = event
            elif kind == "telemetry":
                out["telemetry"].append(decode_telemetry(payload))
            elif kind == "result":
                out["result"] = decode_result(payload)
            elif kind == "burn":
                burn = decode_burn(payload)
                if burn["request_id"] == rid:
                    out["burn"] = burn
                    signed[f"{prefix}/guidance/burn/{a.vehicle}"] = payload
            elif kind == "progress":
                out["progress"].append(decode_progress(payload))
                if canceler is not None and len(out["progress"]) == a.cancel_after_cells:
                    canceler.put(cancel_request(rid))
            elif kind == "grid":
                out["grid"] = decode_grid(payload)
            elif kind == "map_progress":
                out["map_progress"].append(decode_map_progress(payload))
            elif kind == "map":
                out["map"] = decode_map(payload)
            elif kind == "plan":
                plan = decode_plan(payload)
                if plan["request_id"] == rid:
                    out["plan"] = plan
                    signed[f"{prefix}/guidance/plan/{a.vehicle}"] = payload
            elif kind == "signature":
                s = decode_signature(payload)
                if s["request_id"] == rid:
                    signatures.append(s)
    except queue.Empty:
        print("timed out waiting for the exchange", file=sys.stderr)
    # Telemetry sent before the result may still be queued.
    while not inbox.empty():
        kind, payload = inbox.get_nowait()
        if kind == "telemetry":
            out["telemetry"].append(decode_telemetry(payload))
        elif kind == "map_progress":
            out["map_progress"].append(decode_map_progress(payload))
    out["telemetry"].sort(key=lambda t: t["header"]["sequence"])
    out["map_progress"].sort(key=lambda t: t["header"]["sequence"])

    listener.undeclare()
    for s in subs:
        s.undeclare()
    session.close()
    burn = out["burn"]
    if burn is not None:
        out["dv_km_s"] = math.sqrt(sum(x * x for x in burn["dv_icrf_km_s"]))
    plan = out["plan"]
    if plan is not None:
        out["plan_total_dv_km_s"] = sum(math.sqrt(sum(x * x for x in b["dv_km_s"])) for b in plan["burns"])
    failed_verification = None
    if a.verify_key is not None and signed:
        burn_key = f"{prefix}/guidance/burn/{a.vehicle}"
        if a.alter_burn_byte is not None and burn_key in signed:
            altered = bytearray(signed[burn_key])
            altered[a.alter_burn_byte] ^= 0x01
            signed[burn_key] = bytes(altered)
        failed_verification = verify_signatures(a.verify_key, signed, signatures)
        out["verified"] = failed_verification or f"{len(signed)} messages"
    print(json.dumps(out))
    if failed_verification is not None:
        return 3
    if out["rejected_unread"] is not None:
        return 2
    if expects_map:
        ok = out["result"] is not None and out["result"]["state"] == "Succeeded" and out["map"] is not None
    elif expects_grid:
        # A canceled scan that delivered its grid did what was asked of it.
        wanted = "Canceled" if a.cancel_after_cells else "Succeeded"
        ok = out["result"] is not None and out["result"]["state"] == wanted and out["grid"] is not None
    else:
        ok = (out["result"] is not None and out["result"]["state"] == "Succeeded" and plan is not None
              and (burn is not None or not expects_burn_command))
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
