"""The world: airship dynamics, wind and turbulence, ground targets, and the world stepper.

Nothing here imports from ``autopilot``, ``swarm`` or ``gcs_scripts``: the world knows airships only
through actuator commands going in and sensor readings coming out. Nor does anything here import
Zenoh or pymavlink: the world server is handed an open session by its caller, and the mesh's
configuration lives with the swarm (``swarm/mesh_config.py``). tests/unit/test_layering.py holds
both rules. docs/architecture.md draws the packages and the processes.
"""
