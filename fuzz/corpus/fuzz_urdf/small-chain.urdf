<robot name="r" version="1.2">
  <link name="a"><visual><geometry><mesh filename="meshes/a.stl" scale="1 1 1"/></geometry></visual></link>
  <link name="b"><collision><geometry><box size="0.1 0.1 0.1"/></geometry></collision></link>
  <link name="c"/>
  <joint name="slide" type="prismatic"><parent link="a"/><child link="b"/>
    <origin xyz="0 0 0.1" quat_xyzw="0 0 0 1"/><axis xyz="0 0 1"/>
    <limit lower="0" upper="0.5" effort="10" velocity="1"/></joint>
  <joint name="spin" type="continuous"><parent link="b"/><child link="c"/>
    <origin xyz="0.2 0 0" rpy="0 1.5707963 0"/><axis xyz="1 0 0"/></joint>
</robot>
