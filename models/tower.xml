<!-- Skeleton of the 1:90 monopile-turbine tower (model scale, SI, heights above the scaled still-water level).
     rthm_mj/tower/mjcf.py loads this file and adds, from TowerParams / LoadingParams: the base flange, the
     N hinge segments, the top block, the sensors and (optionally) the actuator rod, link and motor.
     Names are those of rthm_mj/tower/names.py. -->
<mujoco model="rthm_tower_1to90">
  <!-- Inertias are given explicitly per body (hollow tube segments), never inferred from visual geoms. -->
  <compiler angle="radian" inertiafromgeom="false" autolimits="true"/>
  <!-- Euler (semi-implicit, damping implicit); the time step is set from TowerParams.dt_physics_s.
       No contacts: every geom is visual (contype = conaffinity = 0). -->
  <option timestep="0.0005" integrator="Euler" gravity="0 0 -9.81">
    <flag contact="disable"/>
  </option>
  <visual>
    <global azimuth="120" elevation="-15"/>
    <map znear="0.01"/>
  </visual>
  <default>
    <geom contype="0" conaffinity="0" group="1"/>
    <default class="tube">
      <geom type="cylinder" rgba="0.75 0.77 0.80 1"/>
    </default>
    <default class="block">
      <geom type="cylinder" rgba="0.55 0.58 0.62 1"/>
    </default>
    <default class="hardware">
      <geom rgba="0.85 0.45 0.15 1"/>
      <site rgba="0.9 0.1 0.1 1" size="0.003"/>
    </default>
  </default>
  <worldbody>
    <light name="key_light" pos="1.5 -1.5 2.5" dir="-1 1 -1.5" directional="true"/>
    <camera name="side_view" pos="2.2 -2.2 0.8" xyaxes="1 1 0 -0.15 0.15 1"/>
    <geom name="still_water_level" type="plane" size="0.5 0.5 0.01" rgba="0.2 0.4 0.7 0.4"/>
    <body name="tower_base"/>
  </worldbody>
</mujoco>
