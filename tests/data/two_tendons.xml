<!-- A small tendon-driven body for the tests of body=mjcf: one hinge, two antagonist
     tendons, each pulled by a motor (as myo-sim's motorfinger: ctrlrange -1 0), 10 N each. -->
<mujoco model="two_tendons">
  <compiler angle="radian"/>
  <option timestep="0.005"/>
  <worldbody>
    <site name="a" pos="0.05 0 0.1"/>
    <site name="b" pos="-0.05 0 0.1"/>
    <body name="link">
      <joint name="hinge" type="hinge" axis="0 1 0" range="-1 1" damping="0.05"/>
      <geom type="capsule" fromto="0 0 0 0 0 -0.3" size="0.02"/>
      <site name="c" pos="0.05 0 -0.1"/>
      <site name="d" pos="-0.05 0 -0.1"/>
    </body>
  </worldbody>
  <tendon>
    <spatial name="front"><site site="a"/><site site="c"/></spatial>
    <spatial name="back"><site site="b"/><site site="d"/></spatial>
  </tendon>
  <actuator>
    <motor name="pull_front" tendon="front" ctrlrange="-1 0" gear="10"/>
    <motor name="pull_back" tendon="back" ctrlrange="-1 0" gear="10"/>
  </actuator>
</mujoco>
