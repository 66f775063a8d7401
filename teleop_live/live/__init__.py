"""The live server: the simulation paced to the wall clock, streaming over Zenoh.

- :mod:`~teleop_live.live.bus`: Zenoh configurations (embedded default, router, test peers);
- :mod:`~teleop_live.live.config`: :class:`ServerConfig`, the server's validated settings;
- :mod:`~teleop_live.wire.messages`: pure builders of the state and info messages;
- :mod:`~teleop_live.core.pacer`: wall-clock pacing with bounded catch-up;
- :mod:`~teleop_live.live.server`: :class:`SimServer`, the one live loop (its thread) and its
  Zenoh side;
- :mod:`~teleop_live.live.transport`: what the loop takes: a role (both arms, master, slave)
  and a transport (:class:`InProcess`; a split node's is :mod:`teleop_live.nodes.link`);
- :mod:`~teleop_live.live.processes`: the processes ``serve`` starts (sim, listener, dashboard);
- :mod:`~teleop_live.live.children`: the child processes of ``serve`` (start, wait, stop);
- :mod:`~teleop_live.live.launch`: ``serve``, the sim and dashboard processes;
- :mod:`~teleop_live.nodes.launch`: ``serve --split``, the router and the two nodes;
- :mod:`~teleop_live.bench.live`: ``bench live``, the figures of docs/benchmarks.md.

The simulation side never imports the dashboard; the two share only :mod:`teleop_live.wire.schema`.
"""
