<mujoco model="test_finger">
  <compiler angle="degree"/>
  <default>
    <joint axis="0 1 0" range="-90 90" limited="true"/>
    <default class="slider"><joint type="slide" range="-0.02 0.03"/></default>
  </default>
  <worldbody>
    <body name="palm" pos="0.01 0.02 0.03" euler="10 20 30">
      <joint name="wrist_slide" class="slider" axis="1 1 0"/>
      <body name="proximal" pos="0 0 0.05" quat="0.9 0.1 0.3 0.2">
        <joint name="mcp_abduct" axis="1 0 0" pos="0 0 -0.01" ref="5"/>
        <joint name="mcp_flex" pos="0.003 0 0" axis="0 1 0.2"/>
        <body name="middle" pos="0 0 0.04" axisangle="0 0 1 15">
          <joint name="pip" range="0 110"/>
          <body name="distal" pos="0 0.001 0.03" xyaxes="1 0 0 0 0.8 0.6">
            <joint name="dip" range="0 90" ref="-10"/>
            <site name="tip" pos="0 0 0.02"/>
          </body>
        </body>
      </body>
    </body>
    <body name="thumb" pos="-0.02 0 0.01" zaxis="0.3 0 1">
      <joint name="thumb_flex" axis="0 0 1" range="-30 60"/>
    </body>
  </worldbody>
  <equality><joint joint1="pip" joint2="dip" polycoef="0 0.5 0 0 0"/></equality>
</mujoco>
