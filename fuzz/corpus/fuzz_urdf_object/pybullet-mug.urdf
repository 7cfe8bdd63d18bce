<?xml version="1.0"?>
<robot name="mug">
  <link name="base_link">
    <contact><lateral_friction value="0.8"/><rolling_friction value="0.001"/></contact>
    <inertial><origin xyz="0 0 0.02"/><mass value="0.25"/>
      <inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/></inertial>
    <visual><geometry><mesh filename="mug_visual.obj" scale="1 1 1"/></geometry></visual>
    <collision><origin rpy="1.5707963 0 0" xyz="0 0 0.01"/>
      <geometry><mesh filename="meshes/mug.stl" scale="0.001 0.001 0.001"/></geometry></collision>
  </link>
</robot>
