"""Fuzzing ``etpc simulate``: scenario files and ``--set`` values built from the real schema.

Hypothesis starts from a valid scenario (``example1``) and mutates it along
:data:`etpc.scenario.SCHEMA`: every key may get a value of the wrong type, an extreme number
(huge integers, ±inf, NaN, 1e308, subnormals), a huge or deeply nested array, an unknown key, a
text in another encoding or plain bytes; ``--set`` gets the same values as TOML text, with
unknown and malformed keys. Every outcome must be exit 0, or exit 2 with exactly one line on
stderr; never a traceback. Accepted runs are held to ``run.max_wall_time = 5`` so that the
budget estimator, not the example count, bounds the time.

The commands run in one worker process (started once, so an example costs a call, not an
interpreter start) whose address space is capped with ``RLIMIT_AS`` and whose every example
has an alarm: a leak or a hang fails the example instead of the machine.

``ETPC_FUZZ_EXAMPLES=2000`` runs the long campaign documented in docs/reliability.md.
"""

import json
import os
import tomllib

import pytest
import tomli_w
from _cli_worker import start
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from etpc.scenario import SCHEMA, Field, find_scenario

EXAMPLES = int(os.environ.get("ETPC_FUZZ_EXAMPLES", "120"))
MEMORY = 2 << 30     # bytes of address space of the worker
ALARM = 60           # s per example: a hang fails it


@pytest.fixture(scope="module")
def worker():
    run, stop = start(MEMORY, ALARM)
    yield run
    stop()


BASE = tomllib.loads(find_scenario("example1").read_text())
LIMITED = ("run.max_memory", "run.max_wall_time")   # the fuzz never lifts its own bounds


def _keys(spec=SCHEMA, prefix=""):
    for key, sub in spec.items():
        if isinstance(sub, dict):
            yield from _keys(sub, f"{prefix}{key}.")
        elif isinstance(sub, Field) and f"{prefix}{key}" not in LIMITED:
            yield f"{prefix}{key}"


KEYS = sorted(_keys())

numbers = st.one_of(
    st.integers(-10, 10), st.integers(-(10 ** 400), 10 ** 400),
    st.sampled_from([0, 1, 2, 3000, 10 ** 9, 2 ** 63, -(2 ** 63) - 1]),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([1e-9, 1e-300, 5e-324, 1e308, 1e12, 1e6, -0.0]))
scalars = st.one_of(numbers, st.booleans(), st.text(max_size=20),
                    st.sampled_from(["auto", "none", "proposed", "uniform", "deg"]))
values = st.recursive(scalars, lambda inner: st.one_of(
    st.lists(inner, max_size=4),
    st.dictionaries(st.sampled_from(["kind", "low", "high", "hold", "value", "p", "x"]),
                    inner, max_size=4)), max_leaves=12)


# values a schema key may well accept: the runs that start must stay bounded too
plausible = st.one_of(st.integers(0, 60), st.floats(1e-3, 100.0),
                      st.sampled_from([[0, 3], [1, 17], [0, 400], [[0.0, 0.0], [2.0, 0.1]],
                                       {"kind": "uniform", "low": 1, "high": 5, "hold": 10**8},
                                       {"kind": "bernoulli", "p": 0.3}, "auto", "none"]))


def _nested(depth):
    return "[" * depth + "1" + "]" * depth


set_texts = st.one_of(
    plausible.map(json.dumps), plausible.map(json.dumps), plausible.map(json.dumps),
    values.map(lambda v: json.dumps(v, allow_nan=True)),
    st.sampled_from(["[0,3000]", "[0,100000]", "[1,1000000000]", "1e6", "1e-9", "nan", "inf",
                     "-inf", "10" * 200, '{kind="uniform", low=1, high=17, hold=100000000}',
                     "[[1e308, 1e308], [1e308, 1e308]]", "", "=", "[", "{", '"\x00"']),
    st.integers(1, 4000).map(_nested),
    st.text(max_size=30))
set_keys = st.one_of(st.sampled_from(KEYS), st.sampled_from(["", ".", "a..b", "plant",
                                                            "network", "nope.key", "run.x.y"]))


def _dotted_set(table, dotted, value):
    node = table
    *parents, last = dotted.split(".")
    for key in parents:
        if not isinstance(node.get(key), dict):
            node[key] = {}
        node = node[key]
    node[last] = value


@st.composite
def scenario_bytes(draw, gentle=False):
    """A scenario file; ``gentle``: plausible values only, valid TOML (most of them run)."""
    table = json.loads(json.dumps(BASE))
    for key in draw(st.lists(st.sampled_from(KEYS), max_size=3, unique=True)):
        _dotted_set(table, key, draw(plausible if gentle else
                                     st.one_of(plausible, plausible, plausible, values)))
    if gentle:
        return tomli_w.dumps(table).encode()
    if draw(st.integers(0, 9)) == 0:
        table[draw(st.text(min_size=1, max_size=8))] = draw(values)
    try:
        text = tomli_w.dumps(table)
    except (TypeError, ValueError):
        text = tomli_w.dumps(BASE)
    mutation = draw(st.sampled_from(["none"] * 8 + ["utf16", "latin1", "bytes", "truncate",
                                                   "nest", "huge"]))
    data = text.encode()
    if mutation == "utf16":
        data = text.encode("utf-16")
    elif mutation == "latin1":
        data = (text + "\n# é\n").encode("latin-1", "replace") + b"\xff\xfe"
    elif mutation == "bytes":
        data = draw(st.binary(max_size=200))
    elif mutation == "truncate":
        data = data[:draw(st.integers(0, len(data)))]
    elif mutation == "nest":
        data += f"\nnested = {_nested(draw(st.integers(100, 5000)))}\n".encode()
    elif mutation == "huge":
        data += f"\n[extra]\nv = {'9' * draw(st.integers(300, 5000))}\n".encode()
    return data


@settings(max_examples=EXAMPLES, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                 HealthCheck.function_scoped_fixture])
@given(st.data())
def test_every_outcome_is_a_run_or_one_line(worker, tmp_path_factory, draw):
    gentle = draw.draw(st.booleans(), "gentle")
    data = draw.draw(scenario_bytes(gentle), "scenario file")
    sets = draw.draw(st.lists(st.tuples(st.sampled_from(KEYS), plausible.map(json.dumps))
                              if gentle else st.tuples(set_keys, set_texts), max_size=3), "--set")
    folder = tmp_path_factory.mktemp("fuzz")
    (folder / "s.toml").write_bytes(data)
    argv = ["simulate", "s.toml", "--json", "--set", "run.max_wall_time=5"]
    for key, text in sets:
        argv += ["--set", f"{key}={text}"]
    res = worker(argv, folder)
    event(f"exit {res['rc']}: {res['err'].split(':')[2][:40] if res['rc'] == 2 else ''}")
    assert res["rc"] in (0, 2), res["err"][-3000:]
    if res["rc"] == 2:
        lines = res["err"].splitlines()
        assert len(lines) == 1 and lines[0].startswith("etpc: error: "), res["err"][-3000:]
