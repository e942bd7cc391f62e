"""Writes rosbag2 directories with the independent `rosbags` writer (metadata version 9,
mcap storage) from the messages of an MCAP bag: one directory with one file and one split
into two files (two rosbags bags, their files listed in order in one metadata.yaml, as
`ros2 bag record --max-bag-size` lists its splits).

usage: rosbags_dirs.py IN.mcap OUT_DIR   (writes OUT_DIR/one and OUT_DIR/split)
"""

import sys
from pathlib import Path

from mcap.reader import make_reader
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore
from ruamel.yaml import YAML


def read(path):
    with open(path, "rb") as f:
        r = make_reader(f)
        return [(c.topic, s.name, m.log_time, m.data) for s, c, m in r.iter_messages(log_time_order=False)]


def write(dst, msgs):
    store = get_typestore(Stores.ROS2_JAZZY)
    with Writer(dst, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        conns = {}
        for topic, typ, t, data in msgs:
            if topic not in conns:
                conns[topic] = w.add_connection(topic, typ, typestore=store)
            w.write(conns[topic], t, data)


def main():
    src, out = sys.argv[1], Path(sys.argv[2])
    msgs = read(src)
    write(out / "one", msgs)
    half = len(msgs) // 2
    parts = []
    for k, part in enumerate([msgs[:half], msgs[half:]]):
        write(out / f"part{k}", part)
        parts.append(out / f"part{k}")
    split = out / "split"
    split.mkdir()
    yaml = YAML(typ="safe")
    metas = [yaml.load((p / "metadata.yaml").read_text())["rosbag2_bagfile_information"] for p in parts]
    files = []
    for k, (p, m) in enumerate(zip(parts, metas)):
        (mcap_file,) = m["relative_file_paths"]
        name = f"split_{k}.mcap"
        (p / mcap_file).rename(split / name)
        f = dict(m["files"][0])
        f["path"] = name
        files.append(f)
    meta = metas[0]
    meta["relative_file_paths"] = [f["path"] for f in files]
    meta["files"] = files
    meta["message_count"] = sum(f["message_count"] for f in files)
    counts = {}
    for m in metas:
        for t in m["topics_with_message_count"]:
            counts[t["topic_metadata"]["name"]] = counts.get(t["topic_metadata"]["name"], 0) + t["message_count"]
    for t in meta["topics_with_message_count"]:
        t["message_count"] = counts[t["topic_metadata"]["name"]]
    with open(split / "metadata.yaml", "w") as f:
        yaml.dump({"rosbag2_bagfile_information": meta}, f)
    print(f"{len(msgs)} messages")


if __name__ == "__main__":
    main()
