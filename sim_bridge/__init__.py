"""The world: airship dynamics, wind and turbulence, ground targets, and the world stepper.

Nothing here imports from ``autopilot``, ``swarm`` or ``gcs_scripts``: the world knows airships only
through actuator commands going in and sensor readings coming out.
"""
