<?xml version="1.0"?>
<package format="2">
  <name>kiel_drake</name>
  <version>0.1.0</version>
  <description>Models for kiel_drake: the Staeubli RX90 arm, a parallel-jaw gripper and the scenes of Kiel report 9901.</description>
  <maintainer email="kiel-drake@example.invalid">kiel_drake developers</maintainer>
  <license>BSD-3-Clause</license>
</package>
