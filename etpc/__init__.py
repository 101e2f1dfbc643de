"""etpc: event-triggered predictor-based control with a gain-scheduled ESO for NCS.

The controller of González, Cuenca, Balaguer and García ("Event-triggered predictor-based
control with gain-scheduling and extended state observer for networked control systems"):
Artstein's reduction over the controller→actuator delay bounds, a predictor ESO scheduled on the
measured sensor→controller delay, relative event triggers on both links, and a discrete-time
simulator of the closed loop over two impaired links.

The Python API: :class:`Scenario` (a typed, validated scenario; TOML in and out),
:func:`simulate` (every controller kind of a scenario -> :class:`Response`, in
python-control's time-response conventions) and :meth:`Plant.from_statespace` (a plant from a
python-control or scipy state-space system).

Importing ``etpc`` imports neither MuJoCo, cvxpy nor Dask.

Examples
--------
>>> import etpc
>>> r = etpc.simulate(etpc.Scenario.load("example2", {"run.duration": 2.0}))
>>> sorted(r.runs), r.runs["proposed"].summary["steps"]
(['delayfree', 'nocomp', 'proposed'], 200)
"""

from . import _jit  # noqa: F401  (numba's cache folder, chosen before numba is imported)
from ._version import __version__
from .api import Scenario
from .artstein import Artstein, artstein
from .controller import KINDS, ETPController, make_controller
from .event_trigger import EventTrigger, event_trigger
from .model import Gains, ModelError, Plant
from .network import Link, ReceiverBuffer
from .response import Response, RunResponse, simulate
from .scenario import ScenarioError, load_scenario
from .simulate import LinearPlant, SimResult, closed_loop

__all__ = ["__version__", "Scenario", "simulate", "Response", "RunResponse", "Artstein",
           "artstein", "ETPController", "KINDS", "make_controller", "EventTrigger",
           "event_trigger", "Gains", "ModelError", "Plant", "Link", "ReceiverBuffer",
           "ScenarioError", "load_scenario", "LinearPlant", "SimResult", "closed_loop"]
