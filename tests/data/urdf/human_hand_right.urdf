<?xml version="1.0"?>
<robot name="human_hand_right">
  <link name="eef_link"><inertial><origin xyz="0 0 0"/><mass value="0.001"/><inertia ixx="1e-06" iyy="1e-06" izz="1e-06" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="palm_base_link"><inertial><origin xyz="0 0 0"/><mass value="0.4"/><inertia ixx="0.0003" iyy="0.0003" izz="0.0003" ixy="0" ixz="0" iyz="0"/></inertial><collision><origin xyz="0 0 0.03800"/><geometry><box size="0.07980 0.02660 0.07600"/></geometry></collision></link>
  <joint name="wrist_fixed" type="fixed"><parent link="eef_link"/><child link="palm_base_link"/><origin xyz="-0.054 0.038 0" rpy="1.5708 -1.5708 0.7854"/></joint>
  <link name="index_base"><inertial><origin xyz="0 0 0"/><mass value="0.005"/><inertia ixx="1e-06" iyy="1e-06" izz="1e-06" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="index_abd" type="revolute"><parent link="palm_base_link"/><child link="index_base"/><origin xyz="0.03040 0 0.07106" rpy="0 0 0"/><axis xyz="0 -1 0"/><limit lower="-0.349066" upper="0.349066" effort="5" velocity="5"/></joint>
  <link name="index_proximal"><inertial><origin xyz="0 0 0"/><mass value="0.02"/><inertia ixx="1e-06" iyy="1e-06" izz="1e-06" ixy="0" ixz="0" iyz="0"/></inertial><collision><origin xyz="0 0 0.02518"/><geometry><cylinder radius="0.0095" length="0.05035"/></geometry></collision></link>
  <joint name="index_mcp" type="revolute"><parent link="index_base"/><child link="index_proximal"/><origin xyz="0 0 0.00000" rpy="0 0 0"/><axis xyz="1 0 0"/><limit lower="-0.349066" upper="1.570796" effort="5" velocity="5"/></joint>
  <link name="index_middle"><inertial><origin xyz="0 0 0"/><mass value="0.015"/><inertia ixx="1e-06" iyy="1e-06" izz="1e-06" ixy="0" ixz="0" iyz="0"/></inertial><collision><origin xyz="0 0 0.01358"/><geometry><cylinder radius="0.0085" length="0.02717"/></geometry></collision></link>
  <joint name="index_pip" type="revolute"><parent link="index_proximal"/><child link="index_middle"/><origin xyz="0 0 0.05035" rpy="0 0 0"/><axis xyz="1 0 0"/><limit lower="0.000000" upper="1.919862" effort="5" velocity="5"/></joint>
  <link name="index_distal"><inertial><origin xyz="0 0 0"/><mass value="0.01"/><inertia ixx="1e-06" iyy="1e-06" izz="1e-06" ixy="0" ixz="0" iyz="0"/></inertial><collision><origin xyz="0 0 0.00547"/><geometry><cylinder radius="0.0075" length="0.01093"/></geometry></collision><collision><origin xyz="0 0 0.01093"/><geometry><sphere radius="0.0075"/></geometry></collision></link>
  <joint name="index_dip" type="revolute"><parent link="index_middle"/><child link="index_distal"/><origin xyz="0 0 0.02717" rpy="0 0 0"/><axis xyz="1 0 0"/><limit lower="0.000000" upper="1.396263" effort="5" velocity="5"/></joint>
  <link name="A_04"><inertial><origin xyz="0 0 0"/><mass value="0.0"/><inertia ixx="1e-06" iyy="1e-06" izz="1e-06" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="joint_A_04" type="fixed"><parent link="index_proximal"/><child link="A_04"/><origin xyz="0 -0.00760 0.02518" rpy="0 0 0"/></joint>
  <link name="A_05"><inertial><origin xyz="0 0 0"/><mass value="0.0"/><inertia ixx="1e-06" iyy="1e-06" izz="1e-06" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="joint_A_05" type="fixed"><parent link="index_middle"/><child link="A_05"/><origin xyz="0 -0.00680 0.01358" rpy="0 0 0"/></joint>
  <link name="A_06"><inertial><origin xyz="0 0 0"/><mass value="0.0"/><inertia ixx="1e-06" iyy="1e-06" izz="1e-06" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="joint_A_06" type="fixed"><parent link="index_distal"/><child link="A_06"/><origin xyz="0 -0.00600 0.00922" rpy="0 0 0"/></joint>
  <link name="A_07"><inertial><origin xyz="0 0 0"/><mass value="0.0"/><inertia ixx="1e-06" iyy="1e-06" izz="1e-06" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="joint_A_07" type="fixed"><parent link="index_distal"/><child link="A_07"/><origin xyz="0 0 0.01843" rpy="0 0 0"/></joint>
  <link name="middle_base"><inertial><origin xyz="0 0 0"/><mass value="0.005"/><inertia ixx="1e-06" iyy="1e-06" izz="1e-06" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="middle_abd" type="revolute"><parent link="palm_base_link"/><child link="middle_base"/><origin xyz="0.00950 0 0.07087" rpy="0 0 0"/><axis xyz="0 -1 0"/><limit lower="-0.349066" upper="0.349066" effort="5" velocity="5"/></joint>
  <link name="middle_proximal"><inertial><origin xyz="0 0 0"/><mass value="0.02"/><inertia ixx="1e-06" iyy="1e-06" izz="1e-06" ixy="0" ixz="0" iyz="0"/></inertial><collision><origin xyz="0 0 0.02632"/><geometry><cylinder radius="0.0095" length="0.05263"/></geometry></collision></link>
  <joint name="middle_mcp" type="revolute"><parent link="middle_base"/><child link="middle_proximal"/><origin xyz="0 0 0.00000" rpy="0 0 0"/><axis xyz="1 0 0"/><limit lower="-0.349066" upper="1.570796" effort="5" velocity="5"/></joint>
  <link name="middle_middle"><inertial><origin xyz="0 0 0"/><mass value="0.015"/><inertia ixx="1e-06" iyy="1e-06" izz="1e-06" ixy="0" ixz="0" iyz="0"/></inertial><collision><origin xyz="0 0 0.01615"/><geometry><cylinder radius="0.0085" length="0.03230"/></geometry></collision></link>
  <joint name="middle_pip" type="revolute"><parent link="middle_proximal"/><child link="middle_middle"/><origin xyz="0 0 0.05263" rpy="0 0 0"/><axis xyz="1 0 0"/><limit lower="0.000000" upper="1.919862" effort="5" velocity="5"/></joint>
  <link name="middle_distal"><inertial><origin xyz="0 0 0"/><mass value="0.01"/><inertia ixx="1e-06" iyy="1e-06" izz="1e-06" ixy="0" ixz="0" iyz="0"/></inertial><collision><origin xyz="0 0 0.00651"/><geometry><cylinder radius="0.0075" length="0.01302"/></geometry></collision><collision><origin xyz="0 0 0.01302"/><geometry><sphere radius="0.0075"/></geometry></collision></link>
  <joint name="middle_dip" type="revolute"><parent link="middle_middle"/><child link="middle_distal"/><origin xyz="0 0 0.03230" rpy="0 0 0"/><axis xyz="1 0 0"/><limit lower="0.000000" upper="1.396263" effort="5" velocity="5"/></joint>
  <link name="A_08"><inertial><origin xyz="0 0 0"/><mass value="0.0"/><inertia ixx="1e-06" iyy="1e-06" izz="1e-06" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="joint_A_08" type="fixed"><parent link="middle_proximal"/><child link="A_08"/><origin xyz="0 -0.00760 0.02632" rpy="0 0 0"/></joint>
  <link name="A_09"><inertial><origin xyz="0 0 0"/><mass value="0.0"/><inertia ixx="1e-06" iyy="1e-06" izz="1e-06" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="joint_A_09" type="fixed"><parent link="middle_middle"/><child link="A_09"/><origin xyz="0 -0.00680 0.01615" rpy="0 0 0"/></joint>
  <link name="A_10"><inertial><origin xyz="0 0 0"/><mass value="0.0"/><inertia ixx="1e-06" iyy="1e-06" izz="1e-06" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="joint_A_10" type="fixed"><parent link="middle_distal"/><child link="A_10"/><origin xyz="0 -0.00600 0.01026" rpy="0 0 0"/></joint>
  <link name="A_11"><inertial><origin xyz="0 0 0"/><mass value="0.0"/><inertia ixx="1e-06" iyy="1e-06" izz="1e-06" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="joint_A_11" type="fixed"><parent link="middle_distal"/><child link="A_11"/><origin xyz="0 0 0.02052" rpy="0 0 0"/></joint>
  <link name="ring_base"><inertial><origin xyz="0 0 0"/><mass value="0.005"/><inertia ixx="1e-06" iyy="1e-06" izz="1e-06" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="ring_abd" type="revolute"><parent link="palm_base_link"/><child link="ring_base"/><origin xyz="-0.00950 0 0.06384" rpy="0 0 0"/><axis xyz="0 -1 0"/><limit lower="-0.349066" upper="0.349066" effort="5" velocity="5"/></joint>
  <link name="ring_proximal"><inertial><origin xyz="0 0 0"/><mass value="0.02"/><inertia ixx="1e-06" iyy="1e-06" izz="1e-06" ixy="0" ixz="0" iyz="0"/></inertial><collision><origin xyz="0 0 0.02461"/><geometry><cylinder radius="0.0095" length="0.04921"/></geometry></collision></link>
  <joint name="ring_mcp" type="revolute"><parent link="ring_base"/><child link="ring_proximal"/><origin xyz="0 0 0.00000" rpy="0 0 0"/><axis xyz="1 0 0"/><limit lower="-0.349066" upper="1.570796" effort="5" velocity="5"/></joint>
  <link name="ring_middle"><inertial><origin xyz="0 0 0"/><mass value="0.015"/><inertia ixx="1e-06" iyy="1e-06" izz="1e-06" ixy="0" ixz="0" iyz="0"/></inertial><collision><origin xyz="0 0 0.01568"/><geometry><cylinder radius="0.0085" length="0.03135"/></geometry></collision></link>
  <joint name="ring_pip" type="revolute"><parent link="ring_proximal"/><child link="ring_middle"/><origin xyz="0 0 0.04921" rpy="0 0 0"/><axis xyz="1 0 0"/><limit lower="0.000000" upper="1.919862" effort="5" velocity="5"/></joint>
  <link name="ring_distal"><inertial><origin xyz="0 0 0"/><mass value="0.01"/><inertia ixx="1e-06" iyy="1e-06" izz="1e-06" ixy="0" ixz="0" iyz="0"/></inertial><collision><origin xyz="0 0 0.00642"/><geometry><cylinder radius="0.0075" length="0.01283"/></geometry></collision><collision><origin xyz="0 0 0.01283"/><geometry><sphere radius="0.0075"/></geometry></collision></link>
  <joint name="ring_dip" type="revolute"><parent link="ring_middle"/><child link="ring_distal"/><origin xyz="0 0 0.03135" rpy="0 0 0"/><axis xyz="1 0 0"/><limit lower="0.000000" upper="1.396263" effort="5" velocity="5"/></joint>
  <link name="A_12"><inertial><origin xyz="0 0 0"/><mass value="0.0"/><inertia ixx="1e-06" iyy="1e-06" izz="1e-06" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="joint_A_12" type="fixed"><parent link="ring_proximal"/><child link="A_12"/><origin xyz="0 -0.00760 0.02461" rpy="0 0 0"/></joint>
  <link name="A_13"><inertial><origin xyz="0 0 0"/><mass value="0.0"/><inertia ixx="1e-06" iyy="1e-06" izz="1e-06" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="joint_A_13" type="fixed"><parent link="ring_middle"/><child link="A_13"/><origin xyz="0 -0.00680 0.01568" rpy="0 0 0"/></joint>
  <link name="A_14"><inertial><origin xyz="0 0 0"/><mass value="0.0"/><inertia ixx="1e-06" iyy="1e-06" izz="1e-06" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="joint_A_14" type="fixed"><parent link="ring_distal"/><child link="A_14"/><origin xyz="0 -0.00600 0.01017" rpy="0 0 0"/></joint>
  <link name="A_15"><inertial><origin xyz="0 0 0"/><mass value="0.0"/><inertia ixx="1e-06" iyy="1e-06" izz="1e-06" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="joint_A_15" type="fixed"><parent link="ring_distal"/><child link="A_15"/><origin xyz="0 0 0.02033" rpy="0 0 0"/></joint>
  <link name="little_base"><inertial><origin xyz="0 0 0"/><mass value="0.005"/><inertia ixx="1e-06" iyy="1e-06" izz="1e-06" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="little_abd" type="revolute"><parent link="palm_base_link"/><child link="little_base"/><origin xyz="-0.02850 0 0.05605" rpy="0 0 0"/><axis xyz="0 -1 0"/><limit lower="-0.349066" upper="0.349066" effort="5" velocity="5"/></joint>
  <link name="little_proximal"><inertial><origin xyz="0 0 0"/><mass value="0.02"/><inertia ixx="1e-06" iyy="1e-06" izz="1e-06" ixy="0" ixz="0" iyz="0"/></inertial><collision><origin xyz="0 0 0.01957"/><geometry><cylinder radius="0.0095" length="0.03914"/></geometry></collision></link>
  <joint name="little_mcp" type="revolute"><parent link="little_base"/><child link="little_proximal"/><origin xyz="0 0 0.00000" rpy="0 0 0"/><axis xyz="1 0 0"/><limit lower="-0.349066" upper="1.570796" effort="5" velocity="5"/></joint>
  <link name="little_middle"><inertial><origin xyz="0 0 0"/><mass value="0.015"/><inertia ixx="1e-06" iyy="1e-06" izz="1e-06" ixy="0" ixz="0" iyz="0"/></inertial><collision><origin xyz="0 0 0.01112"/><geometry><cylinder radius="0.0085" length="0.02223"/></geometry></collision></link>
  <joint name="little_pip" type="revolute"><parent link="little_proximal"/><child link="little_middle"/><origin xyz="0 0 0.03914" rpy="0 0 0"/><axis xyz="1 0 0"/><limit lower="0.000000" upper="1.919862" effort="5" velocity="5"/></joint>
  <link name="little_distal"><inertial><origin xyz="0 0 0"/><mass value="0.01"/><inertia ixx="1e-06" iyy="1e-06" izz="1e-06" ixy="0" ixz="0" iyz="0"/></inertial><collision><origin xyz="0 0 0.00509"/><geometry><cylinder radius="0.0075" length="0.01017"/></geometry></collision><collision><origin xyz="0 0 0.01017"/><geometry><sphere radius="0.0075"/></geometry></collision></link>
  <joint name="little_dip" type="revolute"><parent link="little_middle"/><child link="little_distal"/><origin xyz="0 0 0.02223" rpy="0 0 0"/><axis xyz="1 0 0"/><limit lower="0.000000" upper="1.396263" effort="5" velocity="5"/></joint>
  <link name="A_16"><inertial><origin xyz="0 0 0"/><mass value="0.0"/><inertia ixx="1e-06" iyy="1e-06" izz="1e-06" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="joint_A_16" type="fixed"><parent link="little_proximal"/><child link="A_16"/><origin xyz="0 -0.00760 0.01957" rpy="0 0 0"/></joint>
  <link name="A_17"><inertial><origin xyz="0 0 0"/><mass value="0.0"/><inertia ixx="1e-06" iyy="1e-06" izz="1e-06" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="joint_A_17" type="fixed"><parent link="little_middle"/><child link="A_17"/><origin xyz="0 -0.00680 0.01112" rpy="0 0 0"/></joint>
  <link name="A_18"><inertial><origin xyz="0 0 0"/><mass value="0.0"/><inertia ixx="1e-06" iyy="1e-06" izz="1e-06" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="joint_A_18" type="fixed"><parent link="little_distal"/><child link="A_18"/><origin xyz="0 -0.00600 0.00884" rpy="0 0 0"/></joint>
  <link name="A_19"><inertial><origin xyz="0 0 0"/><mass value="0.0"/><inertia ixx="1e-06" iyy="1e-06" izz="1e-06" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="joint_A_19" type="fixed"><parent link="little_distal"/><child link="A_19"/><origin xyz="0 0 0.01767" rpy="0 0 0"/></joint>
  <link name="thumb_base"><inertial><origin xyz="0 0 0"/><mass value="0.005"/><inertia ixx="1e-06" iyy="1e-06" izz="1e-06" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="thumb_rot" type="revolute"><parent link="palm_base_link"/><child link="thumb_base"/><origin xyz="0.02470 -0.00855 0.02470" rpy="-0.7854 0 -1.5708"/><axis xyz="0 0 -1"/><limit lower="-0.785398" upper="0.785398" effort="5" velocity="5"/></joint>
  <link name="thumb_metacarpal"><inertial><origin xyz="0 0 0"/><mass value="0.02"/><inertia ixx="1e-06" iyy="1e-06" izz="1e-06" ixy="0" ixz="0" iyz="0"/></inertial><collision><origin xyz="0 0 0.02385"/><geometry><cylinder radius="0.010499999999999999" length="0.04769"/></geometry></collision></link>
  <joint name="thumb_cmc" type="revolute"><parent link="thumb_base"/><child link="thumb_metacarpal"/><origin xyz="0 0 0.00000" rpy="0 0 0"/><axis xyz="0 1 0"/><limit lower="0.000000" upper="1.047198" effort="5" velocity="5"/></joint>
  <link name="thumb_proximal"><inertial><origin xyz="0 0 0"/><mass value="0.015"/><inertia ixx="1e-06" iyy="1e-06" izz="1e-06" ixy="0" ixz="0" iyz="0"/></inertial><collision><origin xyz="0 0 0.01862"/><geometry><cylinder radius="0.010499999999999999" length="0.03724"/></geometry></collision></link>
  <joint name="thumb_mcp" type="revolute"><parent link="thumb_metacarpal"/><child link="thumb_proximal"/><origin xyz="0 0 0.04769" rpy="0 0 0"/><axis xyz="1 0 0"/><limit lower="-0.174533" upper="1.047198" effort="5" velocity="5"/></joint>
  <link name="thumb_distal"><inertial><origin xyz="0 0 0"/><mass value="0.01"/><inertia ixx="1e-06" iyy="1e-06" izz="1e-06" ixy="0" ixz="0" iyz="0"/></inertial><collision><origin xyz="0 0 0.00976"/><geometry><cylinder radius="0.010499999999999999" length="0.01952"/></geometry></collision><collision><origin xyz="0 0 0.01952"/><geometry><sphere radius="0.010499999999999999"/></geometry></collision></link>
  <joint name="thumb_ip" type="revolute"><parent link="thumb_proximal"/><child link="thumb_distal"/><origin xyz="0 0 0.03724" rpy="0 0 0"/><axis xyz="1 0 0"/><limit lower="-0.261799" upper="1.396263" effort="5" velocity="5"/></joint>
  <link name="A_00"><inertial><origin xyz="0 0 0"/><mass value="0.0"/><inertia ixx="1e-06" iyy="1e-06" izz="1e-06" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="joint_A_00" type="fixed"><parent link="thumb_metacarpal"/><child link="A_00"/><origin xyz="0 -0.00760 0.02385" rpy="0 0 0"/></joint>
  <link name="A_01"><inertial><origin xyz="0 0 0"/><mass value="0.0"/><inertia ixx="1e-06" iyy="1e-06" izz="1e-06" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="joint_A_01" type="fixed"><parent link="thumb_proximal"/><child link="A_01"/><origin xyz="0 -0.00760 0.01862" rpy="0 0 0"/></joint>
  <link name="A_02"><inertial><origin xyz="0 0 0"/><mass value="0.0"/><inertia ixx="1e-06" iyy="1e-06" izz="1e-06" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="joint_A_02" type="fixed"><parent link="thumb_distal"/><child link="A_02"/><origin xyz="0 -0.00760 0.01501" rpy="0 0 0"/></joint>
  <link name="A_03"><inertial><origin xyz="0 0 0"/><mass value="0.0"/><inertia ixx="1e-06" iyy="1e-06" izz="1e-06" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="joint_A_03" type="fixed"><parent link="thumb_distal"/><child link="A_03"/><origin xyz="0 0 0.03002" rpy="0 0 0"/></joint>
  <link name="A_20"><inertial><origin xyz="0 0 0"/><mass value="0.0"/><inertia ixx="1e-06" iyy="1e-06" izz="1e-06" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="joint_A_20" type="fixed"><parent link="palm_base_link"/><child link="A_20"/><origin xyz="0.03230 -0.01140 0.06460" rpy="0 0 0"/></joint>
  <link name="A_21"><inertial><origin xyz="0 0 0"/><mass value="0.0"/><inertia ixx="1e-06" iyy="1e-06" izz="1e-06" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="joint_A_21" type="fixed"><parent link="palm_base_link"/><child link="A_21"/><origin xyz="-0.03230 -0.01140 0.06080" rpy="0 0 0"/></joint>
</robot>
