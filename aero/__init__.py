"""Full-scale numerical substructure: NREL 5 MW BEM rotor, baseline controller, turbulent wind.

Pure numerics (numpy/scipy); knows nothing of MuJoCo or Froude scaling. Everything here is full scale, SI.
"""
