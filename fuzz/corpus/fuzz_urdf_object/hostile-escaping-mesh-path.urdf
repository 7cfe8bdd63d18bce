<robot name="r">
  <link name="a"><visual><geometry><mesh filename="../../etc/passwd"/></geometry></visual></link>
  <link name="b"><collision><geometry><mesh filename="package://p/../../x.stl"/></geometry></collision></link>
  <joint name="j" type="revolute"><parent link="a"/><child link="b"/>
    <axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
</robot>
