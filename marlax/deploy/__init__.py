"""Deployment: export, the runtime without JAX, tracker, arena, drivers, robot loop and agents.

Nothing here is imported by the rest of marlax (the CLI excepted); the robot side never imports JAX.
"""
