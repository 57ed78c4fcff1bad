"""Decode every message of a slipwatch `run --log ros2` log with the reference ROS 2 CDR
decoder (`mcap-ros2-support`, not the Rust code that wrote it) and hold it against the run's
trace.csv: the profile and encodings, each channel's type, the true and estimated poses
(yaw from the quaternions) and the detector's score at every step.
Usage: python3 ros2_check.py run.mcap trace.csv"""

import csv
import math
import sys

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

EXPECTED = {
    "/camera/image/compressed": "sensor_msgs/msg/CompressedImage",
    "/robot/true_pose": "geometry_msgs/msg/PoseStamped",
    "/robot/estimate": "geometry_msgs/msg/PoseStamped",
    "/robot/measured": "geometry_msgs/msg/PoseStamped",
    "/tf": "tf2_msgs/msg/TFMessage",
    "/filter/particles": "visualization_msgs/msg/MarkerArray",
    "/map": "nav_msgs/msg/OccupancyGrid",
    "/slip_map": "nav_msgs/msg/OccupancyGrid",
    "/plan/path": "nav_msgs/msg/Path",
    "/floor/zones": "visualization_msgs/msg/MarkerArray",
    "/detector": "slipwatch_msgs/msg/Detector",
    "/events": "rcl_interfaces/msg/Log",
}
IMAGE_MAGIC = {"jpeg": b"\xff\xd8\xff", "png": b"\x89PNG"}


def yaw(q):
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


def angle_diff(a, b):
    return abs(math.atan2(math.sin(a - b), math.cos(a - b)))


def main(log_path, trace_path):
    problems = []
    with open(trace_path, newline="") as f:
        rows = {int(r["step"]): r for r in csv.DictReader(f)}
    counts = {}
    poses = {"/robot/true_pose": {}, "/robot/estimate": {}}
    scores = {}
    with open(log_path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        header = reader.get_header()
        if header.profile != "ros2":
            problems.append(f"profile {header.profile!r}, not 'ros2'")
        for schema, channel, message, decoded in reader.iter_decoded_messages():
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
            if channel.message_encoding != "cdr" or schema.encoding != "ros2msg":
                problems.append(f"{channel.topic}: encodings {channel.message_encoding}/{schema.encoding}")
            want = EXPECTED.get(channel.topic)
            if want != schema.name:
                problems.append(f"{channel.topic}: type {schema.name}, expected {want}")
            t = decoded.header.stamp if hasattr(decoded, "header") else None
            if t is not None and t.sec * 10**9 + t.nanosec != message.log_time:
                problems.append(f"{channel.topic}: stamp {t} differs from the log time")
            if channel.topic in poses:
                p = decoded.pose
                poses[channel.topic][message.log_time] = (p.position.x, p.position.y, yaw(p.orientation))
            elif channel.topic == "/detector":
                scores[decoded.step] = decoded.score
            elif channel.topic == "/camera/image/compressed":
                magic = IMAGE_MAGIC.get(decoded.format)
                if magic is None or not bytes(decoded.data).startswith(magic):
                    problems.append(f"frame at {message.log_time}: not a {decoded.format} image")
    for topic in EXPECTED:
        if topic not in counts and topic not in ("/robot/measured", "/filter/particles", "/slip_map"):
            problems.append(f"{topic}: no messages")
    if len(scores) != len(rows):
        problems.append(f"{len(scores)} detector messages for {len(rows)} trace rows")
    for step, r in rows.items():
        if step not in scores or abs(scores[step] - float(r["score"])) > 1e-9 * max(1.0, abs(float(r["score"]))):
            problems.append(f"step {step}: score {scores.get(step)} vs trace {r['score']}")
            break
        ns = round(float(r["t"]) * 1e9)
        for topic, cols in (("/robot/true_pose", ("true_x", "true_y", "true_theta")),
                            ("/robot/estimate", ("est_x", "est_y", "est_theta"))):
            got = poses[topic].get(ns)
            if got is None:
                problems.append(f"step {step}: no {topic}")
                break
            x, y, th = (float(r[c]) for c in cols)
            if abs(got[0] - x) > 1e-9 or abs(got[1] - y) > 1e-9 or angle_diff(got[2], th) > 1e-9:
                problems.append(f"step {step}: {topic} {got} vs trace {(x, y, th)}")
                break
    total = sum(counts.values())
    if problems:
        for p in problems[:20]:
            print("ros2_check:", p, file=sys.stderr)
        sys.exit(1)
    print(f"ros2_check: {total} messages on {len(counts)} channels decoded; poses and scores match {len(rows)} trace rows")


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
