"""Delay compensators for force-controlled hybrid tests: pure discrete-time numerics (numpy only).

A lab can call these from its own loop; nothing here knows MuJoCo, aerodynamics or scaling.
"""
