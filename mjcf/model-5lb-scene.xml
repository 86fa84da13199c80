<mujoco model="samara model-5lb scene">
  <!-- model-5lb.xml is the model (bodies, cords, options); this scene adds a sky, the ground
       (z = 0), a light and a camera that follow the vehicle, and the keyframe "lunar": steady
       lunar rotation (samara steady model-5lb, method mujoco), the centerbody's c.m. 600 m up
       (a drop's release height) -->
  <include file="model-5lb.xml"/>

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
    <light name="chase_light" mode="trackcom" pos="-0.000571118 0.00571118 2.03323" dir="0 0 -1" cutoff="45" diffuse="0.6 0.6 0.6" specular="0.2 0.2 0.2"/>
    <camera name="chase" mode="trackcom" pos="-0.000571118 -0.756289 0.382234" xyaxes="1 0 0 0 0.447214 0.894427"/>
  </worldbody>

  <keyframe>
    <key name="lunar" qpos="0.0 0.0 600.0 0.057824276648071236 0.009706191449223096 -0.16525596108003324 0.9845062773823197 -0.0028711532269568817 -0.26946098437797894 600.0446900173523 -0.3970832740803106 -0.5159697185295842 0.4173938278786807 0.6339420442398066" qvel="-0.5857148717383345 0.0062092847972818254 -25.27146898820075 3.709037751495314 -31.465798405521298 91.71791911862374 25.56176344149888 -0.27239660283849165 -25.27146898820075 -31.314521408875 91.11438956524557 11.558498210196268"/>
  </keyframe>
</mujoco>
