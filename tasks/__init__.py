"""The task library: one module per kind of task, each implementing rnsqp's task protocol."""

from .attitude import BaseAttitude
from .centered_damping import CenteredInertialDamping
from .com import CenterOfMass
from .compensating import CompensatingSubsystem
from .contact import FixedContact, PlanarContact, PointContact
from .cop_centering import CopCentering
from .damping import InertialDamping
from .endlink import EndLinkMotion
from .endlink_reactionless import EndLinkReactionless
from .endlink_rns import EndLinkRNS
from .force import ContactForce
from .imposed_force_feedback import ImposedForceFeedback
from .limits import JointLimits, TorqueLimits
from .nullspace_posture import NullSpacePosture
from .posture import JointAcceleration, Posture
from .rns import ImposedForce, Reactionless
from .sliding_contact import SlidingContact
from .static_balance import StaticBalance

__all__ = ["BaseAttitude", "CenterOfMass", "CenteredInertialDamping", "CompensatingSubsystem", "ContactForce",
           "CopCentering", "EndLinkMotion", "EndLinkRNS", "EndLinkReactionless", "FixedContact", "ImposedForce",
           "ImposedForceFeedback", "InertialDamping", "JointAcceleration", "JointLimits", "NullSpacePosture",
           "PlanarContact", "PointContact", "Posture", "Reactionless", "SlidingContact", "StaticBalance",
           "TorqueLimits"]
