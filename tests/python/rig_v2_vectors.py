#!/usr/bin/env python3
"""Protocol version 2 of docs/rig-protocol.md from the document alone, with
Python's standard library (hmac, hashlib, struct, zlib): prints the worked
example's three datagrams (hello, answer, command) as the document writes
them, so that a rig implementer can check their own encoder, and
tests/it/rig.rs can check that this independent implementation and the
Rust encoder agree byte for byte."""
import hashlib
import hmac
import struct
import sys
import zlib

KEY = bytes(range(32))
HOST_NONCE = bytes(range(0xA0, 0xB0))
RIG_NONCE = bytes(range(0xB0, 0xC0))


def datagram(kind, seq, ts, payload, host_nonce, rig_nonce):
    length = 20 + len(payload) + 16 + 4
    body = b"EXOT" + struct.pack("<BBHIQ", 2, kind, length, seq, ts) + payload
    tag = hmac.new(KEY, host_nonce + rig_nonce + body, hashlib.sha256).digest()[:16]
    body += tag
    return body + struct.pack("<I", zlib.crc32(body) & 0xFFFFFFFF)


def lines(b):
    return "\n".join(" ".join(f"{x:02x}" for x in b[i:i + 16]) for i in range(0, len(b), 16))


hello = datagram(3, 11, 999_000, HOST_NONCE, HOST_NONCE, bytes(16))
answer = datagram(4, 1, 0, struct.pack("<I", 11) + HOST_NONCE + RIG_NONCE, HOST_NONCE, RIG_NONCE)
command = datagram(
    2, 12, 1_000_000,
    struct.pack("<IB3xffI", 7, 0x03, 1.5, -0.25, 50_000),
    HOST_NONCE, RIG_NONCE,
)
which = sys.argv[1] if len(sys.argv) > 1 else "all"
for name, d in [("hello", hello), ("answer", answer), ("command", command)]:
    if which in ("all", name):
        if which == "all":
            print(f"{name}:")
        print(lines(d))
