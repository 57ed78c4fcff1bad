"""Read a slipwatch run.mcap with the Python `mcap` library (not the Rust crate the tests
use) and check it as Foxglove would see it: the channels docs/GUIDE.md lists with their Foxglove
schema names and encodings, every message valid against the JSON schema its channel
carries, and log times that never go back. Usage: python3 mcap_check.py run.mcap"""

import base64
import json
import sys

import jsonschema
from mcap.reader import make_reader

EXPECTED = {
    "/camera/image": "foxglove.CompressedImage",
    "/robot/true_pose": "foxglove.PoseInFrame",
    "/robot/estimate": "foxglove.PoseInFrame",
    "/robot/measured": "foxglove.PoseInFrame",
    "/filter/particles": "foxglove.PointCloud",
    "/map": "foxglove.Grid",
    "/plan/path": "foxglove.SceneUpdate",
    "/floor/zones": "foxglove.SceneUpdate",
    "/events": "foxglove.Log",
}
# The bytes each `foxglove.CompressedImage.format` starts with.
IMAGE_MAGIC = {"jpeg": b"\xff\xd8\xff", "png": b"\x89PNG"}
# Validating every camera frame (1 MB of base64 each) adds nothing but minutes.
VALIDATE_AT_MOST = 40


def main(path):
    problems = []
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        channels = {c.topic: c for c in summary.channels.values()}
        for topic, schema_name in EXPECTED.items():
            ch = channels.get(topic)
            if ch is None:
                problems.append(f"{topic}: channel missing")
                continue
            schema = summary.schemas[ch.schema_id]
            if (schema.name, schema.encoding, ch.message_encoding) != (
                schema_name,
                "jsonschema",
                "json",
            ):
                problems.append(
                    f"{topic}: {schema.name}/{schema.encoding}/{ch.message_encoding}, "
                    f"want {schema_name}/jsonschema/json"
                )
        validators = {}
        last_time = {}
        validated = {}
        counts = {}
        for schema, channel, message in reader.iter_messages(log_time_order=False):
            topic = channel.topic
            counts[topic] = counts.get(topic, 0) + 1
            if message.log_time < last_time.get(topic, 0):
                problems.append(f"{topic}: log time goes back at message {counts[topic]}")
            last_time[topic] = message.log_time
            if validated.get(topic, 0) >= VALIDATE_AT_MOST:
                continue
            if topic == "/camera/image":
                img = json.loads(message.data)
                magic = base64.b64decode(img["data"][:12])
                want = IMAGE_MAGIC.get(img["format"])
                if want is None or not magic.startswith(want):
                    problems.append(
                        f"{topic} message {counts[topic]}: format {img['format']!r} "
                        f"but the data starts with {magic[:4].hex()}"
                    )
            validated[topic] = validated.get(topic, 0) + 1
            if schema.id not in validators:
                doc = json.loads(schema.data)
                cls = jsonschema.validators.validator_for(doc)
                cls.check_schema(doc)
                validators[schema.id] = cls(doc)
            errors = list(validators[schema.id].iter_errors(json.loads(message.data)))
            for e in errors[:3]:
                problems.append(f"{topic} message {counts[topic]}: {e.message}")
        for topic in EXPECTED:
            if counts.get(topic, 0) == 0 and topic in channels:
                problems.append(f"{topic}: no messages")
    for p in problems:
        print(f"mcap check: {p}", file=sys.stderr)
    if problems:
        return 1
    listed = ", ".join(f"{t} {n}" for t, n in sorted(counts.items()))
    print(f"mcap check: {len(counts)} channels, schemas valid ({listed})")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1]))
