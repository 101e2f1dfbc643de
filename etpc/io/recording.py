"""MCAP recordings of closed-loop runs (Foxglove opens them) and reading them back.

:class:`McapRecorder` is an observer of :func:`etpc.simulate.closed_loop`: for each sample it
writes one JSON message per signal topic, and one message per network packet as soon as the
packet's fate is known (its arrival, or its loss, which the link decides at the send instant).
It holds :data:`HOLD` samples and writes them together, in that order, their JSON formatted by
compiled code (:mod:`etpc.io.sample_json`) into the bytes Python's encoder gives.
Every numeric channel has a JSON schema (:data:`SCHEMAS`, encoding ``jsonschema``); ``log_time``
and ``publish_time`` are the simulation time in nanoseconds and each channel numbers its
messages with its own ``sequence`` (from 1). Non-finite numbers (a diverging run) are written as
``null``. The file is written by the Foxglove SDK's MCAP writer (zstd chunks), which costs less
per message than the ``mcap`` package's writer (``benchmarks/bench_recording.py``).

A plant adapter with a ``scene()`` method (the test-bed's) adds Foxglove's well-known messages,
so that the 3-D panel draws the run (:mod:`etpc.io.scene3d`): ``/scene``, one
``foxglove.SceneUpdate`` at t = 0 with the model's shapes fixed to their frames, and ``/tf``, one
``foxglove.FrameTransforms`` per sample that places every frame of the chain (for the Hover:
base -> yaw -> pitch -> roll, and the set-point ghost ``setpoint`` turned to r_k). Both use the
SDK's protobuf schemas; ``docs/foxglove-layout.json`` is a layout for these topics.

Topics (``k``: sample index, ``t``: simulation time in s, in every per-sample message):

==========================  ==============================================================
``/reference``              set-point r_k
``/plant/output``           true controlled output y_s,k and plant state x_k
``/sensor/measurement``     measurement y_k and whether the sensor trigger (19) sent it
``/controller/estimate``    ESO estimates ẑ_k, χ̂_k, ω̂_k = C_w χ̂_k (14), measured d_k^SC
``/controller/command``     ũ_k (10), u_k (8) and whether the trigger (9) fired
``/actuator/applied``       input ū_k the actuator applies and its measured d_k^CA
``/disturbance``            w_k = ω_k + ω_u,k acting on the plant
``/network/sc``, ``/ca``    one message per packet (see ``PACKET_SCHEMA``)
``/testbed/motors``         test-bed only: the four motor voltages after dead zone/saturation
``/testbed/joints``         test-bed only: joint positions
``/tf``, ``/scene``         test-bed only: ``foxglove.FrameTransforms``, ``foxglove.SceneUpdate``
``/run/summary``            the run's summary (``etpc simulate --json``), once, at the end
==========================  ==============================================================

The test-bed topics are written when the plant adapter has ``telemetry()`` returning
``{"motors": [...], "joints": [...]}`` (lists of numbers). Metadata records ``scenario`` (the
validated scenario as TOML), ``run`` (variant, seed, sampling period, planned steps) and
``versions`` (Python and package versions).

A file is written as ``PATH.RANDOM.part`` (created exclusively, :mod:`etpc.io.outputs`) and
renamed to ``PATH`` when the run closes, which
:func:`~etpc.simulate.closed_loop` guarantees even on Ctrl-C, an exception or divergence; the
summary of such a run has ``interrupted = true`` (fewer steps than planned and no stop reason).
While it records, the recorder holds Ctrl-C until the end of the current sample (when it runs
in the main thread), so that an interrupt never cuts an MCAP record in half.
"""

from __future__ import annotations

import json
import math
import platform
import signal
import threading
from dataclasses import dataclass
from importlib import metadata as importlib_metadata
from pathlib import Path

import numpy as np

from etpc.toml_dump import dumps as toml_dumps

from . import sample_json

__all__ = ["McapRecorder", "Recording", "read_recording", "SCHEMAS", "PACKET_SCHEMA",
           "SAMPLE_TOPICS", "HOLD", "package_versions"]

_NUMBER = {"type": ["number", "null"], "description": "null when not finite"}
_INT = {"type": "integer"}


def _array(description):
    return {"type": "array", "items": _NUMBER, "description": description}


def _sample_schema(title, **props):
    props = {"k": {"type": "integer", "description": "sample index"},
             "t": {"type": "number", "description": "simulation time, s"}, **props}
    return {"title": title, "type": "object", "properties": props, "required": list(props)}


PACKET_SCHEMA = {
    "title": "etpc.Packet",
    "description": "one transmission on a link and its fate",
    "type": "object",
    "properties": {
        "timestamp": {"type": "integer", "description": "packet timestamp (its send step)"},
        "send_step": {"type": "integer", "description": "sample at which it was sent"},
        "send_time": {"type": "number", "description": "send time, s"},
        "arrival_step": {"type": ["integer", "null"],
                         "description": "sample at which it arrived; null: lost or in flight"},
        "lost": {"type": "boolean"},
        "in_flight": {"type": "boolean", "description": "still travelling when the run ended"},
        "discarded": {"type": "boolean",
                      "description": "arrived after a newer packet (out of order), not used"},
        "transmission_delay": {"type": ["integer", "null"],
                               "description": "arrival_step - send_step, samples"},
        "delay_at_receiver": {"type": ["integer", "null"],
                              "description": "d = k - T measured by the receiver right after "
                                             "the arrival, samples"},
    },
    "required": ["timestamp", "send_step", "send_time", "arrival_step", "lost", "in_flight",
                 "discarded", "transmission_delay", "delay_at_receiver"],
}

SCHEMAS = {
    "/reference": _sample_schema("etpc.Reference", r=_array("set-point r_k for y_s")),
    "/plant/output": _sample_schema("etpc.PlantOutput", y_s=_array("true controlled output"),
                                    x=_array("plant state x_k")),
    "/sensor/measurement": _sample_schema(
        "etpc.Measurement", y=_array("measured output y_k"),
        sent={"type": "boolean", "description": "sensor trigger (19) fired: SC packet sent"}),
    "/controller/estimate": _sample_schema(
        "etpc.Estimate", z_hat=_array("predicted state estimate ẑ_k (14)"),
        chi_hat=_array("exosystem state estimate χ̂_k"),
        omega_hat=_array("disturbance estimate ω̂_k = C_w χ̂_k"),
        d_sc={"type": "integer", "description": "measured SC delay; -1 before the first packet"}),
    "/controller/command": _sample_schema(
        "etpc.Command", u_tilde=_array("candidate control ũ_k (10)"),
        u=_array("control u_k kept by (8)"),
        fired={"type": "boolean", "description": "trigger (9) fired: CA packet sent"}),
    "/actuator/applied": _sample_schema(
        "etpc.Applied", u=_array("input ū_k applied by the actuator"),
        d_ca={"type": "integer", "description": "measured CA delay; -1 before the first packet"}),
    "/disturbance": _sample_schema("etpc.Disturbance",
                                   w=_array("disturbance w_k = ω_k + ω_u,k on the plant")),
    "/network/sc": PACKET_SCHEMA,
    "/network/ca": PACKET_SCHEMA,
    "/testbed/motors": _sample_schema(
        "etpc.Motors", voltages=_array("motor voltages after dead zone and saturation, V")),
    "/testbed/joints": _sample_schema("etpc.Joints", positions=_array("joint positions")),
    "/run/summary": {"title": "etpc.Summary", "type": "object",
                     "description": "summary fields of `etpc simulate --json`, plus variant, "
                                    "planned_steps and interrupted",
                     "properties": {"variant": {"type": "string"},
                                    "steps": _INT, "planned_steps": _INT,
                                    "interrupted": {"type": "boolean"},
                                    "sc_rate": _NUMBER, "ca_rate": _NUMBER,
                                    "stable": {"type": "boolean"}},
                     "required": ["variant", "steps", "planned_steps", "interrupted"]},
}

_F, _B, _S = sample_json.FLOAT, sample_json.BOOL, sample_json.SIGNED
#: Fields of each per-sample topic after ``k`` and ``t``: (name, value: a log key, or ẑ's
#: parts ``chi_hat`` and ``omega_hat``, :meth:`McapRecorder._sample_values`), kind).
_SAMPLE_FIELDS = {
    "/reference": [("r", "r", _F)],
    "/plant/output": [("y_s", "y_s", _F), ("x", "x", _F)],
    "/sensor/measurement": [("y", "y", _F), ("sent", "sc_sent", _B)],
    "/controller/estimate": [("z_hat", "z_hat", _F), ("chi_hat", "chi_hat", _F),
                             ("omega_hat", "omega_hat", _F), ("d_sc", "d_sc", _S)],
    "/controller/command": [("u_tilde", "u_tilde", _F), ("u", "u", _F),
                            ("fired", "ca_sent", _B)],
    "/actuator/applied": [("u", "u_applied", _F), ("d_ca", "d_ca", _S)],
    "/disturbance": [("w", "w", _F)],
}
SAMPLE_TOPICS = tuple(_SAMPLE_FIELDS)
#: The test-bed's topics, from the plant's ``telemetry()`` (value: its key).
_TELEMETRY_FIELDS = {"/testbed/motors": [("voltages", "motors", _F)],
                     "/testbed/joints": [("positions", "joints", _F)]}
#: Samples whose messages are formatted (compiled, :mod:`etpc.io.sample_json`) and written at
#: a time; a Ctrl-C or an error writes the ones held before the file closes.
HOLD = 512


def _template(topics):
    """A :class:`~etpc.io.sample_json.Template` of messages ``k``, ``t``, then ``topics``'s
    list fields ``(name, kind, entries)``, ``entries=None`` for the scalar (non-float) ones."""
    return sample_json.Template([
        (topic, [("k", sample_json.SIGNED, None), ("t", sample_json.FLOAT, None)]
         + [(name, kind, entries if kind == sample_json.FLOAT else None)
            for name, kind, entries in fields])
        for topic, fields in topics.items()])


def _clean(obj):
    """JSON-safe copy: numpy to Python, non-finite floats to None."""
    if isinstance(obj, dict):
        return {k: _clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple, np.ndarray)):
        return [_clean(v) for v in (obj.tolist() if isinstance(obj, np.ndarray) else obj)]
    if isinstance(obj, np.generic):
        obj = obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def package_versions():
    """Versions of Python and of the packages a run depends on (metadata only, no imports)."""
    out = {"python": platform.python_version()}
    for name in ("etpc", "numpy", "scipy", "mcap", "mujoco", "matplotlib"):
        try:
            out[name] = importlib_metadata.version(name)
        except importlib_metadata.PackageNotFoundError:
            out[name] = "not installed"
    return out


_encode = json.JSONEncoder(separators=(",", ":"), allow_nan=False).encode


def _ns(t):
    return int(round(t * 1e9))


class _HeldInterrupt:
    """Holds SIGINT and SIGTERM until :meth:`release`, which then calls the handler it held
    (Python's raises KeyboardInterrupt; ``etpc``'s SIGTERM handler does the same).

    Only in the main thread and only for a signal with a Python handler; otherwise it does
    nothing and the signal arrives as usual.
    """

    _SIGNALS = (signal.SIGINT, signal.SIGTERM)

    def __init__(self):
        self.pending = None
        self._previous = {}

    def install(self):
        if threading.current_thread() is not threading.main_thread():
            return
        for signum in self._SIGNALS:
            if callable(signal.getsignal(signum)):
                self._previous[signum] = signal.signal(signum, self._hold)

    def _hold(self, signum, frame):
        self.pending = signum

    def release(self):
        if self.pending is not None:
            signum, self.pending = self.pending, None
            self._previous.get(signum, signal.default_int_handler)(signum, None)

    def uninstall(self):
        for signum, previous in self._previous.items():
            signal.signal(signum, previous)
        self._previous = {}


class McapRecorder:
    """Observer that records one run to an MCAP file (module docstring).

    Parameters
    ----------
    path : str or Path
        Output file; written aside (``path.RANDOM.part``) and renamed when the run closes;
        ``etpc recover`` salvages the ``.part`` file of a killed process.
    scenario : dict
        The validated scenario (stored as TOML in the metadata).
    kind : str
        The variant (controller kind or label) of this run.

    Notes
    -----
    A Ctrl-C held during a sample is raised at the end of ``on_sample``, or by ``on_close``
    once the file is complete; put the recorder last among a run's observers so that the
    others are closed first.

    Examples
    --------
    >>> import tempfile, os
    >>> from etpc.scenario import load_scenario
    >>> from etpc.runner import simulate_scenario
    >>> scn = load_scenario("example1", [("run.duration", "2")])
    >>> path = os.path.join(tempfile.mkdtemp(), "run.mcap")
    >>> res = simulate_scenario(scn, "proposed", [McapRecorder(path, scn, "proposed")])
    >>> rec = read_recording(path)
    >>> len(rec.messages["/plant/output"]), rec.summary["sc_transmissions"]
    (20, 20)
    """

    def __init__(self, path, scenario, kind):
        self.path = Path(path)
        self.scenario = scenario
        self.kind = str(kind)
        self._writer = None
        self._file = None
        self._part = None
        self._channels = {}
        self._context = None
        self._scene3d = None
        self._tf = None
        self._links = {}
        self._seen = {}
        self._pending = {}
        self._telemetry = None
        self._n = None
        self._Cw = None
        self._Ts = None
        self._planned = None
        self._t_last = 0.0
        self._next = 0  # the first sample not recorded yet
        self._interrupt = _HeldInterrupt()
        self._extra = {}
        self._templates = {}  # first topic -> (sample_json.Template, the topics' writers)
        self._held = []  # (k, telemetry) of the samples not written yet
        self._log = None

    # -- observer interface -------------------------------------------------------------
    def on_start(self, plant_sim, controller, sc_link, ca_link, signals, **_):
        self._links = {"/network/sc": sc_link, "/network/ca": ca_link}
        self._seen = {topic: 0 for topic in self._links}
        self._pending = {topic: [] for topic in self._links}
        self._telemetry = getattr(plant_sim, "telemetry", None)
        scene = getattr(plant_sim, "scene", None)
        self._scene3d = scene() if callable(scene) else None
        self._n = controller.plant.n
        self._Cw = np.asarray(controller.plant.Cw)
        self._Ts = float(controller.plant.Ts)
        self._planned = signals.steps
        self._interrupt.install()
        self._open()

    def on_sample(self, k, log):
        self._next = k + 1
        self._t_last = float(log["t"][k])
        self._log = log
        # the plant's telemetry is read now; the messages are formatted HOLD samples at a time
        self._held.append((k, self._telemetry() if self._telemetry is not None else None))
        if len(self._held) >= HOLD:
            self._flush()
        self._interrupt.release()

    def _flush(self):
        """Write the held samples' messages, sample after sample: the per-sample topics,
        the test-bed's, ``/tf``, then the packets whose fate is known at that sample."""
        if not self._held:
            return
        held, self._held = self._held, []
        log = self._log
        ks = np.array([k for k, _ in held])
        blocks = [self._messages(_SAMPLE_FIELDS, ks, self._sample_values(ks, log))]
        if self._telemetry is not None:
            blocks.append(self._messages(_TELEMETRY_FIELDS, ks, {
                key: np.array([tele[key] for _, tele in held], float)
                for fields in _TELEMETRY_FIELDS.values() for _, key, _ in fields}))
        for i, (k, tele) in enumerate(held):
            ns = _ns(float(log["t"][k]))
            for writers, messages in blocks:
                for write, payload in zip(writers, messages[i]):
                    write(payload, ns)
            if self._tf is not None:
                channel, builder = self._tf
                channel.log(builder.message(ns, tele, log, k), log_time=ns)
            self._packets(k, ns)

    def _sample_values(self, ks, log):
        """The values the per-sample topics show at samples ``ks``: the log's rows, with ẑ
        split into the plant's part and χ̂, and ω̂ = C_w χ̂."""
        values = {key: np.asarray(log[key])[ks] for fields in _SAMPLE_FIELDS.values()
                  for _, key, _ in fields if key in log}
        z = np.asarray(log["z_hat"])[ks]
        # ω̂ = C_w χ̂ one sample at a time, as the message has always been computed
        values.update(z_hat=z[:, :self._n], chi_hat=z[:, self._n:],
                      omega_hat=np.array([self._Cw @ chi for chi in z[:, self._n:]]))
        return values

    def _messages(self, topics, ks, values):
        """(the topics' writers, each sample's messages on them) for samples ``ks``; ``topics``
        is :data:`_SAMPLE_FIELDS` or :data:`_TELEMETRY_FIELDS`, ``values`` value name -> one
        row per sample. Its template is made from the first block's widths."""
        rows = {key: np.reshape(v, (len(ks), -1)) for key, v in values.items()}
        first = next(iter(topics))
        if first not in self._templates:
            self._templates[first] = (
                _template({topic: [(name, kind, rows[key].shape[1]) for name, key, kind in fields]
                           for topic, fields in topics.items()}),
                [self._channels[topic].base.log for topic in topics])  # bytes: no wrapper
        template, writers = self._templates[first]
        t = np.asarray(self._log["t"])[ks]
        return writers, template.format({topic: [ks, t] + [rows[key] for _, key, _ in fields]
                                         for topic, fields in topics.items()})

    def on_close(self, result):
        try:
            self._close(result)
        finally:
            self._interrupt.uninstall()
        self._interrupt.release()

    # -- extra topics (e.g. etpc.realtime's wall-clock packet times) -----------------------
    def add_topics(self, schemas):
        """Register more topics ``{topic: JSON schema with a "title"}``; call before
        ``on_start``."""
        if self._writer is not None:
            raise RuntimeError("McapRecorder.add_topics: the recording has already started")
        self._extra.update(schemas)

    def write(self, topic, log_time_ns, msg):
        """Write one message on a topic of :meth:`add_topics` (between start and close),
        after the messages of the samples recorded so far."""
        self._flush()
        self._emit(topic, int(log_time_ns), _clean(msg))

    # -- internals ----------------------------------------------------------------------
    def _close(self, result):
        if self._writer is None:
            self._open()
        if self._telemetry is None:  # a run stopped inside a chunk ran past the last sample
            for k in range(self._next, result.summary["steps"]):  # seen: record those too
                self.on_sample(k, result.log)
        self._flush()
        ns = _ns(self._t_last)
        for topic, pending in self._pending.items():
            for pkt in pending:
                self._emit(topic, ns, self._packet_message(pkt, in_flight=True))
            pending.clear()
        summary = dict(result.summary)
        planned = self._planned if self._planned is not None else summary["steps"]
        summary.update(variant=self.kind, planned_steps=planned,
                       interrupted=summary["steps"] < planned and result.stop_reason is None)
        self._emit("/run/summary", ns, _clean(summary))
        self._writer.close()
        self._file.close()
        self._part.commit()

    def _open(self):
        import foxglove
        from foxglove.channels import FrameTransformsChannel, SceneUpdateChannel

        from .outputs import AtomicFile
        self._part = AtomicFile(self.path)
        self._file = open(self._part.tmp, "wb")
        # a context of its own: the SDK's default context is process-wide, and two recorders
        # (or a recorder and a live server) must not share channels
        self._context = ctx = foxglove.Context()
        self._writer = foxglove.open_mcap(self._file, context=ctx)
        topics = [t for t in SCHEMAS if self._telemetry is not None or t not in _TELEMETRY_FIELDS]
        for topic in topics + list(self._extra):
            schema = SCHEMAS.get(topic) or self._extra[topic]
            self._channels[topic] = foxglove.Channel(topic, schema=schema,
                                                     message_encoding="json", context=ctx)
        if self._scene3d is not None:
            from .scene3d import TransformBuilder, scene_update
            self._tf = (FrameTransformsChannel("/tf", context=ctx),
                        TransformBuilder(self._scene3d.frames))
            SceneUpdateChannel("/scene", context=ctx).log(scene_update(self._scene3d),
                                                          log_time=0)
        scn = self.scenario
        self._writer.write_metadata("scenario", {"name": str(scn.get("name")),
                                                 "toml": toml_dumps(scn)})
        self._writer.write_metadata("run", {
            "variant": self.kind, "seed": str(scn["run"]["seed"]),
            "Ts": repr(float(scn["plant"]["Ts"])),
            "planned_steps": str(self._planned) if self._planned is not None else ""})
        self._writer.write_metadata("versions", package_versions())

    def _emit(self, topic, ns, msg):
        self._channels[topic].base.log(_encode(msg).encode(), ns)

    def _packets(self, k, ns):
        """Emit every packet sent by k whose fate is known at k: lost when sent, or arrived
        by k."""
        for topic, link in self._links.items():
            pending, packets, seen = self._pending[topic], link.packets, self._seen[topic]
            while seen < len(packets) and packets[seen].timestamp <= k:
                pending.append(packets[seen])
                seen += 1
            self._seen[topic] = seen
            if not pending:
                continue
            waiting = []
            for pkt in pending:
                if pkt.lost or pkt.arrival <= k:
                    self._emit(topic, ns, self._packet_message(pkt))
                else:
                    waiting.append(pkt)
            self._pending[topic] = waiting

    def _packet_message(self, pkt, in_flight=False):
        arrived = not pkt.lost and not in_flight
        return {"timestamp": int(pkt.timestamp), "send_step": int(pkt.timestamp),
                "send_time": pkt.timestamp * self._Ts,
                "arrival_step": int(pkt.arrival) if arrived else None,
                "lost": bool(pkt.lost), "in_flight": bool(in_flight),
                "discarded": bool(pkt.discarded),
                "transmission_delay": int(pkt.arrival - pkt.timestamp) if arrived else None,
                "delay_at_receiver": (int(pkt.delay_at_receiver) if arrived else None)}


@dataclass
class Recording:
    """What :func:`read_recording` returns.

    Attributes
    ----------
    path : Path
    metadata : dict
        Metadata record name -> {key: value} (``scenario``, ``run``, ``versions``).
    messages : dict
        Topic -> list of messages in log-time order: decoded JSON, or the encoded bytes of
        the other encodings (protobuf ``/tf`` and ``/scene``).
    schemas : dict
        Topic -> (schema encoding, decoded JSON schema, or the schema's bytes: for
        ``protobuf``, a ``FileDescriptorSet``).
    """

    path: Path
    metadata: dict
    messages: dict
    schemas: dict

    @property
    def summary(self):
        """The ``/run/summary`` message (the last one, should there be several)."""
        msgs = self.messages.get("/run/summary")
        return msgs[-1] if msgs else None

    @property
    def variant(self):
        return self.metadata.get("run", {}).get("variant", self.path.stem)

    @property
    def scenario_table(self):
        """The recorded scenario as parsed from its TOML, not validated."""
        import tomllib
        return tomllib.loads(self.metadata.get("scenario", {}).get("toml", ""))

    @property
    def scenario(self):
        """The recorded scenario, validated again (needs the packages whose sections it has)."""
        from etpc.scenario import load_raw
        return load_raw(self.scenario_table,
                        default_name=self.metadata.get("scenario", {}).get("name"))

    def trace(self, label=None):
        """The :class:`etpc.io.figures.Trace` of this run (for plotting)."""
        from .figures import Trace
        m = self.messages

        def col(topic, key):
            return np.array([[np.nan if v is None else v for v in msg[key]]
                             for msg in m.get(topic, [])], dtype=float)

        t = np.array([msg["t"] for msg in m.get("/plant/output", [])], dtype=float)
        return Trace(label or self.variant, t, col("/reference", "r"),
                     col("/plant/output", "y_s"), col("/actuator/applied", "u"),
                     np.array([p["send_time"] for p in m.get("/network/sc", [])]),
                     np.array([p["send_time"] for p in m.get("/network/ca", [])]))


def read_recording(path, topics=None):
    """Read an MCAP file written by :class:`McapRecorder`.

    Parameters
    ----------
    path : str or Path
    topics : sequence of str, optional
        Only these topics (default: all).

    Returns
    -------
    Recording

    Raises
    ------
    ValueError
        When the file is not a readable MCAP file (the message names it).
    """
    from mcap.reader import make_reader
    path = Path(path)
    messages, schemas = {}, {}
    try:
        with open(path, "rb") as fh:
            reader = make_reader(fh)
            meta = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
            for schema, channel, message in reader.iter_messages(topics=topics):
                if channel.topic not in schemas:
                    schemas[channel.topic] = (
                        schema.encoding if schema else "",
                        None if not (schema and schema.data) else json.loads(schema.data)
                        if schema.encoding == "jsonschema" else schema.data)
                messages.setdefault(channel.topic, []).append(
                    json.loads(message.data) if channel.message_encoding == "json"
                    else message.data)
    except OSError as exc:
        raise ValueError(f"{path}: cannot read ({exc.strerror or exc})") from None
    except Exception as exc:  # the mcap reader raises several types for a damaged file
        raise ValueError(f"{path}: not a readable MCAP file ({type(exc).__name__}: {exc})") \
            from None
    return Recording(path, meta, messages, schemas)
