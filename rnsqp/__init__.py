"""rnsqp — Reaction Null Space whole-body control as a prioritised QP (Nenchev 2013), judged in MuJoCo."""

from .dynamics import Dynamics
from .partition import Partition, PartitionError
from .system import ModelError, State, System, list_robots, load

__all__ = ["Dynamics", "ModelError", "Partition", "PartitionError", "State", "System", "list_robots", "load"]
