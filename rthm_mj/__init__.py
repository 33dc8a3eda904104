"""rthm-mj: virtual real-time hybrid model (RTHM) tests of a 1:90 monopile wind turbine in MuJoCo.

Sub-packages: ``rthm_mj`` (scaling, tower, loading system, hybrid loop, metrics, CLI),
``aero`` (full-scale BEM rotor, wind, controller), ``compensation`` (delay compensators),
``viz`` (rerun streaming, figures).
"""

__version__ = "0.1.0"
