"""rnsqp — Reaction Null Space whole-body control as a prioritised QP (Nenchev 2013), judged in MuJoCo."""

import os as _os

# Offscreen rendering (report snapshots) on a machine without a display: MuJoCo picks its OpenGL platform
# when it is first imported, so the default has to be set before that. EGL with Mesa's llvmpipe renders on
# the CPU; a user's own MUJOCO_GL (or a display) wins.
if "MUJOCO_GL" not in _os.environ and not _os.environ.get("DISPLAY"):
    _os.environ["MUJOCO_GL"] = "egl"

from .controller import Command, Controller, LawResult, Phase
from .dynamics import Dynamics
from .hooks import JointImpedance
from .partition import Partition, PartitionError
from .sim.disturbance import Disturbance
from .sim.loop import simulate
from .sim.record import Run
from .stack import Level, Stack
from .system import ModelError, State, System, list_robots, load
from .task import Task, TaskError, TaskRows, TickContext

__all__ = ["Command", "Controller", "Disturbance", "Dynamics", "JointImpedance", "LawResult", "Phase", "Level", "ModelError", "Partition", "PartitionError",
           "Run", "Stack", "State", "System", "Task", "TaskError", "TaskRows", "TickContext", "list_robots", "load",
           "simulate"]
