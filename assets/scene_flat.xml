<mujoco model="suv_pals_flat">
  <!-- The PALS SUV on flat ground, for the viewer: python -m mujoco.viewer -\-mjcf=assets/scene_flat.xml
       Tires are force elements driven by pals_mj; in the bare viewer the car has no tire forces. -->
  <include file="suv_pals.xml"/>
  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.3 0.32 0.3" rgb2="0.36 0.38 0.36"
             width="512" height="512"/>
    <material name="grid" texture="grid" texrepeat="40 40"/>
  </asset>
  <worldbody>
    <light name="sun" pos="0 0 30" dir="0.2 0.3 -1" directional="true"/>
    <geom name="ground" type="plane" size="0 0 0.05" material="grid" contype="0" conaffinity="0"/>
  </worldbody>
</mujoco>
