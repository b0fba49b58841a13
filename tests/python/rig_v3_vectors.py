#!/usr/bin/env python3
"""Protocol version 3 of docs/rig-protocol.md from the document alone, with
Python's standard library (hmac, hashlib, os, socket, struct, time, zlib).

  rig_v3_vectors.py [hello|answer|command]
      prints the worked example's datagrams as the document writes them
      (tests/it/rig.rs checks them against the document and the encoder);
  rig_v3_vectors.py rig KEYFILE
      a minimal rig on 127.0.0.1 (its port on the first line): answers a
      hello, then every poll at rest [0, 0] with its drives as commanded;
      after 100 polls it reports its e-stop pressed; it ends 0.3 s after the
      host falls silent (at most 20 s) and prints what it verified;
  rig_v3_vectors.py host HOST:PORT KEYFILE
      a minimal host: a hello, then 5 polls with the drives off, every
      answer's tag checked; prints what it verified.
tests/rig_loopback/ runs the rig against `testbed deploy` and the host
against `testbed rig-emulator`."""
import hashlib
import hmac
import os
import socket
import struct
import sys
import time
import zlib

KEY = bytes(range(32))
HOST_NONCE = bytes(range(0xA0, 0xB0))
RIG_NONCE = bytes(range(0xB0, 0xC0))


def tag_of(key, host_nonce, rig_nonce, body):
    return hmac.new(key, host_nonce + rig_nonce + body, hashlib.sha256).digest()[:16]


def datagram(kind, seq, ts, payload, host_nonce, rig_nonce, key=KEY):
    length = 20 + len(payload) + 16 + 4
    body = b"EXOT" + struct.pack("<BBHIQ", 3, kind, length, seq, ts) + payload
    body += tag_of(key, host_nonce, rig_nonce, body)
    return body + struct.pack("<I", zlib.crc32(body) & 0xFFFFFFFF)


def verified(d, key, host_nonce, rig_nonce):
    """The datagram's kind and bytes if its CRC and tag are good, else None."""
    if len(d) < 40 or d[:4] != b"EXOT" or d[4] != 3:
        return None
    if struct.unpack_from("<I", d, len(d) - 4)[0] != zlib.crc32(d[:-4]) & 0xFFFFFFFF:
        return None
    good = tag_of(key, host_nonce, rig_nonce, d[:-20])
    return d[5] if hmac.compare_digest(good, d[-20:-4]) else None


def read_key(path):
    text = open(path, "rb").read()
    return text if len(text) == 32 else bytes.fromhex(text.decode().strip())


def rig(key):
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    sock.settimeout(0.05)
    print(f"listening udp://127.0.0.1:{sock.getsockname()[1]}", flush=True)
    t0 = time.monotonic()
    last, session, seq, polls, good, bad, enabled = t0, None, 0, 0, 0, 0, False
    while time.monotonic() - t0 < 20 and (session is None or time.monotonic() - last < 0.3):
        try:
            d, host = sock.recvfrom(256)
        except socket.timeout:
            continue
        if session is None and len(d) == 56 and d[5] == 3:
            hn = d[20:36]
            if verified(d, key, hn, bytes(16)) != 3:
                bad += 1
                continue
            session = (host, hn, os.urandom(16))
            seq = 1
            ack = struct.pack("<I", struct.unpack_from("<I", d, 8)[0])
            sock.sendto(datagram(4, seq, 0, ack + hn + session[2], hn, session[2], key), host)
            last = time.monotonic()
            continue
        if session is None or host != session[0] or verified(d, key, session[1], session[2]) != 2:
            bad += 1
            continue
        good += 1
        last = time.monotonic()
        hseq, = struct.unpack_from("<I", d, 8)
        tick, flags = struct.unpack_from("<IB", d, 20)
        estop = polls >= 100
        enabled = bool(flags & 1) and not estop
        if flags & 2:
            polls += 1
            # encoders valid, velocity valid, no strap and no foot sensors
            status = (1 << 3) | (1 << 5) | (1 << 7) | (1 << 8)
            status |= (1 << 2) if enabled else 0
            status |= 1 if estop else 0
            seq += 1
            ts = int((time.monotonic() - t0) * 1e6)
            payload = struct.pack("<IIH2x7f", hseq, tick, status, 0, 0, 0, 0, 0, 0, 0)
            sock.sendto(datagram(1, seq, ts, payload, session[1], session[2], key), host)
    print(f"rig: {good} commands verified, {bad} refused, {polls} polls answered")


def host(addr, key):
    ip, port = addr.rsplit(":", 1)
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.connect((ip, int(port)))
    sock.settimeout(0.2)
    hn = os.urandom(16)
    sock.send(datagram(3, 1, 0, hn, hn, bytes(16), key))
    d = sock.recv(256)
    if d[5] != 4 or d[24:40] != hn:
        sys.exit("host: no answer to the hello")
    rn = d[40:56]
    if verified(d, key, hn, rn) != 4:
        sys.exit("host: the answer's tag is bad")
    ok = 0
    for k in range(5):
        # a poll with the drives off: REQUEST only, zero torque, no damping
        payload = struct.pack("<IB3xffIff", k, 0x02, 0.0, 0.0, 50_000, 0.0, 0.0)
        sock.send(datagram(2, 2 + k, 1000 * (k + 1), payload, hn, rn, key))
        d = sock.recv(256)
        if verified(d, key, hn, rn) == 1 and struct.unpack_from("<I", d, 20)[0] == 2 + k:
            ok += 1
        time.sleep(0.01)
    print(f"host: {ok} of 5 measurements verified")
    sys.exit(0 if ok == 5 else 1)


def lines(b):
    return "\n".join(" ".join(f"{x:02x}" for x in b[i:i + 16]) for i in range(0, len(b), 16))


if len(sys.argv) > 2 and sys.argv[1] == "rig":
    rig(read_key(sys.argv[2]))
    sys.exit(0)
if len(sys.argv) > 3 and sys.argv[1] == "host":
    host(sys.argv[2], read_key(sys.argv[3]))

hello = datagram(3, 11, 999_000, HOST_NONCE, HOST_NONCE, bytes(16))
answer = datagram(4, 1, 0, struct.pack("<I", 11) + HOST_NONCE + RIG_NONCE, HOST_NONCE, RIG_NONCE)
command = datagram(
    2, 12, 1_000_000,
    struct.pack("<IB3xffIff", 7, 0x03, 1.5, -0.25, 50_000, 40.0, 0.5),
    HOST_NONCE, RIG_NONCE,
)
which = sys.argv[1] if len(sys.argv) > 1 else "all"
for name, d in [("hello", hello), ("answer", answer), ("command", command)]:
    if which in ("all", name):
        if which == "all":
            print(f"{name}:")
        print(lines(d))
