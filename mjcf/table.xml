<!-- Table for the Log2Motion scene (REFERENCE.md, "Scene"). The builder places the body
     named "table" per posture (mjcf/postures.json); the top surface is 0.05 m above it. -->
<mujoco model="l2m_table">
  <asset>
    <material name="table_wood" rgba="0.62 0.50 0.38 1"/>
  </asset>
  <worldbody>
    <body name="table">
      <geom name="table_top" type="box" size="0.8 0.5 0.05" material="table_wood"
            contype="0" conaffinity="0" group="2"/>
    </body>
  </worldbody>
</mujoco>
