<mujoco model="samara model-17lb scene">
  <!-- model-17lb.xml is the model (bodies, cords, options); this scene adds a sky, the ground
       (z = 0), a light and a camera that follow the vehicle, and the keyframe "lunar": steady
       lunar rotation (samara steady model-17lb, method mujoco), the centerbody's c.m. 600 m up
       (a drop's release height) -->
  <include file="model-17lb.xml"/>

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
    <light name="chase_light" mode="trackcom" pos="-0.000241426 0.00424758 3.43267" dir="0 0 -1" cutoff="45" diffuse="0.6 0.6 0.6" specular="0.2 0.2 0.2"/>
    <camera name="chase" mode="trackcom" pos="-0.000241426 -1.28277 0.644129" xyaxes="1 0 0 0 0.447214 0.894427"/>
  </worldbody>

  <keyframe>
    <key name="lunar" qpos="0.0 0.0 600.0 0.023320824737924458 0.00364657137463489 -0.15444518664281148 0.9877193558767692 0.004647940751814291 -0.44529972143263097 600.0638988847139 -0.4272096196858909 -0.5114072338205174 0.3989943034343381 0.6298873930083301" qvel="-0.5095257771276923 -0.004789459221721617 -34.787025942899135 1.6766032770588413 -35.48524444072743 110.81809179171094 51.31131557580112 0.5361051084700764 -34.787025942899135 -35.30167901687552 109.3439222600029 18.44887973051021"/>
  </keyframe>
</mujoco>
