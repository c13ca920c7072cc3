<?xml version="1.0"?>
<!-- Lets Drake (and ROS tools) resolve package://agriq/... to this folder. -->
<package format="2">
  <name>agriq</name>
  <version>0.1.0</version>
  <description>Robot and world descriptions of the Agri.Q mobile manipulator (agriq_drake).</description>
  <maintainer email="agriq@example.invalid">agriq_drake developers</maintainer>
  <license>BSD-3-Clause</license>
</package>
