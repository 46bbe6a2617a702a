"""rnsqp — Reaction Null Space whole-body control as a prioritised QP (Nenchev 2013), judged in MuJoCo."""

from .controller import Command, Controller
from .dynamics import Dynamics
from .partition import Partition, PartitionError
from .runner import Disturbance, Run, simulate
from .stack import Level, Stack
from .system import ModelError, State, System, list_robots, load
from .task import Task, TaskError, TaskRows, TickContext

__all__ = ["Command", "Controller", "Disturbance", "Dynamics", "Level", "ModelError", "Partition", "PartitionError",
           "Run", "Stack", "State", "System", "Task", "TaskError", "TaskRows", "TickContext", "list_robots", "load",
           "simulate"]
