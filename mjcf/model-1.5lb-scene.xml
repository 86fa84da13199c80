<mujoco model="samara model-1.5lb scene">
  <!-- model-1.5lb.xml is the model (bodies, cords, options); this scene adds a sky, the ground
       (z = 0), a light and a camera that follow the vehicle, and the keyframe "lunar": steady
       lunar rotation (samara steady model-1.5lb, method mujoco), the centerbody's c.m. 600 m
       up (a drop's release height) -->
  <include file="model-1.5lb.xml"/>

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
    <light name="chase_light" mode="trackcom" pos="-0.000589783 0.00984938 1.69828" dir="0 0 -1" cutoff="45" diffuse="0.6 0.6 0.6" specular="0.2 0.2 0.2"/>
    <camera name="chase" mode="trackcom" pos="-0.000589783 -0.626421 0.319698" xyaxes="1 0 0 0 0.447214 0.894427"/>
  </worldbody>

  <keyframe>
    <key name="lunar" qpos="0.0 0.0 600.0 0.02956084446311204 0.011292965004297616 -0.35669099514682806 0.9336863281623037 0.0022670970805088505 -0.22692917836388976 600.0094352075815 -0.2867109592013063 -0.5983234481161014 0.28729582280045896 0.6908451255597982" qvel="-1.227720164754613 -0.012339981035095213 -22.977062676487986 4.9229568648966024 -77.6684525210921 86.99237531505642 25.26017189756634 0.2522827668912551 -22.977062676487986 -77.26559436114736 86.38046709321101 13.883091048024234"/>
  </keyframe>
</mujoco>
