"""``etpc node plant|controller|shim SCENARIO``: one node of a real-time run.

``etpc node ROLE SCENARIO [--set KEY=VALUE]... [--listen HOST:PORT] [--peer HOST:PORT]
[--key FILE] [--speed F] [--watchdog S] [--plant NAME] [--report PATH.npz]``

* ``plant``: ``--peer`` is the shim (or the controller, without a shim); ``--plant`` names
  the plant of the ``etpc.plants`` entry points (``testbed``: the MuJoCo Hover, the default
  when installed) or ``linear`` (the scenario's model (1)).
* ``controller``: ``--peer`` is the shim (or the plant).
* ``shim``: ``--peer`` twice, the plant's address then the controller's.

Every node binds 127.0.0.1 (an ephemeral port) unless ``--listen`` says otherwise; an address
beyond loopback needs ``--key``. ``etpc testbed SCENARIO --realtime`` starts all three.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from etpc.cli import CliError, parse_overrides

__all__ = ["register", "cmd_node", "ROLES", "single_kind"]

ROLES = ("plant", "controller", "shim")


def register(subparsers) -> None:
    """Add ``node`` to the ``etpc`` parser."""
    p = subparsers.add_parser("node", help="run one node of a real-time run over UDP "
                              "(plant, controller or shim)",
                              description="Run one node of a real-time experiment: the plant "
                              "(sample clock, sensor, actuator), the controller, or the shim "
                              "that applies the scenario's delays and losses.")
    p.add_argument("role", choices=ROLES)
    p.add_argument("scenario", metavar="SCENARIO", help="built-in name or TOML path")
    p.add_argument("--set", dest="overrides", action="append", default=[],
                   metavar="KEY=VALUE", help="override a scenario key by its dotted name")
    p.add_argument("--listen", metavar="HOST:PORT", help="bind address (default 127.0.0.1:0)")
    p.add_argument("--peer", metavar="HOST:PORT", action="append", default=[],
                   help="where to send (shim: plant then controller)")
    p.add_argument("--key", metavar="FILE", help="shared HMAC-SHA256 key (needed beyond "
                   "loopback)")
    p.add_argument("--speed", type=float, default=1.0, help="run F times faster than real time")
    p.add_argument("--watchdog", type=float, default=0.1, metavar="S",
                   help="plant: silence (s) after which zero roll command is applied")
    p.add_argument("--plant", default=None, metavar="NAME",
                   help="plant: an etpc.plants entry point, or linear (default: testbed)")
    p.add_argument("--report", metavar="PATH.npz", help="write this node's logs and counters")
    p.add_argument("--timeout", type=float, default=20.0, metavar="S",
                   help="give up when the handshake has not happened after S seconds")
    p.add_argument("--rt-priority", type=int, default=0, metavar="N",
                   help="run under SCHED_FIFO at priority N (1-99) when permitted; 0: no")
    p.add_argument("--drop-all", action="store_true",
                   help="shim: drop every packet of the run (fault injection)")
    p.add_argument("--fd", type=int, default=None, help=argparse.SUPPRESS)
    p.set_defaults(func=cmd_node)


def single_kind(scn) -> str:
    """The one controller kind of a real-time run."""
    kinds = scn["controller"]["kind"]
    if len(kinds) != 1:
        raise CliError(f"controller.kind: a real-time run has one kind, got {', '.join(kinds)} "
                       "(use --set controller.kind=KIND)")
    return kinds[0]


def _plant_factory(name):
    from etpc import plugins
    if name == "linear":
        return None
    factory = plugins.named("etpc.plants", name or "testbed")
    if factory is None:
        raise CliError(f"--plant: no plant {name or 'testbed'!r} installed (etpc.plants entry "
                       "points; linear is built in)")
    return factory


def cmd_node(args) -> None:
    from etpc.runner import build_run
    from etpc.scenario import ScenarioError, load_scenario

    from .node import NodeConfig
    from .packets import load_key
    from .transport import NodeError, check_exposure, open_socket, parse_address
    if not args.speed > 0 or args.speed > 1000:
        raise CliError(f"--speed: expected a number in (0, 1000], got {args.speed:g}")
    if not 0 <= args.rt_priority <= 99:
        raise CliError(f"--rt-priority: expected 0..99, got {args.rt_priority}")
    if not args.timeout > 0:
        raise CliError(f"--timeout: expected a number of seconds > 0, got {args.timeout:g}")
    wanted = 2 if args.role == "shim" else 1
    if len(args.peer) != wanted:
        raise CliError(f"--peer: the {args.role} node takes {wanted} (got {len(args.peer)})"
                       + ("; plant first, then controller" if wanted == 2 else ""))
    try:
        scn = load_scenario(args.scenario, parse_overrides(args.overrides))
        kind = single_kind(scn)
        parts = build_run(scn, kind)
        factory = _plant_factory(args.plant) if args.role == "plant" else None
        key = load_key(args.key) if args.key else None
        listen = parse_address(args.listen, "--listen") if args.listen else None
        peers = [parse_address(p, "--peer") for p in args.peer]
        exposed = [("--peer", p) for p in peers]
        if listen is not None:
            exposed.append(("--listen", listen))
        check_exposure(exposed, key)
        if args.role == "plant":
            from .plant_node import watchdog_samples
            watchdog_samples(args.watchdog, parts.plant.Ts)
            plant_sim = _linear(parts) if factory is None else factory(scn)
        sock = open_socket(listen, args.fd)
    except (ScenarioError, NodeError, ValueError) as exc:
        raise CliError(str(exc)) from None
    from .node import no_gc_pauses, realtime_priority, warm_up
    warm_up(parts, plant_sim if args.role == "plant" else None)
    cfg = NodeConfig(sock, peers, key, args.speed, Path(args.report) if args.report else None,
                     args.timeout, {"scheduler": realtime_priority(args.rt_priority)})
    from .controller_node import run_controller_node
    from .plant_node import run_plant_node
    from .shim import run_shim
    try:
        with no_gc_pauses():
            if args.role == "plant":
                meta = run_plant_node(parts, plant_sim, cfg, args.watchdog)
            elif args.role == "controller":
                meta = run_controller_node(parts, cfg)
            else:
                meta = run_shim(parts, cfg, args.drop_all)
    except NodeError as exc:
        raise CliError(str(exc)) from None
    finally:
        sock.close()
    print(f"etpc node {args.role}: done ({meta.get('steps', '-')} samples; "
          f"{meta.get('stop_reason') or 'ran to the end'})", file=sys.stderr)


def _linear(parts):
    from etpc.simulate import LinearPlant
    return LinearPlant(parts.plant, parts.x0)
