<?xml version="1.0"?>
<!-- narrowspace dual-arm "compact cylindrical coordinates" robot.
     One rail along world y (the base frame = world frame); two carriages on it, each
     with a 4-DOF arm: prismatic rail joint + shoulder, elbow, wrist about axes parallel
     to the rail (axis 0 -1 0: positive angles turn counter-clockwise in the x-z plane
     seen with x to the right and z up). The carry arm ends in a suction cup; its tool
     frame carry_cup sits at the cup face with +z pointing down (approach direction).
     Dimensions are chosen so that the carry arm can thread the product box's gap
     under the ceiling on the elbow-up branch; see app/motion/arm.py for how they are read.

     Side by side, as real folding arms are built: each forearm lies beside its upper
     arm, not in line with it. The elbow joint origin carries y = +d and the wrist joint
     origin y = -d, so the forearm turns in the plane y = +d while the upper arm, the
     wrist link and the tool (cup or gun) share the plane y = 0 of the rail position:
     the cup still works in the carry arm's plane, and the x-z kinematics (and every
     IK solution) are those of the in-line arm. In line, the level cup's shaft crossed
     the nearly horizontal forearm along every path through the box's gap, and upper
     arm and forearm overlapped beyond about 80 degrees of elbow bend.
     d = 0.06 m is the smallest offset that leaves 10 mm (make_srdf.py's threshold)
     between the forearm tube (r 20 mm) and the upper arm tube (r 30 mm); the forearm
     then clears the suction cup (r 22.5 mm) by 17.5 mm, the carry shaft (r 12 mm) by
     28 mm and the weld gun body (r 25 mm) by 15 mm whatever the joints do. The same d
     on both arms keeps one layout.

     Collision geometry is URDF primitives only, each symmetric about a plane y = const
     of its own whatever the joints do (spheres, cylinders with their axis in a link's
     x-z plane or along y, boxes rotated about y only): two primitives that share a
     plane are exactly as far apart in 3-D as their sections in that plane, and two that
     do not are at least as far as their sections, so the in-plane checker is exact
     against obstacles extruded along y over the arm's width (the forearm's plane
     included) and errs on the safe side between links. The visual meshes are drawn by robot/make_meshes.py from these primitives
     and lie inside them: the checked robot is the drawn one.

     - The rail beam runs 0.1 m behind and 0.1 m below the shoulder axes, in the sector
       the upper arms never enter (shoulder limits -0.7 .. 2.6 rad); each carriage is a
       collar on the beam, a post and the shoulder housing the upper arm turns in.
     - The housings join the two planes: the elbow housing (on the upper arm) and the
       wrist hub (on the wrist link) are cylinders about their joint axis, each the
       in-line housing lengthened by d towards +y, so each reaches as far past the
       forearm's axis as past the upper arm's (the tool's).
     - The tool shaft and the suction cup are collision geometry of the tool frame
       carry_cup (fixed to carry_wrist_link), so they stay checked against the upper
       arm, the carriage and the rail beam, which share their plane; carry_wrist_link
       keeps only the wrist hub, whose place relative to the forearm no wrist angle
       changes. The weld gun sits on weld_tip the same way. -->
<robot name="narrowspace_robot">
  <material name="frame"><color rgba="0.35 0.37 0.40 1"/></material>
  <material name="carry"><color rgba="0.95 0.55 0.10 1"/></material>
  <material name="weld"><color rgba="0.20 0.45 0.85 1"/></material>
  <material name="rubber"><color rgba="0.10 0.10 0.10 1"/></material>

  <link name="base_link">
    <visual>
      <geometry><mesh filename="meshes/base.stl"/></geometry>
      <material name="frame"/>
    </visual>
    <collision name="rail_beam">
      <origin xyz="-0.06 0.3 -0.2" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.04" length="3.0"/></geometry>
    </collision>
    <collision name="leg_0">
      <origin xyz="-0.06 -1.15 -0.3"/>
      <geometry><box size="0.06 0.06 0.2"/></geometry>
    </collision>
    <collision name="leg_1">
      <origin xyz="-0.06 1.75 -0.3"/>
      <geometry><box size="0.06 0.06 0.2"/></geometry>
    </collision>
    <inertial>
      <origin xyz="0 0 0"/>
      <mass value="40.0"/>
      <inertia ixx="5.0" ixy="0" ixz="0" iyy="5.0" iyz="0" izz="5.0"/>
    </inertial>
  </link>

  <!-- ===================== carry arm ===================== -->
  <link name="carry_carriage">
    <visual>
      <geometry><mesh filename="meshes/carriage.stl"/></geometry>
      <material name="frame"/>
    </visual>
    <collision name="collar">
      <origin xyz="-0.1 0 -0.1" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.07" length="0.1"/></geometry>
    </collision>
    <collision name="post">
      <origin xyz="-0.05 0 -0.05" rpy="0 -0.7853981633974483 0"/>
      <geometry><box size="0.1 0.08 0.05"/></geometry>
    </collision>
    <collision name="shoulder_housing">
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.05" length="0.1"/></geometry>
    </collision>
    <inertial>
      <origin xyz="0 0 0"/>
      <mass value="6.0"/>
      <inertia ixx="0.03" ixy="0" ixz="0" iyy="0.03" iyz="0" izz="0.03"/>
    </inertial>
  </link>
  <joint name="carry_rail" type="prismatic">
    <parent link="base_link"/>
    <child link="carry_carriage"/>
    <origin xyz="0.04 0.0 -0.1" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.6" upper="0.6" velocity="0.5" effort="800"/>
  </joint>
  <link name="carry_upper_arm">
    <visual>
      <geometry><mesh filename="meshes/carry_upper_arm.stl"/></geometry>
      <material name="carry"/>
    </visual>
    <collision name="tube">
      <origin xyz="0.475 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.03" length="0.95"/></geometry>
    </collision>
    <collision name="elbow_housing">
      <origin xyz="0.95 0.03 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.03" length="0.126"/></geometry>
    </collision>
    <inertial>
      <origin xyz="0 0 0"/>
      <mass value="6.0"/>
      <inertia ixx="0.05" ixy="0" ixz="0" iyy="0.05" iyz="0" izz="0.05"/>
    </inertial>
  </link>
  <joint name="carry_shoulder" type="revolute">
    <parent link="carry_carriage"/>
    <child link="carry_upper_arm"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-0.7000" upper="2.6000" velocity="1.5" effort="200"/>
  </joint>
  <link name="carry_forearm">
    <visual>
      <geometry><mesh filename="meshes/carry_forearm.stl"/></geometry>
      <material name="carry"/>
    </visual>
    <collision name="tube">
      <origin xyz="0.4125 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.02" length="0.825"/></geometry>
    </collision>
    <inertial>
      <origin xyz="0 0 0"/>
      <mass value="3.0"/>
      <inertia ixx="0.05" ixy="0" ixz="0" iyy="0.05" iyz="0" izz="0.05"/>
    </inertial>
  </link>
  <joint name="carry_elbow" type="revolute">
    <parent link="carry_upper_arm"/>
    <child link="carry_forearm"/>
    <origin xyz="0.95 0.06 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-2.9000" upper="2.9000" velocity="2.0" effort="100"/>
  </joint>
  <link name="carry_wrist_link">
    <visual>
      <geometry><mesh filename="meshes/carry_wrist_hub.stl"/></geometry>
      <material name="carry"/>
    </visual>
    <collision name="wrist_hub">
      <origin xyz="0 0.03 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.0245" length="0.104"/></geometry>
    </collision>
    <inertial>
      <origin xyz="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.005" ixy="0" ixz="0" iyy="0.005" iyz="0" izz="0.005"/>
    </inertial>
  </link>
  <joint name="carry_wrist" type="revolute">
    <parent link="carry_forearm"/>
    <child link="carry_wrist_link"/>
    <origin xyz="0.825 -0.06 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-3.0500" upper="1.0500" velocity="3.0" effort="30"/>
  </joint>
  <!-- Tool frame at the suction cup face, +z pointing down (out of the cup). The shaft
       runs from inside the wrist hub (21 mm from the wrist axis) into the cup body;
       nothing reaches below the face (z > 0). -->
  <link name="carry_cup">
    <visual>
      <geometry><mesh filename="meshes/carry_tool.stl"/></geometry>
      <material name="carry"/>
    </visual>
    <visual>
      <geometry><mesh filename="meshes/suction_cup.stl"/></geometry>
      <material name="rubber"/>
    </visual>
    <collision name="tool_shaft">
      <origin xyz="0.05199235 0 -0.06679312" rpy="0 -0.83798122500839 0"/>
      <geometry><cylinder radius="0.012" length="0.16789711"/></geometry>
    </collision>
    <collision name="cup_body">
      <origin xyz="0 0 -0.01"/>
      <geometry><cylinder radius="0.0225" length="0.02"/></geometry>
    </collision>
    <inertial>
      <origin xyz="0 0 0"/>
      <mass value="0.3"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/>
    </inertial>
  </link>
  <joint name="carry_cup_joint" type="fixed">
    <parent link="carry_wrist_link"/>
    <child link="carry_cup"/>
    <origin xyz="-0.13 0 -0.137" rpy="3.1415926535897931 0 0"/>
  </joint>

  <!-- ===================== weld arm ===================== -->
  <link name="weld_carriage">
    <visual>
      <geometry><mesh filename="meshes/carriage.stl"/></geometry>
      <material name="frame"/>
    </visual>
    <collision name="collar">
      <origin xyz="-0.1 0 -0.1" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.07" length="0.1"/></geometry>
    </collision>
    <collision name="post">
      <origin xyz="-0.05 0 -0.05" rpy="0 -0.7853981633974483 0"/>
      <geometry><box size="0.1 0.08 0.05"/></geometry>
    </collision>
    <collision name="shoulder_housing">
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.05" length="0.1"/></geometry>
    </collision>
    <inertial>
      <origin xyz="0 0 0"/>
      <mass value="6.0"/>
      <inertia ixx="0.03" ixy="0" ixz="0" iyy="0.03" iyz="0" izz="0.03"/>
    </inertial>
  </link>
  <joint name="weld_rail" type="prismatic">
    <parent link="base_link"/>
    <child link="weld_carriage"/>
    <origin xyz="0.04 0.0 -0.1" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.2" upper="1.4" velocity="0.5" effort="800"/>
  </joint>
  <link name="weld_upper_arm">
    <visual>
      <geometry><mesh filename="meshes/weld_upper_arm.stl"/></geometry>
      <material name="weld"/>
    </visual>
    <collision name="tube">
      <origin xyz="0.225 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.03" length="0.45"/></geometry>
    </collision>
    <collision name="elbow_housing">
      <origin xyz="0.45 0.03 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.03" length="0.126"/></geometry>
    </collision>
    <inertial>
      <origin xyz="0 0 0"/>
      <mass value="5.0"/>
      <inertia ixx="0.05" ixy="0" ixz="0" iyy="0.05" iyz="0" izz="0.05"/>
    </inertial>
  </link>
  <joint name="weld_shoulder" type="revolute">
    <parent link="weld_carriage"/>
    <child link="weld_upper_arm"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-0.7000" upper="2.6000" velocity="1.5" effort="200"/>
  </joint>
  <link name="weld_forearm">
    <visual>
      <geometry><mesh filename="meshes/weld_forearm.stl"/></geometry>
      <material name="weld"/>
    </visual>
    <collision name="tube">
      <origin xyz="0.2 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.02" length="0.4"/></geometry>
    </collision>
    <inertial>
      <origin xyz="0 0 0"/>
      <mass value="2.5"/>
      <inertia ixx="0.05" ixy="0" ixz="0" iyy="0.05" iyz="0" izz="0.05"/>
    </inertial>
  </link>
  <joint name="weld_elbow" type="revolute">
    <parent link="weld_upper_arm"/>
    <child link="weld_forearm"/>
    <origin xyz="0.45 0.06 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-2.9000" upper="2.9000" velocity="2.0" effort="100"/>
  </joint>
  <link name="weld_wrist_link">
    <visual>
      <geometry><mesh filename="meshes/weld_wrist_hub.stl"/></geometry>
      <material name="weld"/>
    </visual>
    <collision name="wrist_hub">
      <origin xyz="0 0.03 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.033" length="0.112"/></geometry>
    </collision>
    <inertial>
      <origin xyz="0 0 0"/>
      <mass value="1.5"/>
      <inertia ixx="0.005" ixy="0" ixz="0" iyy="0.005" iyz="0" izz="0.005"/>
    </inertial>
  </link>
  <joint name="weld_wrist" type="revolute">
    <parent link="weld_forearm"/>
    <child link="weld_wrist_link"/>
    <origin xyz="0.4 -0.06 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-3.0500" upper="1.0500" velocity="3.0" effort="30"/>
  </joint>
  <!-- Weld tip frame at the nozzle's end, +z along the gun. The gun body starts inside
       the wrist hub, 21 mm from the wrist axis. -->
  <link name="weld_tip">
    <visual>
      <geometry><mesh filename="meshes/weld_gun.stl"/></geometry>
      <material name="weld"/>
    </visual>
    <collision name="gun_body">
      <origin xyz="0 0 -0.0895"/>
      <geometry><cylinder radius="0.025" length="0.099"/></geometry>
    </collision>
    <collision name="nozzle">
      <origin xyz="0 0 -0.0225"/>
      <geometry><cylinder radius="0.008" length="0.045"/></geometry>
    </collision>
  </link>
  <joint name="weld_tip_joint" type="fixed">
    <parent link="weld_wrist_link"/>
    <child link="weld_tip"/>
    <origin xyz="0.16 0 0" rpy="0 1.5707963267948966 0"/>
  </joint>
</robot>
