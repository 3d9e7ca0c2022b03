<?xml version="1.0"?>
<!-- The paper's PUMA 560 (Armstrong-Khatib-Burdick, first three joints) written as a URDF by hand for the
     coopws examples: joint origins at the chain points A_k, a fixed joint at A_4 (the forearm's start) and
     a leaf link at the wrist centre. Kinematics only (no meshes, no inertia). -->
<robot name="puma560-arm">
  <link name="base"/><link name="link1"/><link name="link2"/><link name="link3"/><link name="forearm"/>
  <link name="wrist_centre"/>
  <joint name="waist" type="revolute"><parent link="base"/><child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2.792527" upper="2.792527" effort="1" velocity="1"/></joint>
  <joint name="shoulder" type="revolute"><parent link="link1"/><child link="link2"/>
    <origin xyz="0 0 0" rpy="-1.5707963 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3.926991" upper="0.785398" effort="1" velocity="1"/></joint>
  <joint name="elbow" type="revolute"><parent link="link2"/><child link="link3"/>
    <origin xyz="0.4318 0 0.2435" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-0.785398" upper="3.926991" effort="1" velocity="1"/></joint>
  <joint name="forearm_mount" type="fixed"><parent link="link3"/><child link="forearm"/>
    <origin xyz="-0.0203 0 -0.0934" rpy="1.5707963 0 0"/></joint>
  <joint name="wrist_centre_mount" type="fixed"><parent link="forearm"/><child link="wrist_centre"/>
    <origin xyz="0 0 0.4331" rpy="0 0 0"/></joint>
</robot>
