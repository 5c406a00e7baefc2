<?xml version="1.0"?>
<!-- PyBullet pitfalls in one small robot: link a has a compound shape (offset collision
     origin), link b a plain one; link c is an URDF cylinder (a convex hull unless implicit). -->
<robot name="compound_pair">
  <link name="base"/>
  <link name="a">
    <inertial><mass value="1"/><inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><origin xyz="0.3 0 0.2" rpy="0 0 0"/><geometry><sphere radius="0.1"/></geometry></collision>
  </link>
  <link name="b">
    <inertial><mass value="1"/><inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><sphere radius="0.1"/></geometry></collision>
  </link>
  <link name="c">
    <inertial><mass value="1"/><inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><cylinder radius="0.1" length="0.4"/></geometry></collision>
  </link>
  <joint name="ja" type="revolute"><parent link="base"/><child link="a"/><origin xyz="0 0 0"/>
    <axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
  <joint name="jb" type="fixed"><parent link="base"/><child link="b"/><origin xyz="1 0 0.2"/></joint>
  <joint name="jc" type="fixed"><parent link="base"/><child link="c"/><origin xyz="0 1 0"/></joint>
</robot>
