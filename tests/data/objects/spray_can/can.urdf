<?xml version="1.0"?>
<robot name="spray_can">
  <link name="body">
    <inertial><mass value="0.2"/>
      <inertia ixx="1e-4" iyy="1e-4" izz="1e-4" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><geometry><mesh filename="can.stl" scale="1 1 1"/></geometry>
      <material name="blue"><color rgba="0.1 0.3 0.8 1"/></material></visual>
    <collision><geometry><mesh filename="can.stl" scale="1 1 1"/></geometry></collision>
  </link>
</robot>
