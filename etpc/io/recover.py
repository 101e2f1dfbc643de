"""``etpc recover``: a valid MCAP file from the ``.part`` file a killed recording left.

A recording killed outright (SIGKILL, a power cut) cannot finalise: its ``NAME.RANDOM.part``
file has no summary section and may end inside a chunk, so ``mcap``'s indexed reader (and
``etpc report``) refuse it. :func:`recover` reads it sequentially with ``mcap``'s stream
reader, keeps every schema, channel, metadata record and message of every complete chunk
(the CRC of each is checked; the torn tail is dropped), and writes them, through
:mod:`etpc.io.outputs`, to a finalised MCAP file with one more metadata record,
``recovery``: ``interrupted = "true"``, the source file and the count of messages kept.

Such a file has no ``/run/summary`` message (the run never closed): :func:`recorded_summary`
computes it from the samples the file holds, through the same accumulators and link rules as
every run's summary (:func:`etpc.simulate.result_of_log`), for ``etpc report``.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from .recording import Recording

__all__ = ["recover", "recovered_name", "recorded_summary", "register", "cmd_recover"]

#: Log entry -> (topic, field) of the recording: what :func:`etpc.simulate.result_of_log`
#: reads to compute a summary.
_LOG_FIELDS = {"y_s": ("/plant/output", "y_s"), "r": ("/reference", "r"),
               "y": ("/sensor/measurement", "y"), "sc_sent": ("/sensor/measurement", "sent"),
               "u": ("/controller/command", "u"), "ca_sent": ("/controller/command", "fired")}


def recovered_name(part: str | Path) -> Path:
    """The file a ``.part`` file was meant to become: ``run.mcap.k2j9x1.part`` -> ``run.mcap``.

    Examples
    --------
    >>> str(recovered_name("out/run.mcap.k2j9x1.part")), str(recovered_name("x.part"))
    ('out/run.mcap', 'x.mcap')
    """
    part = Path(part)
    name = re.sub(r"\.[^.]+\.part$", "", part.name)
    if name == part.name:
        name = re.sub(r"\.part$", "", name)
    if not name.endswith(".mcap"):
        name += ".mcap"
    return part.with_name(name)


def recover(part: str | Path, out: str | Path) -> dict:
    """Copy every complete record of the MCAP stream in ``part`` into a valid file ``out``.

    Parameters
    ----------
    part : str or Path
        The unfinished recording.
    out : str or Path
        The file to write (atomically).

    Returns
    -------
    dict
        ``messages`` kept, ``channels``, ``complete`` (the source ended cleanly) and ``stop``
        (why reading stopped: the reader's error, or "").

    Raises
    ------
    ValueError
        When ``part`` is not an MCAP stream at all (the message names it).
    """
    from mcap.records import Channel, Message, Metadata, Schema
    from mcap.stream_reader import StreamReader
    from mcap.writer import Writer

    from .outputs import AtomicFile
    part, out = Path(part), Path(out)
    counts: dict[str, Any] = {"messages": 0, "channels": 0, "complete": False, "stop": ""}
    schema_ids, channel_ids = {}, {}
    target = AtomicFile(out)
    try:
        with open(part, "rb") as src, open(target.tmp, "wb") as dst:
            writer = Writer(dst)
            writer.start(profile="", library="etpc recover")
            try:
                for record in StreamReader(src, validate_crcs=True).records:
                    if isinstance(record, Schema):
                        schema_ids[record.id] = writer.register_schema(
                            record.name, record.encoding, record.data)
                    elif isinstance(record, Channel):
                        channel_ids[record.id] = writer.register_channel(
                            record.topic, record.message_encoding,
                            schema_ids.get(record.schema_id, 0), dict(record.metadata))
                        counts["channels"] += 1
                    elif isinstance(record, Message) and record.channel_id in channel_ids:
                        writer.add_message(channel_ids[record.channel_id], record.log_time,
                                           record.data, record.publish_time, record.sequence)
                        counts["messages"] += 1
                    elif isinstance(record, Metadata):
                        writer.add_metadata(record.name, dict(record.metadata))
                counts["complete"] = True
            except Exception as exc:  # the torn tail: EndOfFile, a bad CRC, a short record
                if not counts["channels"] and not schema_ids:
                    raise ValueError(f"{part}: not an MCAP recording ({type(exc).__name__}: "
                                     f"{exc})") from None
                counts["stop"] = f"{type(exc).__name__}: {exc}".strip().rstrip(":")
            writer.add_metadata("recovery", {"interrupted": "true", "source": part.name,
                                             "messages": str(counts["messages"]),
                                             "complete": str(counts["complete"]).lower()})
            writer.finish()
        target.commit()
    except BaseException:
        target.discard()
        raise
    return counts


def _complete_samples(messages: dict) -> int:
    """How many samples, from k = 0, every topic of :data:`_LOG_FIELDS` holds (a file cut
    inside a sample has some of its topics only)."""
    topics = {topic for topic, _ in _LOG_FIELDS.values()}
    steps = min(len(messages.get(topic, ())) for topic in topics)
    for k in range(steps):
        if any(messages[topic][k].get("k") != k for topic in topics):
            return k
    return steps


def _kind_of(variant: str, kinds: list) -> str | None:
    """The controller kind of a run labelled ``variant``: the kind itself, ``LABEL/KIND`` (a
    variant of several kinds) or ``LABEL`` (of one kind); None when it names none.

    Examples
    --------
    >>> _kind_of("nocomp", ["proposed", "nocomp"]), _kind_of("su=0.1/nocomp", ["nocomp"])
    ('nocomp', 'nocomp')
    >>> _kind_of("su=0.1", ["proposed"]), _kind_of("su=0.1", ["proposed", "nocomp"])
    ('proposed', None)
    """
    for kind in (variant, variant.rpartition("/")[2]):
        if kind in kinds:
            return kind
    return kinds[0] if len(kinds) == 1 else None


def recorded_summary(rec: Recording) -> dict:
    """The summary of the samples that a recording without ``/run/summary`` holds.

    The run is rebuilt from the recording's own scenario and variant (controller, links of
    the same seeds) and fed the recorded samples: the figures are the ones its summary would
    have shown, had it closed after its last recorded sample.

    Parameters
    ----------
    rec : etpc.io.recording.Recording
        A recovered recording (:func:`recover`).

    Returns
    -------
    dict
        The fields of ``etpc simulate --json`` for one run, with ``variant``,
        ``planned_steps``, ``interrupted = True`` and ``interrupted_at``: the time of the last
        recorded sample (s).

    Raises
    ------
    ValueError
        The recording has no scenario, one that cannot be rebuilt, or no complete sample.
    """
    from etpc.runner import build_run
    from etpc.simulate import result_of_log
    if "scenario" not in rec.metadata:
        raise ValueError(f"{rec.path}: no /run/summary message and no scenario; not a "
                         "recording of an etpc run")
    try:
        scn = rec.scenario
    except ValueError as exc:
        raise ValueError(f"{rec.path}: no /run/summary message, and its scenario cannot be "
                         f"rebuilt to compute one ({exc})") from None
    kind = _kind_of(rec.variant, scn["controller"]["kind"])
    if kind is None:
        raise ValueError(f"{rec.path}: no /run/summary message, and its run {rec.variant!r} "
                         "names none of its scenario's controller kinds")
    steps = _complete_samples(rec.messages)
    if not steps:
        raise ValueError(f"{rec.path}: no complete sample recorded; nothing to report")
    log = {"k": np.arange(steps)}
    for key, (topic, field) in _LOG_FIELDS.items():
        values = [msg[field] for msg in rec.messages[topic][:steps]]
        log[key] = (np.array(values, dtype=bool) if key.endswith("_sent") else
                    np.array([[np.nan if v is None else v for v in row] for row in values],
                             dtype=float))
    parts = build_run(scn, kind)
    result = result_of_log(kind, log, parts.sc_link, parts.ca_link, parts.controller, None)
    planned = rec.metadata.get("run", {}).get("planned_steps", "")
    return dict(result.summary, variant=kind,
                planned_steps=int(planned) if planned.isdigit() else None,
                interrupted=True,
                interrupted_at=float(rec.messages["/plant/output"][steps - 1]["t"]))


def register(subparsers: Any) -> None:
    """Add ``etpc recover`` to the ``etpc`` console script."""
    p = subparsers.add_parser(
        "recover", help="rebuild a valid MCAP file from the .part file of a killed recording",
        description="Read FILE.part (left by a recording killed with SIGKILL) with mcap's "
        "stream reader and write every complete chunk to a finalised MCAP file whose "
        "metadata 'recovery' says interrupted = true.")
    p.add_argument("part", metavar="FILE.part", help="the unfinished recording")
    p.add_argument("--out", metavar="PATH.mcap",
                   help="file to write (default: FILE.part's name without .RANDOM.part)")
    p.set_defaults(func=cmd_recover)


def cmd_recover(args: Any) -> None:
    from etpc.cli import CliError

    from .outputs import OutputError, check_output_file
    part = Path(args.part)
    if not part.is_file():
        raise CliError(f"FILE.part: no file {args.part!r}")
    out = Path(args.out) if args.out else recovered_name(part)
    try:
        check_output_file(out, "--out", (".mcap",))
    except OutputError as exc:
        raise CliError(str(exc)) from None
    if out.exists() and not args.out:
        raise CliError(f"--out: {str(out)!r} exists; name the recovered file with --out")
    try:
        counts = recover(part, out)
    except (ValueError, OSError) as exc:
        raise CliError(str(exc)) from None
    tail = "the file was complete" if counts["complete"] else f"stopped at {counts['stop']}"
    print(f"recovered {counts['messages']} messages on {counts['channels']} channels ({tail})")
