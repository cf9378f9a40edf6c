"""``larkit live``: the robot driven and morphed interactively, in the browser and by an API.

Modules: :mod:`~larkit.live.engine` (the one adapter to the locomotion and morphing
tasks: one step of the current mode), :mod:`~larkit.live.loop` (the fixed-rate control
thread, readouts, recording), :mod:`~larkit.live.api` (the HTTP JSON control API) and
:mod:`~larkit.live.ui` (the viser scene and panel; imports viser). See ``docs/live.md``.
Nothing here is imported by ``import larkit``.
"""
