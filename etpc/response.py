"""``etpc.simulate``: run a scenario, get time responses in python-control's conventions.

:func:`simulate` runs every controller kind of a :class:`~etpc.api.Scenario` (on the same
network and disturbance realisations, :mod:`etpc.runner`) and returns a :class:`Response`;
``response.runs[kind]`` is the :class:`RunResponse` of one kind.

Both follow python-control's ``TimeResponseData``: the raw data are ``t`` (time, shape (N,)),
``y`` (outputs), ``u`` (inputs) and ``x`` (states), signals indexed ``[signal, time]`` (and
``[signal, trace, time]`` for several traces, one trace per controller kind); the properties
``time``, ``outputs``, ``inputs`` and ``states`` apply squeeze processing (``squeeze=None``:
a single-input single-output run drops the signal index of inputs and outputs; ``True``
drops every index of length one; ``False`` none). ``t, y = response`` works as in
python-control.

Here the *outputs* are the controlled outputs y_s = C_s x (what the reference r tracks and
the IAE measures), the *inputs* are the inputs ū the actuator applied, and the *states* are
the plant states x. The measured outputs y = C x and the reference are ``measured`` and
``reference``. The per-sample log of every column (``LOG_COLUMNS`` of :mod:`etpc.simulate`)
stays in ``log``, and the run's summary (the ``etpc simulate --json`` fields) in ``summary``.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .api import Scenario
from .runner import build_run, simulate_scenario
from .simulate import SimResult

__all__ = ["RunResponse", "Response", "simulate"]


def _squeeze(data: np.ndarray, siso: bool, squeeze: bool | None, keep_signal: bool = False
             ) -> np.ndarray:
    if squeeze is True:
        return np.squeeze(data)
    if squeeze is None and siso and not keep_signal:
        return data[0]
    return data


class _TimeResponse:
    """What RunResponse and Response share: raw data, labels and the squeezed properties."""

    t: np.ndarray
    y: np.ndarray
    u: np.ndarray
    x: np.ndarray
    r: np.ndarray
    y_measured: np.ndarray
    squeeze: bool | None

    @property
    def noutputs(self) -> int:
        return int(self.y.shape[0])

    @property
    def ninputs(self) -> int:
        return int(self.u.shape[0])

    @property
    def nstates(self) -> int:
        return int(self.x.shape[0])

    @property
    def issiso(self) -> bool:
        """True when the run has one input and one (controlled) output."""
        return self.ninputs == 1 and self.noutputs == 1

    @property
    def output_labels(self) -> list[str]:
        return [f"y_s[{i}]" for i in range(self.noutputs)]

    @property
    def input_labels(self) -> list[str]:
        return [f"u[{i}]" for i in range(self.ninputs)]

    @property
    def state_labels(self) -> list[str]:
        return [f"x[{i}]" for i in range(self.nstates)]

    @property
    def time(self) -> np.ndarray:
        """Sample times k·dt, s."""
        return self.t

    @property
    def outputs(self) -> np.ndarray:
        """Controlled outputs y_s, indexed [output, (trace,) time], squeezed."""
        return _squeeze(self.y, self.issiso, self.squeeze)

    @property
    def inputs(self) -> np.ndarray:
        """Applied inputs ū, indexed [input, (trace,) time], squeezed."""
        return _squeeze(self.u, self.issiso, self.squeeze)

    @property
    def states(self) -> np.ndarray:
        """Plant states x, indexed [state, (trace,) time] (squeezed only if squeeze=True)."""
        return _squeeze(self.x, self.issiso, self.squeeze, keep_signal=True)

    @property
    def reference(self) -> np.ndarray:
        """Set-point r of y_s, indexed like :attr:`outputs`."""
        return _squeeze(self.r, self.issiso, self.squeeze)

    @property
    def measured(self) -> np.ndarray:
        """Measured outputs y = C x, indexed [output, (trace,) time], squeezed."""
        return _squeeze(self.y_measured, self.y_measured.shape[0] == 1 and self.ninputs == 1,
                        self.squeeze)

    def __iter__(self) -> Iterator[np.ndarray]:
        """``t, y = response``, as in python-control."""
        return iter((self.time, self.outputs))

    def __len__(self) -> int:
        return 2


class RunResponse(_TimeResponse):
    """The time response of one controller kind (see the module docstring).

    Attributes
    ----------
    kind : str
        Controller kind (``sysname``).
    t, y, u, x : ndarray
        Raw data: time (N,), outputs (p_s, N), inputs (m, N), states (n, N).
    summary : dict
        The fields of ``etpc simulate --json`` (``iae``, ``sc_rate``, ``stable``, ...).
    log : dict
        Every logged column, one row per sample (shape (N, dim)).
    success : bool
        False when the run stopped early (diverged); ``message`` says why.
    result : SimResult
        The simulator's own result (links, controller).
    """

    def __init__(self, result: SimResult, squeeze: bool | None = None) -> None:
        log = result.log
        self.kind = result.kind
        self.sysname = result.kind
        self.result = result
        self.log = log
        self.summary: dict[str, Any] = result.summary
        self.squeeze = squeeze
        self.t = np.asarray(log["t"], dtype=float)
        self.y = np.asarray(log["y_s"], dtype=float).T
        self.u = np.asarray(log["u_applied"], dtype=float).T
        self.x = np.asarray(log["x"], dtype=float).T
        self.r = np.asarray(log["r"], dtype=float).T
        self.y_measured = np.asarray(log["y"], dtype=float).T
        self.success = result.stop_reason is None
        self.message = result.stop_reason

    @property
    def ntraces(self) -> int:
        """0: one trace, no trace index (python-control's convention)."""
        return 0

    def __repr__(self) -> str:
        return (f"RunResponse(kind={self.kind!r}, samples={len(self.t)}, "
                f"iae={self.summary['iae']:.6g}, stable={self.summary['stable']})")


def _stack(runs: Sequence[RunResponse], attr: str, steps: int) -> np.ndarray:
    """[signal, trace, time]; a run that stopped early is padded with NaN."""
    first = getattr(runs[0], attr)
    out = np.full((first.shape[0], len(runs), steps), np.nan)
    for i, run in enumerate(runs):
        data = getattr(run, attr)
        out[:, i, :data.shape[1]] = data
    return out


class Response(_TimeResponse):
    """The time responses of every controller kind of a scenario.

    ``runs[kind]`` is the :class:`RunResponse` of one kind. With one kind, the raw data and
    properties are that run's, indexed [signal, time]; with several, one trace per kind
    (``trace_labels``), indexed [signal, trace, time], and a run that stopped early is padded
    with NaN. ``summary`` maps kind -> summary.

    Attributes
    ----------
    scenario : Scenario
    runs : dict of str to RunResponse
    trace_labels : list of str
        The kinds, in the order of ``controller.kind``.
    """

    def __init__(self, scenario: Scenario, runs: Mapping[str, RunResponse],
                 squeeze: bool | None = None) -> None:
        self.scenario = scenario
        self.runs: dict[str, RunResponse] = dict(runs)
        self.trace_labels = list(self.runs)
        self.squeeze = squeeze
        seq = list(self.runs.values())
        longest = max(seq, key=lambda run: len(run.t))
        self.t = longest.t
        if len(seq) == 1:
            self.y, self.u, self.x, self.r, self.y_measured = (
                longest.y, longest.u, longest.x, longest.r, longest.y_measured)
        else:
            steps = len(self.t)
            self.y, self.u, self.x, self.r, self.y_measured = (
                _stack(seq, attr, steps) for attr in ("y", "u", "x", "r", "y_measured"))
        self.summary: dict[str, dict[str, Any]] = {k: run.summary for k, run in self.runs.items()}

    @property
    def ntraces(self) -> int:
        """Number of traces (kinds); 0 when there is one (no trace index)."""
        return 0 if len(self.runs) == 1 else len(self.runs)

    def __repr__(self) -> str:
        return f"Response(scenario={self.scenario.name!r}, runs={list(self.runs)!r})"


ObserversFor = Callable[[str], Sequence[Any]]


def simulate(scenario: Scenario | str | Path, kinds: Sequence[str] | None = None, *,
             observers_for: ObserversFor | None = None, squeeze: bool | None = None
             ) -> Response:
    """Run a scenario on the linear plant, every controller kind it lists.

    Parameters
    ----------
    scenario : Scenario, or a built-in name or TOML path
        A name or path is loaded with :meth:`Scenario.load`.
    kinds : sequence of str, optional
        Kinds to run (default: ``scenario.controller.kind``).
    observers_for : callable, optional
        ``observers_for(kind)`` returns the observers of that run (recorders, progress), as in
        :func:`etpc.simulate.closed_loop`.
    squeeze : bool, optional
        Squeeze processing of the properties (module docstring).

    Returns
    -------
    Response

    Raises
    ------
    ScenarioError, ValueError
        A bad scenario, or one whose parts cannot be built (every kind is built before any
        runs).

    Examples
    --------
    >>> r = simulate(Scenario.load("example2", {"run.duration": 1.0}))
    >>> r.trace_labels
    ['delayfree', 'nocomp', 'proposed']
    >>> r.time.shape, r.outputs.shape, r.states.shape  # SISO: [trace, time]; x: [x, trace, time]
    ((100,), (3, 100), (2, 3, 100))
    >>> run = r.runs["proposed"]
    >>> run.y.shape, run.outputs.shape, run.states.shape, run.summary["stable"]
    ((1, 100), (100,), (2, 100), True)
    >>> t, y = run
    """
    if not isinstance(scenario, Scenario):
        scenario = Scenario.load(scenario)
    scn = scenario.to_dict()
    kinds = list(scenario.controller.kind if kinds is None else kinds)
    if not kinds:
        raise ValueError("kinds: expected at least one controller kind")
    for kind in kinds:
        if kind not in scenario.controller.kind:
            raise ValueError(f"kinds: {kind!r} is not among controller.kind = "
                             f"{list(scenario.controller.kind)}")
        build_run(scn, kind)  # a half-valid scenario never starts
    runs = {}
    for kind in kinds:
        observers = observers_for(kind) if observers_for else ()
        runs[kind] = RunResponse(simulate_scenario(scn, kind, observers), squeeze)
    return Response(scenario, runs, squeeze)
