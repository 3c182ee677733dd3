<?xml version="1.0"?>
<!-- A mid-size SCARA (0.325 + 0.275 m links, 0.2 m stroke) with a pivoting parallel-jaw
     gripper (Carlisle et al. 1994). Frames: z up; the jaws close along the wrist's y axis;
     the fingertip pads turn freely on continuous joints about that same axis (the passive
     pivot). With j3 = 0 the jaw centre is 0.2 m above the table plane z = 0.
     Joint values: j1, j2, j4 [rad]; j3 [m] down; jf_l, jf_r [m] pad travel from the centre.
     The fingers' and pads' shapes, the pads' mass and inertia and the fingers' stroke below
     are those of the cell's 12 mm pads: the workcell sets them at load from the gripper
     description (pivot_planner config/gripper.yaml, sim/gripper_urdf.py) with the pads
     mounted for the run. (The bearing damper is implicit, a velocity motor in the workcell,
     so it is stable at any damping.) -->
<robot name="scara_pivot_gripper">
  <link name="base">
    <inertial><origin xyz="0 0 0.2"/><mass value="20"/>
      <inertia ixx="0.3" iyy="0.3" izz="0.1" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0 0 0.2"/><geometry><cylinder radius="0.08" length="0.4"/></geometry></visual>
  </link>
  <joint name="j1" type="revolute">
    <parent link="base"/><child link="link1"/><origin xyz="0 0 0.45"/><axis xyz="0 0 1"/>
    <limit lower="-2.3" upper="2.3" effort="200" velocity="7.3"/>
  </joint>
  <link name="link1">
    <inertial><origin xyz="0.16 0 0"/><mass value="6"/>
      <inertia ixx="0.01" iyy="0.06" izz="0.06" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0.1625 0 0"/><geometry><box size="0.4 0.1 0.06"/></geometry></visual>
  </link>
  <joint name="j2" type="revolute">
    <parent link="link1"/><child link="link2"/><origin xyz="0.325 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2.6" upper="2.6" effort="100" velocity="12.5"/>
  </joint>
  <link name="link2">
    <inertial><origin xyz="0.14 0 0"/><mass value="3"/>
      <inertia ixx="0.005" iyy="0.025" izz="0.025" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0.1375 0 0"/><geometry><box size="0.33 0.08 0.05"/></geometry></visual>
  </link>
  <joint name="j3" type="prismatic">
    <parent link="link2"/><child link="quill"/><origin xyz="0.275 0 0"/><axis xyz="0 0 -1"/>
    <limit lower="0.0" upper="0.2" effort="300" velocity="1.1"/>
  </joint>
  <link name="quill">
    <inertial><origin xyz="0 0 -0.1"/><mass value="1.0"/>
      <inertia ixx="0.004" iyy="0.004" izz="0.0002" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0 0 -0.1"/><geometry><cylinder radius="0.012" length="0.2"/></geometry></visual>
  </link>
  <joint name="j4" type="revolute">
    <parent link="quill"/><child link="palm"/><origin xyz="0 0 -0.17"/><axis xyz="0 0 1"/>
    <limit lower="-6.283" upper="6.283" effort="10" velocity="35.0"/>
  </joint>
  <link name="palm">
    <inertial><origin xyz="0 0 0"/><mass value="0.3"/>
      <inertia ixx="0.0003" iyy="0.0001" izz="0.0003" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><geometry><box size="0.03 0.16 0.02"/></geometry></visual>
    <collision><geometry><box size="0.03 0.16 0.02"/></geometry></collision>
  </link>
  <joint name="jf_l" type="prismatic">
    <parent link="palm"/><child link="finger_l"/><origin xyz="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="0.0" upper="0.07" effort="40" velocity="0.2"/>
  </joint>
  <link name="finger_l">
    <inertial><origin xyz="0 0.006 -0.025"/><mass value="0.05"/>
      <inertia ixx="1e-5" iyy="1e-5" izz="2e-6" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0 0.006 -0.035"/><geometry><box size="0.012 0.004 0.06"/></geometry></visual>
    <collision><origin xyz="0 0.006 -0.035"/><geometry><box size="0.012 0.004 0.06"/></geometry></collision>
  </link>
  <joint name="jp_l" type="continuous">
    <parent link="finger_l"/><child link="pad_l"/><origin xyz="0 0 -0.08"/><axis xyz="0 1 0"/>
  </joint>
  <link name="pad_l">
    <inertial><origin xyz="0 0.002 0"/><mass value="0.005"/>
      <inertia ixx="1e-5" iyy="1e-5" izz="1e-5" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0 0.002 0"/><geometry><box size="0.012 0.004 0.012"/></geometry></visual>
    <collision><origin xyz="0 0.002 0"/><geometry><box size="0.012 0.004 0.012"/></geometry></collision>
  </link>
  <joint name="jf_r" type="prismatic">
    <parent link="palm"/><child link="finger_r"/><origin xyz="0 0 0"/><axis xyz="0 -1 0"/>
    <limit lower="0.0" upper="0.07" effort="40" velocity="0.2"/>
  </joint>
  <link name="finger_r">
    <inertial><origin xyz="0 -0.006 -0.025"/><mass value="0.05"/>
      <inertia ixx="1e-5" iyy="1e-5" izz="2e-6" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0 -0.006 -0.035"/><geometry><box size="0.012 0.004 0.06"/></geometry></visual>
    <collision><origin xyz="0 -0.006 -0.035"/><geometry><box size="0.012 0.004 0.06"/></geometry></collision>
  </link>
  <joint name="jp_r" type="continuous">
    <parent link="finger_r"/><child link="pad_r"/><origin xyz="0 0 -0.08"/><axis xyz="0 -1 0"/>
  </joint>
  <link name="pad_r">
    <inertial><origin xyz="0 -0.002 0"/><mass value="0.005"/>
      <inertia ixx="1e-5" iyy="1e-5" izz="1e-5" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0 -0.002 0"/><geometry><box size="0.012 0.004 0.012"/></geometry></visual>
    <collision><origin xyz="0 -0.002 0"/><geometry><box size="0.012 0.004 0.012"/></geometry></collision>
  </link>
</robot>
