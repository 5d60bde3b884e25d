"""Watching the simulator live: the rig-floor dashboard and the Foxglove bridge.

A layer of its own, beside bags and analysis: a *client* of a running ``sim_node`` (it
subscribes to its topics and sends commands through its own input topics, services and
parameters) or of a recording, never a second simulator. ``units``, ``series``, ``rigstate``
and ``playback`` are pure (no web library); ``live`` and ``foxglove_bridge`` use rclpy; ``app``
and ``server`` need Bokeh, ``foxglove_bridge`` foxglove-sdk: the ``[view]`` extra. The node and
every other command run without it (``cli`` imports those libraries only when its commands run).
"""
