#!/usr/bin/env python3
"""An independent ROS 2 peer on Cyclone DDS (Python `cyclonedds`), speaking ROS 2 topic and
type names the way rmw_cyclonedds does (XCDR1, `rt/`, `rq/`/`rr/` + 16-byte request header).

Usage: ros_peer.py SCENARIO.json RESULT.json

The scenario is {"domain": D, "ns": "/", "node": "armcmm", "steps": [...]}; steps run in
order:
  {"op": "wait_node", "timeout": 20}                  wait for the node on ros_discovery_info
  {"op": "call", "service": "clear_points", "type": "trigger"}
  {"op": "call", "service": "calibrate", "type": "calibrate", "method": "default",
   "apply": true, "timeout": 120}
  {"op": "call", "service": "get_parameters", "type": "get_parameters", "names": [..]}
  {"op": "call", "service": "set_parameters", "type": "set_parameters",
   "values": {name: bool|int|float|str}}
  {"op": "stream", "file": "msgs.jsonl", "rate": 2000, "expect": N, "timeout": 30}
      publish every line ({"t": "js", "sec", "nanosec", "name", "position", ...} or
      {"t": "ref", "sec", "nanosec", "frame", "x", "y", "z"}) at `rate` Hz, then wait until
      `expect` probe positions came back
  {"op": "sleep", "s": 1.0}
  {"op": "diagnostics", "timeout": 5}                 the next /diagnostics message
  {"op": "garbage", "topic": "joint_states", "type": "sensor_msgs::msg::dds_::JointState_",
   "count": 5}                                        samples of that type name whose bytes
      are not that type (one uint8), from a second participant
The result JSON holds "positions" (every probe/position, in arrival order, floats as
repr strings so no bit is lost), "tf", "nodes" (from ros_discovery_info), "calls" and
"diagnostics".
"""

import json
import sys
import threading
import time
from dataclasses import dataclass

from cyclonedds.core import Policy, Qos
from cyclonedds.domain import DomainParticipant
from cyclonedds.idl import IdlStruct
from cyclonedds.idl.types import array, float64, int32, int64, sequence, uint8, uint32, uint64
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.util import duration


@dataclass
class Time(IdlStruct, typename="builtin_interfaces::msg::dds_::Time_"):
    sec: int32
    nanosec: uint32


@dataclass
class Header(IdlStruct, typename="std_msgs::msg::dds_::Header_"):
    stamp: Time
    frame_id: str


@dataclass
class JointState(IdlStruct, typename="sensor_msgs::msg::dds_::JointState_"):
    header: Header
    name: sequence[str]
    position: sequence[float64]
    velocity: sequence[float64]
    effort: sequence[float64]


@dataclass
class Point(IdlStruct, typename="geometry_msgs::msg::dds_::Point_"):
    x: float64
    y: float64
    z: float64


@dataclass
class PointStamped(IdlStruct, typename="geometry_msgs::msg::dds_::PointStamped_"):
    header: Header
    point: Point


@dataclass
class Vector3(IdlStruct, typename="geometry_msgs::msg::dds_::Vector3_"):
    x: float64
    y: float64
    z: float64


@dataclass
class Quaternion(IdlStruct, typename="geometry_msgs::msg::dds_::Quaternion_"):
    x: float64
    y: float64
    z: float64
    w: float64


@dataclass
class Transform(IdlStruct, typename="geometry_msgs::msg::dds_::Transform_"):
    translation: Vector3
    rotation: Quaternion


@dataclass
class TransformStamped(IdlStruct, typename="geometry_msgs::msg::dds_::TransformStamped_"):
    header: Header
    child_frame_id: str
    transform: Transform


@dataclass
class TFMessage(IdlStruct, typename="tf2_msgs::msg::dds_::TFMessage_"):
    transforms: sequence[TransformStamped]


@dataclass
class KeyValue(IdlStruct, typename="diagnostic_msgs::msg::dds_::KeyValue_"):
    key: str
    value: str


@dataclass
class DiagnosticStatus(IdlStruct, typename="diagnostic_msgs::msg::dds_::DiagnosticStatus_"):
    level: uint8
    name: str
    message: str
    hardware_id: str
    values: sequence[KeyValue]


@dataclass
class DiagnosticArray(IdlStruct, typename="diagnostic_msgs::msg::dds_::DiagnosticArray_"):
    header: Header
    status: sequence[DiagnosticStatus]


@dataclass
class Gid(IdlStruct, typename="rmw_dds_common::msg::dds_::Gid_"):
    data: array[uint8, 16]


@dataclass
class NodeEntitiesInfo(IdlStruct, typename="rmw_dds_common::msg::dds_::NodeEntitiesInfo_"):
    node_namespace: str
    node_name: str
    reader_gid_seq: sequence[Gid]
    writer_gid_seq: sequence[Gid]


@dataclass
class ParticipantEntitiesInfo(
    IdlStruct, typename="rmw_dds_common::msg::dds_::ParticipantEntitiesInfo_"
):
    gid: Gid
    node_entities_info_seq: sequence[NodeEntitiesInfo]


# Services as rmw_cyclonedds puts them on the wire: the request header first.
@dataclass
class TriggerRequest(IdlStruct, typename="std_srvs::srv::dds_::Trigger_Request_"):
    client_guid: uint64
    seq: int64
    structure_needs_at_least_one_member: uint8


@dataclass
class TriggerResponse(IdlStruct, typename="std_srvs::srv::dds_::Trigger_Response_"):
    client_guid: uint64
    seq: int64
    success: bool
    message: str


@dataclass
class CalibrateRequest(IdlStruct, typename="armcmm_interfaces::srv::dds_::Calibrate_Request_"):
    client_guid: uint64
    seq: int64
    method: str
    apply: bool


@dataclass
class CalibrateResponse(
    IdlStruct, typename="armcmm_interfaces::srv::dds_::Calibrate_Response_"
):
    client_guid: uint64
    seq: int64
    success: bool
    message: str
    points_used: uint32
    rms_before: float64
    rms_after: float64
    rms_validation: float64
    unidentifiable: sequence[str]


@dataclass
class ParameterValue(IdlStruct, typename="rcl_interfaces::msg::dds_::ParameterValue_"):
    type: uint8
    bool_value: bool
    integer_value: int64
    double_value: float64
    string_value: str
    byte_array_value: sequence[uint8]
    bool_array_value: sequence[bool]
    integer_array_value: sequence[int64]
    double_array_value: sequence[float64]
    string_array_value: sequence[str]


@dataclass
class Parameter(IdlStruct, typename="rcl_interfaces::msg::dds_::Parameter_"):
    name: str
    value: ParameterValue


@dataclass
class SetParametersResult(IdlStruct, typename="rcl_interfaces::msg::dds_::SetParametersResult_"):
    successful: bool
    reason: str


@dataclass
class GetParametersRequest(IdlStruct, typename="rcl_interfaces::srv::dds_::GetParameters_Request_"):
    client_guid: uint64
    seq: int64
    names: sequence[str]


@dataclass
class GetParametersResponse(
    IdlStruct, typename="rcl_interfaces::srv::dds_::GetParameters_Response_"
):
    client_guid: uint64
    seq: int64
    values: sequence[ParameterValue]


@dataclass
class SetParametersRequest(IdlStruct, typename="rcl_interfaces::srv::dds_::SetParameters_Request_"):
    client_guid: uint64
    seq: int64
    parameters: sequence[Parameter]


@dataclass
class SetParametersResponse(
    IdlStruct, typename="rcl_interfaces::srv::dds_::SetParameters_Response_"
):
    client_guid: uint64
    seq: int64
    results: sequence[SetParametersResult]


def param_value(v):
    """A Python value as an rcl_interfaces ParameterValue (bool, int, float, str)."""
    pv = dict(type=0, bool_value=False, integer_value=0, double_value=0.0, string_value="",
              byte_array_value=[], bool_array_value=[], integer_array_value=[],
              double_array_value=[], string_array_value=[])
    if isinstance(v, bool):
        pv.update(type=1, bool_value=v)
    elif isinstance(v, int):
        pv.update(type=2, integer_value=v)
    elif isinstance(v, float):
        pv.update(type=3, double_value=v)
    else:
        pv.update(type=4, string_value=str(v))
    return ParameterValue(**pv)


def param_json(v):
    value = {1: v.bool_value, 2: v.integer_value, 3: repr(v.double_value), 4: v.string_value,
             9: list(v.string_array_value)}.get(v.type)
    return {"type": v.type, "value": value}


XCDR1 = Policy.DataRepresentation(use_cdrv0_representation=True)


def qos_reliable(depth=None):
    hist = Policy.History.KeepAll if depth is None else Policy.History.KeepLast(depth)
    return Qos(
        Policy.Reliability.Reliable(duration(seconds=1)),
        Policy.Durability.Volatile,
        hist,
        XCDR1,
    )


def join(ns, name):
    if name.startswith("/"):
        return name
    return (ns.rstrip("/") + "/" + name) if ns != "/" else "/" + name


class Peer:
    def __init__(self, sc):
        self.sc = sc
        self.ns = sc.get("ns", "/")
        self.node = sc.get("node", "armcmm")
        self.dp = DomainParticipant(sc["domain"])
        self.result = {"positions": [], "tf": 0, "nodes": [], "calls": [], "diagnostics": []}
        self.lock = threading.Lock()
        self.stop = False
        self.guid = 0x1234_5678_9ABC_DEF0
        self.seq = 0
        topics = sc.get("topics", {})
        rt = lambda n: "rt" + join(self.ns, topics.get(n, n))
        self.js_w = DataWriter(self.dp, Topic(self.dp, rt("joint_states"), JointState), qos_reliable())
        self.ref_w = DataWriter(
            self.dp, Topic(self.dp, rt("reference_point"), PointStamped), qos_reliable()
        )
        self.pos_r = DataReader(
            self.dp, Topic(self.dp, rt("probe/position"), PointStamped), qos=qos_reliable()
        )
        self.tf_r = DataReader(self.dp, Topic(self.dp, "rt/tf", TFMessage), qos=qos_reliable())
        self.diag_r = DataReader(
            self.dp, Topic(self.dp, "rt/diagnostics", DiagnosticArray), qos=qos_reliable(10)
        )
        disc_qos = Qos(
            Policy.Reliability.Reliable(duration(seconds=1)),
            Policy.Durability.TransientLocal,
            Policy.History.KeepLast(1),
            XCDR1,
        )
        self.disc_r = DataReader(
            self.dp, Topic(self.dp, "ros_discovery_info", ParticipantEntitiesInfo), qos=disc_qos
        )
        self.services = {}
        self.reader = threading.Thread(target=self.read_loop, daemon=True)
        self.reader.start()

    def read_loop(self):
        while not self.stop:
            got = False
            for s in self.pos_r.take(N=500):
                got = True
                with self.lock:
                    self.result["positions"].append(
                        [
                            s.header.stamp.sec,
                            s.header.stamp.nanosec,
                            s.header.frame_id,
                            repr(s.point.x),
                            repr(s.point.y),
                            repr(s.point.z),
                            time.time(),
                        ]
                    )
            for s in self.tf_r.take(N=500):
                got = True
                with self.lock:
                    self.result["tf"] += 1
                    if s.transforms:
                        t = s.transforms[0]
                        self.result["tf_last"] = [
                            t.header.frame_id,
                            t.child_frame_id,
                            repr(t.transform.translation.x),
                            repr(t.transform.rotation.w),
                        ]
            for s in self.disc_r.take(N=50):
                got = True
                with self.lock:
                    for n in s.node_entities_info_seq:
                        e = [n.node_namespace, n.node_name]
                        if e not in self.result["nodes"]:
                            self.result["nodes"].append(e)
            if not got:
                time.sleep(0.001)

    def service(self, name, kind):
        key = (name, kind)
        if key not in self.services:
            full = join(self.ns, name if name.startswith("/") else self.node + "/" + name)
            req_t, resp_t = {
                "trigger": (TriggerRequest, TriggerResponse),
                "calibrate": (CalibrateRequest, CalibrateResponse),
                "get_parameters": (GetParametersRequest, GetParametersResponse),
                "set_parameters": (SetParametersRequest, SetParametersResponse),
            }[kind]
            w = DataWriter(self.dp, Topic(self.dp, "rq" + full + "Request", req_t), qos_reliable())
            r = DataReader(self.dp, Topic(self.dp, "rr" + full + "Reply", resp_t), qos=qos_reliable())
            self.services[key] = (w, r, req_t)
        return self.services[key]

    def wait_matched(self, w, timeout):
        end = time.time() + timeout
        while time.time() < end:
            if w.get_matched_subscriptions():
                return True
            time.sleep(0.02)
        return False

    def call(self, step):
        """Sends `count` (default 1) requests back to back, then waits for every reply."""
        w, r, req_t = self.service(step["service"], step["type"])
        if not self.wait_matched(w, step.get("match_timeout", 10)):
            raise SystemExit(f"service {step['service']}: no server matched")
        time.sleep(0.2)  # let the server's reply writer match our reader too
        fields = {}
        if step["type"] == "trigger":
            fields["structure_needs_at_least_one_member"] = 0
        elif step["type"] == "get_parameters":
            fields["names"] = step["names"]
        elif step["type"] == "set_parameters":
            fields["parameters"] = [Parameter(n, param_value(v)) for n, v in step["values"].items()]
        else:
            fields["method"] = step.get("method", "default")
            fields["apply"] = bool(step.get("apply", False))
        t0 = time.time()
        waiting = []
        for _ in range(step.get("count", 1)):
            self.seq += 1
            waiting.append(self.seq)
            w.write(req_t(client_guid=self.guid, seq=self.seq, **fields))
        end = t0 + step.get("timeout", 10)
        while waiting and time.time() < end:
            for s in r.take(N=10):
                if s.client_guid == self.guid and s.seq in waiting:
                    waiting.remove(s.seq)
                    d = {k: getattr(s, k) for k in s.__dataclass_fields__}
                    for k in ("rms_before", "rms_after", "rms_validation"):
                        if k in d:
                            d[k] = repr(d[k])
                    if "values" in d:
                        d["values"] = [param_json(v) for v in d["values"]]
                    if "results" in d:
                        d["results"] = [{"successful": x.successful, "reason": x.reason}
                                        for x in d["results"]]
                    if "unidentifiable" in d:
                        d["unidentifiable"] = list(d["unidentifiable"])
                    d["service"] = step["service"]
                    d["elapsed_s"] = time.time() - t0
                    with self.lock:
                        d["positions_so_far"] = len(self.result["positions"])
                    self.result["calls"].append(d)
            time.sleep(0.005)
        if waiting:
            raise SystemExit(f"service {step['service']}: no reply in {step.get('timeout', 10)} s")

    def stream(self, step):
        if not self.wait_matched(self.js_w, 10):
            raise SystemExit("joint_states: no subscriber matched")
        time.sleep(0.3)
        want = step.get("expect", 0) + len(self.result["positions"])
        period = 1.0 / step.get("rate", 1000.0)
        start = time.time()
        n = 0
        with open(step["file"]) as f:
            for line in f:
                m = json.loads(line)
                st = Time(m["sec"], m["nanosec"])
                if m["t"] == "js":
                    pos = [float(v) for v in m["position"]]
                    self.js_w.write(
                        JointState(
                            Header(st, m.get("frame", "")),
                            m["name"],
                            pos,
                            [float("nan")] * len(pos),
                            [],
                        )
                    )
                else:
                    self.ref_w.write(
                        PointStamped(
                            Header(st, m["frame"]), Point(float(m["x"]), float(m["y"]), float(m["z"]))
                        )
                    )
                n += 1
                delay = start + n * period - time.time()
                if delay > 0:
                    time.sleep(delay)
        self.result["published"] = n
        self.result["publish_s"] = time.time() - start
        end = time.time() + step.get("timeout", 30)
        while time.time() < end:
            with self.lock:
                if len(self.result["positions"]) >= want:
                    break
            time.sleep(0.01)
        time.sleep(step.get("settle", 0.3))

    def garbage(self, step):
        @dataclass
        class Garbage(IdlStruct, typename=step["type"]):
            a: uint8

        dp = DomainParticipant(self.sc["domain"])
        w = DataWriter(dp, Topic(dp, "rt" + join(self.ns, step["topic"]), Garbage), qos_reliable())
        if not self.wait_matched(w, 10):
            raise SystemExit(f"garbage on {step['topic']}: no subscriber matched")
        time.sleep(0.3)
        for i in range(step.get("count", 1)):
            w.write(Garbage(a=i % 256))
            time.sleep(0.01)
        time.sleep(0.5)
        self.result.setdefault("garbage", 0)
        self.result["garbage"] += step.get("count", 1)

    def wait_node(self, step):
        end = time.time() + step.get("timeout", 20)
        while time.time() < end:
            with self.lock:
                if [self.ns, self.node] in self.result["nodes"]:
                    return
            time.sleep(0.05)
        raise SystemExit(f"node {self.ns} {self.node} not seen on ros_discovery_info")

    def diagnostics(self, step):
        end = time.time() + step.get("timeout", 5)
        self.diag_r.take(N=100)
        while time.time() < end:
            for s in self.diag_r.take(N=10):
                self.result["diagnostics"].append(
                    {
                        st.name: {
                            "level": st.level,
                            "message": st.message,
                            "values": {kv.key: kv.value for kv in st.values},
                        }
                        for st in s.status
                    }
                )
                return
            time.sleep(0.01)
        raise SystemExit("no /diagnostics message")

    def run(self):
        for step in self.sc["steps"]:
            op = step["op"]
            if op == "wait_node":
                self.wait_node(step)
            elif op == "call":
                self.call(step)
            elif op == "stream":
                self.stream(step)
            elif op == "stream_bg":
                self.bg = threading.Thread(target=self.stream, args=(step,))
                self.bg.start()
            elif op == "join_bg":
                self.bg.join()
            elif op == "sleep":
                time.sleep(step["s"])
            elif op == "diagnostics":
                self.diagnostics(step)
            elif op == "garbage":
                self.garbage(step)
            else:
                raise SystemExit(f"unknown step {op}")
        self.stop = True
        self.reader.join()
        return self.result


def main():
    sc = json.load(open(sys.argv[1]))
    res = Peer(sc).run()
    with open(sys.argv[2], "w") as f:
        json.dump(res, f)


if __name__ == "__main__":
    main()
