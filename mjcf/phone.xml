<!-- Phone for the Log2Motion scene. Body frame = phone frame: origin at the bottom of the
     phone (on the table), x to the screen's right, y to the screen's top, z out of the screen.
     The builder sizes it (screen 66.6 x 148 mm by default), places it per posture and adds the
     fingertip contact pairs. Only "screen" collides; the bezel and the display are visual. -->
<mujoco model="l2m_phone">
  <asset>
    <texture name="display" type="2d" builtin="flat" width="270" height="600" rgb1="0.08 0.09 0.12"/>
    <material name="display" texture="display" emission="1" specular="0" shininess="0"/>
    <material name="bezel" rgba="0.02 0.02 0.02 1"/>
    <material name="glass" rgba="0.1 0.1 0.1 0.0"/>
  </asset>
  <worldbody>
    <body name="phone">
      <geom name="bezel" type="box" size="0.0353 0.076 0.00095" pos="0 0 0.00095"
            material="bezel" contype="0" conaffinity="0" group="2"/>
      <geom name="screen" type="box" size="0.0333 0.074 0.001" pos="0 0 0.001"
            material="glass" friction="0.2 0.001 0.0001" contype="0" conaffinity="0" group="2"/>
      <geom name="display" type="box" size="0.0333 0.074 0.00001" pos="0 0 0.00201"
            material="display" contype="0" conaffinity="0" group="2"/>
      <site name="screen_centre" pos="0 0 0.002" size="0.001" rgba="1 0 0 0"/>
    </body>
  </worldbody>
</mujoco>
