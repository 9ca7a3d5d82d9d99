"""The sonar corridor simulator: ARIA maps, a Pioneer 3-DX with its sonar ring, an expert driver
with recovery episodes, and outputs as a simulator log (JSON Lines) or ROS bags.

    from studkit.sim import load_map, simulate, write_simlog
    run = simulate(load_map("corridor"), load_profile("p3dx"), minutes=10, seed=0)
    write_simlog(run, Path("corridor.jsonl"))

`read_simlog` reads a log back as a :class:`~studkit.sources.base.Stream` for `convert`.
"""

from studkit.sim.bags import write_sim_bag
from studkit.sim.drivers import DriverKind, ExpertSettings, Phase, RecoverySettings
from studkit.sim.errors import MapError, StartPoseError
from studkit.sim.maps import BUNDLED_MAPS, Cairn, Scene, SimMap, load_map, parse_map, read_map
from studkit.sim.robot import P3DX, RobotModel
from studkit.sim.run import SimOptions, SimRun, simulate, simulate_with
from studkit.sim.simlog import (
    SIMLOG_FORMAT,
    SIMLOG_VERSION,
    SimlogData,
    SimRecording,
    read_simlog,
    read_simlog_data,
    read_simlog_header,
    write_simlog,
)
from studkit.sim.sonar import SonarArray, SonarModel

__all__ = [
    "BUNDLED_MAPS",
    "P3DX",
    "SIMLOG_FORMAT",
    "SIMLOG_VERSION",
    "Cairn",
    "DriverKind",
    "ExpertSettings",
    "MapError",
    "Phase",
    "RecoverySettings",
    "RobotModel",
    "Scene",
    "SimMap",
    "SimOptions",
    "SimRecording",
    "SimRun",
    "SimlogData",
    "SonarArray",
    "SonarModel",
    "StartPoseError",
    "load_map",
    "parse_map",
    "read_map",
    "read_simlog",
    "read_simlog_data",
    "read_simlog_header",
    "simulate",
    "simulate_with",
    "write_sim_bag",
    "write_simlog",
]
