<?xml version="1.0"?>
<package format="2">
  <name>drake_insert</name>
  <version>0.1.0</version>
  <description>Models of the drake_insert insertion cell: UR10 (CB3), F/T sensor and gripper.</description>
  <maintainer email="drake-insert@localhost">drake_insert</maintainer>
  <license>BSD-3-Clause</license>
</package>
