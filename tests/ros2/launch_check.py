#!/usr/bin/env python3
"""The commands `ros2 launch launch-notes/armcmm.launch.py ARG:=VALUE...` would start,
without ROS 2's `launch` package (no wheel of it exists): minimal stand-ins for the few
`launch` classes the file uses, then the file's own generate_launch_description().

    launch_check.py LAUNCH_FILE RESULT.json [ARG:=VALUE ...]

RESULT: {"defaults": {arg: default}, "processes": [{"name", "cmd", "cwd"}]} or
{"error": text} when the file refuses the arguments.
"""
import importlib.util
import json
import sys
import types


class LaunchDescription:
    def __init__(self, entities):
        self.entities = entities


class DeclareLaunchArgument:
    def __init__(self, name, default_value=None, description=""):
        self.name, self.default_value, self.description = name, default_value, description


class ExecuteProcess:
    def __init__(self, cmd, name=None, cwd=None, **_):
        self.cmd, self.name, self.cwd = cmd, name, cwd


class OpaqueFunction:
    def __init__(self, function):
        self.function = function


class LaunchConfiguration:
    def __init__(self, name):
        self.name = name

    def perform(self, context):
        return context[self.name]


def install_stubs():
    launch = types.ModuleType("launch")
    launch.LaunchDescription = LaunchDescription
    actions = types.ModuleType("launch.actions")
    actions.DeclareLaunchArgument = DeclareLaunchArgument
    actions.ExecuteProcess = ExecuteProcess
    actions.OpaqueFunction = OpaqueFunction
    subs = types.ModuleType("launch.substitutions")
    subs.LaunchConfiguration = LaunchConfiguration
    launch.actions, launch.substitutions = actions, subs
    sys.modules.update({"launch": launch, "launch.actions": actions,
                        "launch.substitutions": subs})


def main():
    install_stubs()
    spec = importlib.util.spec_from_file_location("armcmm_launch", sys.argv[1])
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    ld = mod.generate_launch_description()
    defaults = {e.name: e.default_value for e in ld.entities
                if isinstance(e, DeclareLaunchArgument)}
    context = dict(defaults)
    for a in sys.argv[3:]:
        k, v = a.split(":=", 1)
        if k not in defaults:
            raise SystemExit(f"unknown launch argument {k}")
        context[k] = v
    out = {"defaults": defaults, "processes": []}
    try:
        for e in ld.entities:
            if isinstance(e, OpaqueFunction):
                for p in e.function(context):
                    out["processes"].append({"name": p.name, "cmd": p.cmd, "cwd": p.cwd})
    except RuntimeError as err:
        out = {"defaults": defaults, "error": str(err)}
    json.dump(out, open(sys.argv[2], "w"))


if __name__ == "__main__":
    main()
