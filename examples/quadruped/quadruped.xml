<!-- A small quadruped written for hypermorl_ros's robot-file example: a box torso on four
     two-joint legs (hip and knee, both pitching in the sagittal plane), a free root joint,
     motors on all eight joints.  About 5 kg, 0.5 m long. -->
<mujoco model="quadruped">
  <compiler angle="degree"/>
  <option timestep="0.005" integrator="implicitfast"/>
  <default>
    <joint type="hinge" axis="0 1 0" damping="0.3" armature="0.01" limited="true" stiffness="6"/>
    <geom condim="3" friction="1.0 0.02 0.01" density="400" rgba="0.8 0.6 0.4 1"/>
    <motor ctrllimited="true" ctrlrange="-1 1" gear="12"/>
  </default>
  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.2 0.3 0.4" rgb2="0.1 0.2 0.3"
             width="300" height="300"/>
    <material name="grid" texture="grid" texrepeat="40 40" reflectance="0.1"/>
  </asset>
  <worldbody>
    <light pos="0 0 3" dir="0 0 -1" directional="true"/>
    <geom name="floor" type="plane" size="60 60 0.1" material="grid"/>
    <body name="torso" pos="0 0 0.36">
      <freejoint name="root"/>
      <camera name="track" mode="trackcom" pos="0 -1.6 0.5" xyaxes="1 0 0 0 0.3 1"/>
      <geom name="torso" type="box" size="0.25 0.1 0.04"/>
      <body name="front_left_thigh" pos="0.22 0.13 0">
        <joint name="front_left_hip" range="-70 70"/>
        <geom type="capsule" fromto="0 0 0 0 0 -0.16" size="0.022"/>
        <body name="front_left_shin" pos="0 0 -0.16">
          <joint name="front_left_knee" range="-120 10"/>
          <geom type="capsule" fromto="0 0 0 0.03 0 -0.15" size="0.018"/>
        </body>
      </body>
      <body name="front_right_thigh" pos="0.22 -0.13 0">
        <joint name="front_right_hip" range="-70 70"/>
        <geom type="capsule" fromto="0 0 0 0 0 -0.16" size="0.022"/>
        <body name="front_right_shin" pos="0 0 -0.16">
          <joint name="front_right_knee" range="-120 10"/>
          <geom type="capsule" fromto="0 0 0 0.03 0 -0.15" size="0.018"/>
        </body>
      </body>
      <body name="hind_left_thigh" pos="-0.22 0.13 0">
        <joint name="hind_left_hip" range="-70 70"/>
        <geom type="capsule" fromto="0 0 0 0 0 -0.16" size="0.022"/>
        <body name="hind_left_shin" pos="0 0 -0.16">
          <joint name="hind_left_knee" range="-10 120"/>
          <geom type="capsule" fromto="0 0 0 -0.03 0 -0.15" size="0.018"/>
        </body>
      </body>
      <body name="hind_right_thigh" pos="-0.22 -0.13 0">
        <joint name="hind_right_hip" range="-70 70"/>
        <geom type="capsule" fromto="0 0 0 0 0 -0.16" size="0.022"/>
        <body name="hind_right_shin" pos="0 0 -0.16">
          <joint name="hind_right_knee" range="-10 120"/>
          <geom type="capsule" fromto="0 0 0 -0.03 0 -0.15" size="0.018"/>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="front_left_hip" joint="front_left_hip"/>
    <motor name="front_left_knee" joint="front_left_knee"/>
    <motor name="front_right_hip" joint="front_right_hip"/>
    <motor name="front_right_knee" joint="front_right_knee"/>
    <motor name="hind_left_hip" joint="hind_left_hip"/>
    <motor name="hind_left_knee" joint="hind_left_knee"/>
    <motor name="hind_right_hip" joint="hind_right_hip"/>
    <motor name="hind_right_knee" joint="hind_right_knee"/>
  </actuator>
</mujoco>
