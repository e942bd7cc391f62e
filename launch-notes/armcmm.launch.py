"""`armcmm node` from ros2 launch: the README tour's arm, optionally with the simulated arm
(`armcmm demo`) feeding it, or two arms from `params.yaml`.

    ros2 launch launch-notes/armcmm.launch.py                  # /tmp/armcmm-tour/arm.yaml
    ros2 launch launch-notes/armcmm.launch.py demo:=true       # and the simulated arm
    ros2 launch launch-notes/armcmm.launch.py calibration_file:=/var/lib/armcmm/arm.yaml rmw:=cyclone
    ros2 launch launch-notes/armcmm.launch.py two_arms:=true   # /arm1, /arm2 (params.yaml)

The default calibration file is the copy the README's tour makes before starting the node
(`mkdir -p /tmp/armcmm-tour; cp bags/nominal.yaml /tmp/armcmm-tour/nominal.yaml;
cp bags/nominal.yaml /tmp/armcmm-tour/arm.yaml`); the node writes beside it (points,
history, backup), so never point it at a shipped file. `demo:=true` starts
`armcmm demo --nominal <dir>/nominal.yaml --truth <dir>/truth.yaml` in the same directory.

`armcmm` is a plain executable (not an ament package), so it is started with ExecuteProcess;
it follows the ROS 2 command-line conventions (--ros-args -r/-p/--params-file/--log-level)
and ROS_DOMAIN_ID like any rclcpp node. RMW_IMPLEMENTATION does not apply to it (it speaks
DDS itself); choose `service_mapping` (here `rmw`) to match the RMW of the nodes calling its
services, parameter services included.
"""

import os

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, ExecuteProcess, OpaqueFunction
from launch.substitutions import LaunchConfiguration

HERE = os.path.dirname(os.path.abspath(__file__))
TOUR = "/tmp/armcmm-tour"


def truthy(text):
    return text.strip().lower() in ("1", "true", "yes", "on")


def nodes(context):
    arg = lambda name: LaunchConfiguration(name).perform(context)
    mapping = {"fastrtps": "enhanced", "cyclone": "cyclone"}[arg("rmw")]
    armcmm = arg("armcmm")
    actions = []
    if truthy(arg("two_arms")):
        for ns in ("arm1", "arm2"):
            actions.append(
                ExecuteProcess(
                    name=f"armcmm_{ns}",
                    cmd=[
                        armcmm, "node", "--ros-args",
                        "-r", f"__ns:=/{ns}",
                        "--params-file", os.path.join(HERE, "params.yaml"),
                        "-p", f"service_mapping:={mapping}",
                        # The tracker publishes in its own namespace: remap onto it.
                        "-r", f"reference_point:=/tracker/{ns}/point",
                        "--log-level", "info",
                    ],
                    output="screen",
                    sigterm_timeout="2",
                )
            )
        return actions
    calibration = os.path.abspath(arg("calibration_file"))
    if not os.path.isfile(calibration):
        raise RuntimeError(
            f"calibration_file {calibration} does not exist; make the tour's copy first: "
            f"mkdir -p {TOUR} && cp bags/nominal.yaml {TOUR}/nominal.yaml && "
            f"cp bags/nominal.yaml {TOUR}/arm.yaml (or pass calibration_file:=...)"
        )
    workdir = os.path.dirname(calibration)
    actions.append(
        ExecuteProcess(
            name="armcmm",
            cmd=[
                armcmm, "node", "--ros-args",
                "-p", f"calibration_file:={calibration}",
                "-p", f"service_mapping:={mapping}",
                "--log-level", "info",
            ],
            cwd=workdir,
            output="screen",
            sigterm_timeout="2",
        )
    )
    if truthy(arg("demo")):
        nominal = os.path.join(workdir, "nominal.yaml")
        if not os.path.isfile(nominal):
            raise RuntimeError(f"demo:=true needs the nominal geometry {nominal} (the tour's copy)")
        actions.append(
            ExecuteProcess(
                name="armcmm_demo",
                cmd=[armcmm, "demo", "--nominal", nominal,
                     "--truth", os.path.join(workdir, "truth.yaml")],
                cwd=workdir,
                output="screen",
                sigterm_timeout="2",
            )
        )
    return actions


def generate_launch_description():
    return LaunchDescription(
        [
            DeclareLaunchArgument("calibration_file", default_value=f"{TOUR}/arm.yaml",
                                  description="the calibration in use (a working copy)"),
            DeclareLaunchArgument("demo", default_value="false",
                                  description="true: also start the simulated arm (armcmm demo)"),
            DeclareLaunchArgument("two_arms", default_value="false",
                                  description="true: /arm1 and /arm2 from params.yaml instead"),
            DeclareLaunchArgument("rmw", default_value="fastrtps",
                                  description="fastrtps or cyclone: the RMW of the service callers"),
            DeclareLaunchArgument("armcmm", default_value="armcmm",
                                  description="path of the armcmm binary"),
            OpaqueFunction(function=nodes),
        ]
    )
