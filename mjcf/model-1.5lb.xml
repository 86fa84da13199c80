<mujoco model="samara model-1.5lb">
  <compiler angle="radian" inertiafromgeom="false"/>

  <option timestep="0.0002" gravity="0 0 -9.80664" integrator="RK4">
    <flag contact="disable"/>
  </option>

  <size nuserdata="1175"/>

  <statistic extent="0.42418" center="0 0.106045 0"/>

  <worldbody>
    <light name="sun" pos="0 0 5" diffuse="0.5 0.5 0.5" specular="0.1 0.1 0.1"/>
    <body name="centerbody">
      <inertial pos="0 0 0" mass="0.698532" diaginertia="0.000453591 0.000453591 0.000468223"/>
      <joint name="centerbody_free" type="free"/>
      <geom name="centerbody_cylinder" size="0.03175 0.033655" type="cylinder" contype="0" conaffinity="0" group="1" rgba="0.55 0.58 0.62 1" mass="0"/>
      <site name="root_le" size="0.001016" pos="-0.0254 0.03175 0.033655" rgba="0.9 0.1 0.1 1"/>
      <site name="root_te" size="0.001016" pos="0.0254 0.03175 0.033655" rgba="0.9 0.1 0.1 1"/>
    </body>
    <body name="tip" pos="-0.0127 0.21209 0.033655" quat="0.5 0.5 0.5 0.5">
      <inertial pos="0 0 0" mass="0.0340194" diaginertia="1.6461e-05 1.6461e-05 1.6461e-08"/>
      <joint name="tip_free" type="free"/>
      <geom name="tip_rod" size="0.001524 0.0254" pos="0 0 0.0127" quat="0 1 0 0" type="capsule" contype="0" conaffinity="0" group="1" rgba="0.85 0.45 0.15 1" mass="0"/>
      <site name="tip_le" size="0.001016" pos="0 0 -0.0127" rgba="0.9 0.1 0.1 1"/>
      <site name="tip_te" size="0.001016" pos="0 0 0.0381" rgba="0.9 0.1 0.1 1"/>
    </body>
  </worldbody>

  <deformable>
    <skin name="wing" group="1" rgba="0.92 0.78 0.35 0.85" vertex="-0.0254 0.03175 0.033655 0.0254 0.03175 0.033655 0.0254 0.21209 0.033655 -0.0254 0.21209 0.033655" face="0 1 2 0 2 3">
      <bone body="centerbody" bindpos="0 0 0" bindquat="1 0 0 0" vertid="0 1" vertweight="1 1"/>
      <bone body="tip" bindpos="-0.0127 0.21209 0.033655" bindquat="0.5 0.5 0.5 0.5" vertid="2 3" vertweight="1 1"/>
    </skin>
  </deformable>

  <tendon>
    <spatial name="cord_leading_edge" limited="false" width="0.000508" stiffness="145939" damping="2.81844" rgba="0.15 0.45 0.95 1" springlength="0 0.18034">
      <site site="root_le"/>
      <site site="tip_le"/>
    </spatial>
    <spatial name="cord_trailing_edge" limited="false" width="0.000508" stiffness="145939" damping="2.81844" rgba="0.95 0.55 0.1 1" springlength="0 0.18034">
      <site site="root_te"/>
      <site site="tip_te"/>
    </spatial>
    <spatial name="cord_diagonal_le_te" limited="false" width="0.000508" stiffness="145939" damping="2.81844" rgba="0.3 0.75 0.35 1" springlength="0 0.187358">
      <site site="root_le"/>
      <site site="tip_te"/>
    </spatial>
    <spatial name="cord_diagonal_te_le" limited="false" width="0.000508" stiffness="145939" damping="2.81844" rgba="0.85 0.2 0.2 1" springlength="0 0.187358">
      <site site="root_te"/>
      <site site="tip_le"/>
    </spatial>
  </tendon>
</mujoco>
