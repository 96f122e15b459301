<?xml version="1.0"?>
<package format="2">
  <name>dishbot_models</name>
  <version>0.1.0</version>
  <description>dishbot's robot and object models: the Kinova Jaco 2 (j2n6s300) arm written from
    published kinematic facts, cups (clean, dirty, with straws), toys, a table and a dishwasher box.
    All geometry is primitive; nothing is fetched from the internet.</description>
  <maintainer email="dishbot@example.invalid">dishbot</maintainer>
  <license>BSD-3-Clause</license>
</package>
