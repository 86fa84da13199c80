<mujoco model="samara model-8lb scene">
  <!-- model-8lb.xml is the model (bodies, cords, options); this scene adds a sky, the ground
       (z = 0), a light and a camera that follow the vehicle, and the keyframe "lunar": steady
       lunar rotation (samara steady model-8lb, method mujoco), the centerbody's c.m. 600 m up
       (a drop's release height) -->
  <include file="model-8lb.xml"/>

  <visual>
    <headlight ambient="0.3 0.3 0.3" diffuse="0.5 0.5 0.5" specular="0.1 0.1 0.1"/>
  </visual>

  <asset>
    <texture name="sky" type="skybox" builtin="gradient" rgb1="0.35 0.55 0.85" rgb2="0.85 0.9 0.97" width="512" height="3072"/>
    <texture name="ground" type="2d" builtin="checker" rgb1="0.36 0.45 0.3" rgb2="0.3 0.38 0.25" width="300" height="300"/>
    <material name="ground" texture="ground" texuniform="true" texrepeat="10 10"/>
  </asset>

  <worldbody>
    <geom name="ground" type="plane" size="0 0 1" material="ground" contype="0" conaffinity="0" group="0"/>
    <light name="chase_light" mode="trackcom" pos="-0.000628155 0.00785193 2.54113" dir="0 0 -1" cutoff="45" diffuse="0.6 0.6 0.6" specular="0.2 0.2 0.2"/>
    <camera name="chase" mode="trackcom" pos="-0.000628155 -0.944648 0.477381" xyaxes="1 0 0 0 0.447214 0.894427"/>
  </worldbody>

  <keyframe>
    <key name="lunar" qpos="0.0 0.0 600.0 0.04178501523417443 0.005716068041799334 -0.1354142072578596 0.98989107054299 -0.0006261298856684513 -0.32859466876356036 600.0418595850618 -0.42554857817031727 -0.5064726431532409 0.4235043736470854 0.6189005694426054" qvel="-0.7664033280246118 0.0018848594891129238 -28.57225482662895 2.141307558517794 -25.318697901640753 91.13350554493628 30.321739261877234 -0.057352909762298496 -28.57225482662895 -25.210475086108154 90.37766960807994 12.13450767642053"/>
  </keyframe>
</mujoco>
