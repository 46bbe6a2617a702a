"""The task library: one module per kind of task, each implementing rnsqp's task protocol."""

from .attitude import BaseAttitude
from .com import CenterOfMass
from .compensating import CompensatingSubsystem
from .contact import FixedContact, PlanarContact, PointContact
from .damping import InertialDamping
from .endlink import EndLinkMotion
from .force import ContactForce
from .limits import JointLimits, TorqueLimits
from .posture import JointAcceleration, Posture
from .rns import ImposedForce, Reactionless

__all__ = ["BaseAttitude", "CenterOfMass", "CompensatingSubsystem", "ContactForce", "EndLinkMotion", "FixedContact",
           "ImposedForce", "InertialDamping", "JointAcceleration", "JointLimits", "PlanarContact", "PointContact",
           "Posture", "Reactionless", "TorqueLimits"]
