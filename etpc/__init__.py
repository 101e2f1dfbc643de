"""etpc: event-triggered predictor-based control with a gain-scheduled ESO for NCS.

The controller of González, Cuenca, Balaguer and García ("Event-triggered predictor-based
control with gain-scheduling and extended state observer for networked control systems"):
Artstein's reduction over the controller→actuator delay bounds, a predictor ESO scheduled on the
measured sensor→controller delay, relative event triggers on both links, and a discrete-time
simulator of the closed loop over two impaired links.

Importing ``etpc`` imports neither MuJoCo nor cvxpy.
"""

from . import _jit  # noqa: F401  (numba's cache folder, chosen before numba is imported)
from ._version import __version__
from .artstein import Artstein, artstein
from .controller import KINDS, ETPController, make_controller
from .event_trigger import EventTrigger, event_trigger
from .model import Gains, ModelError, Plant
from .network import Link, ReceiverBuffer
from .scenario import ScenarioError, load_scenario
from .simulate import LinearPlant, SimResult, closed_loop

__all__ = ["__version__", "Artstein", "artstein", "ETPController", "KINDS", "make_controller",
           "EventTrigger", "event_trigger", "Gains", "ModelError", "Plant", "Link",
           "ReceiverBuffer", "ScenarioError", "load_scenario", "LinearPlant", "SimResult",
           "closed_loop"]
