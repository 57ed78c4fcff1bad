"""The slipwatch external-detector protocol (version 1), served over stdin/stdout.

A detector is an object with ``hello(msg)``, ``step(msg) -> dict``, ``rearm(msg)`` and
optionally ``bye(msg)``; ``serve(detector)`` reads one JSON object a line from stdin,
calls the method its ``"type"`` names and writes the replies (``ready`` to ``hello``,
``result`` to each ``step``) to stdout. Log to stderr: stdout carries the protocol only.
Standard library only.
"""

import json
import sys

PROTOCOL = 1


def serve(detector, name=None):
    out = sys.stdout
    for line in sys.stdin:
        if not line.strip():
            continue
        msg = json.loads(line)
        kind = msg.get("type")
        if kind == "hello":
            if msg.get("protocol") != PROTOCOL:
                reply = {"type": "error",
                         "message": f"speaks protocol {PROTOCOL}, got {msg.get('protocol')}"}
            else:
                detector.hello(msg)
                reply = {"type": "ready", "protocol": PROTOCOL, "name": name}
        elif kind == "step":
            reply = dict(detector.step(msg))
            reply["type"] = "result"
        elif kind == "rearm":
            detector.rearm(msg)
            continue
        elif kind == "bye":
            if hasattr(detector, "bye"):
                detector.bye(msg)
            return
        else:
            reply = {"type": "error", "message": f"unknown message type {kind!r}"}
        out.write(json.dumps(reply) + "\n")
        out.flush()


def arg(name, default, cast=float):
    """``--name VALUE`` from the command line, else ``default``."""
    argv = sys.argv[1:]
    if f"--{name}" in argv:
        i = argv.index(f"--{name}")
        if i + 1 >= len(argv):
            sys.exit(f"--{name} needs a value")
        return cast(argv[i + 1])
    return default
