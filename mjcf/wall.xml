<!-- Invisible wall behind the handheld phone (REFERENCE.md, "Handheld variant"): it stands in
     for the holding hand, so the finger cannot reach round the back of the phone. -->
<mujoco model="l2m_wall">
  <worldbody>
    <body name="wall">
      <geom name="wall" type="box" size="0.15 0.15 0.005" rgba="1 1 1 0" contype="0" conaffinity="0" group="5"/>
    </body>
  </worldbody>
</mujoco>
