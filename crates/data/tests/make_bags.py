#!/usr/bin/env python3
"""Writes ROS 2 MCAP bags with rosbags (independent of proprio's reader), for tests/rosbag.rs.

Usage: make_bags.py OUT_DIR

Writes, under OUT_DIR:
  joints/   a rosbag2 directory (MCAP, uncompressed): sensor_msgs/msg/JointState on
            /joint_states, joints finger_1, finger_2, wrist (the order changes in every third
            message), 30 messages at 10 Hz with a 5 s pause after the 20th;
  gripper/  a rosbag2 directory (MCAP, zstd chunks): std_msgs/msg/Float32MultiArray on
            /gripper/pos and /gripper/load as the OpenHand node publishes them;
  expected.json  what was written: timestamps (ns) and values, per bag.
Exits with status 3 if rosbags is not installed.
"""
import json
import sys
from pathlib import Path

try:
    import numpy as np
    from rosbags.rosbag2 import CompressionFormat, CompressionMode, StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore
except ImportError as e:  # pragma: no cover
    print(f"rosbags is not importable: {e}", file=sys.stderr)
    sys.exit(3)

T0 = 1_700_000_000 * 10**9
JOINTS = ["finger_1", "finger_2", "wrist"]


def main(out: Path) -> None:
    ts = get_typestore(Stores.ROS2_HUMBLE)
    JointState = ts.types["sensor_msgs/msg/JointState"]
    Header = ts.types["std_msgs/msg/Header"]
    Time = ts.types["builtin_interfaces/msg/Time"]
    F32 = ts.types["std_msgs/msg/Float32MultiArray"]
    Layout = ts.types["std_msgs/msg/MultiArrayLayout"]
    Dim = ts.types["std_msgs/msg/MultiArrayDimension"]
    expected = {}

    # JointState bag.
    rows = []
    with Writer(out / "joints", version=9, storage_plugin=StoragePlugin.MCAP) as w:
        conn = w.add_connection("/joint_states", JointState.__msgtype__, typestore=ts)
        decoy = w.add_connection("/tf_static_counter", F32.__msgtype__, typestore=ts)
        for k in range(30):
            t = T0 + k * 100_000_000 + (5 * 10**9 if k >= 20 else 0)
            pos = {j: 0.01 * k + 0.1 * i for i, j in enumerate(JOINTS)}
            eff = {j: 0.5 + 0.02 * k - 0.1 * i for i, j in enumerate(JOINTS)}
            names = JOINTS if k % 3 else list(reversed(JOINTS))
            msg = JointState(
                header=Header(stamp=Time(sec=t // 10**9, nanosec=t % 10**9), frame_id="hand"),
                name=names,
                position=np.array([pos[n] for n in names], dtype=np.float64),
                velocity=np.array([], dtype=np.float64),
                effort=np.array([eff[n] for n in names], dtype=np.float64),
            )
            w.write(conn, t, ts.serialize_cdr(msg, JointState.__msgtype__))
            if k == 3:
                d = F32(layout=Layout(dim=[], data_offset=0), data=np.array([1.0], dtype=np.float32))
                w.write(decoy, t, ts.serialize_cdr(d, F32.__msgtype__))
            rows.append({"t": t, "position": pos, "effort": eff})
    expected["joints"] = rows

    # OpenHand gripper bag, zstd-compressed chunks.
    w = Writer(out / "gripper", version=9, storage_plugin=StoragePlugin.MCAP)
    w.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
    pos_rows, load_rows = [], []
    with w:
        cpos = w.add_connection("/gripper/pos", F32.__msgtype__, typestore=ts)
        cload = w.add_connection("/gripper/load", F32.__msgtype__, typestore=ts)

        def arr(values):
            a = np.array(values, dtype=np.float32)
            layout = Layout(dim=[Dim(label="motor", size=len(a), stride=len(a))], data_offset=0)
            return F32(layout=layout, data=a), [float(x) for x in a]

        for k in range(12):
            t = T0 + k * 50_000_000
            if k % 2 == 0:  # load first, at 10 Hz
                m, vals = arr([0.05 * k, -0.03 * k])
                w.write(cload, t, ts.serialize_cdr(m, F32.__msgtype__))
                load_rows.append({"t": t, "data": vals})
            else:  # position between loads
                m, vals = arr([0.1 + 0.01 * k, 0.2 + 0.02 * k])
                w.write(cpos, t, ts.serialize_cdr(m, F32.__msgtype__))
                pos_rows.append({"t": t, "data": vals})
    expected["gripper"] = {"pos": pos_rows, "load": load_rows}

    (out / "expected.json").write_text(json.dumps(expected))


if __name__ == "__main__":
    if len(sys.argv) != 2:
        sys.exit(__doc__)
    main(Path(sys.argv[1]))
