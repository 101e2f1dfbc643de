"""Real-time runs: plant, controller and impairment shim as separate processes over UDP.

Modules
-------
packets          the versioned datagram layout (docs/realtime.md) and the receivers' checks
transport        sockets, addresses and the sample clock
node             what the nodes share (configuration, stop flag, reports, phases)
plant_node       sample clock, sensor trigger (19), actuator and watchdog around a plant
controller_node  :class:`etpc.controller.ETPController` on the plant's grid
shim             the scenario's delay and loss models between them
experiment       ``etpc testbed --realtime``: the three nodes as child processes, the trace
                 scenario of the run and its exact offline replay
cli              ``etpc node plant|controller|shim``
"""

__all__ = []
