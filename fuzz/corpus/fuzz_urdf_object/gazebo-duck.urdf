<robot name="duck">
  <link name="world"/>
  <link name="duck">
    <visual><geometry><mesh filename="package://ducks/meshes/duck.ply"/></geometry></visual>
  </link>
  <joint name="fix" type="fixed"><parent link="world"/><child link="duck"/></joint>
  <gazebo reference="duck"><mu1>0.6</mu1><mu2>0.6</mu2></gazebo>
</robot>
