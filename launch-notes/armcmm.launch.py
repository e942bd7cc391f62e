"""Two arm CMMs, each with its driver's joint_states and a laser tracker, beside other nodes.

    ros2 launch launch-notes/armcmm.launch.py rmw:=fastrtps
    ros2 launch launch-notes/armcmm.launch.py rmw:=cyclone

`armcmm` is a plain executable (not an ament package), so it is started with ExecuteProcess;
it follows the ROS 2 command-line conventions (--ros-args -r/-p/--params-file/--log-level)
and ROS_DOMAIN_ID like any rclcpp node. RMW_IMPLEMENTATION does not apply to it (it speaks
DDS itself); choose `service_mapping` to match the RMW of the nodes calling its services.
"""

import os

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, ExecuteProcess, OpaqueFunction
from launch.substitutions import LaunchConfiguration

HERE = os.path.dirname(os.path.abspath(__file__))


def arms(context):
    rmw = LaunchConfiguration("rmw").perform(context)
    mapping = {"fastrtps": "enhanced", "cyclone": "cyclone"}[rmw]
    armcmm = LaunchConfiguration("armcmm").perform(context)
    actions = []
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


def generate_launch_description():
    return LaunchDescription(
        [
            DeclareLaunchArgument("rmw", default_value="fastrtps",
                                  description="fastrtps or cyclone: the RMW of the service callers"),
            DeclareLaunchArgument("armcmm", default_value="armcmm",
                                  description="path of the armcmm binary"),
            OpaqueFunction(function=arms),
        ]
    )
