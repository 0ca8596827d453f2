<!-- The book acrobot (Sutton & Barto), matching empowerment.systems.double_pendulum():
     m1 = m2 = 1 kg, l1 = 1 m, lc1 = lc2 = 0.5 m, I1 = I2 = 1 kg m^2 about each link's centre of
     mass, g = 9.8 m/s^2, torque |a| <= 1 N m at the middle joint (elbow) only, the shoulder a
     free pivot, no damping.

     Convention: the pose written here (qpos = 0) is both links UPRIGHT, and qpos = (theta1,
     theta2) are the built-in's angles with the same signs: theta1 of link 1 from the upright
     vertical, theta2 of link 2 relative to link 1, both hinges about +y, so the elbow is at
     l1 (sin theta1, 0, cos theta1) and link 2's centre of mass at that plus
     lc2 (sin(theta1 + theta2), 0, cos(theta1 + theta2)) (x right, z up), as in the built-in.
     Hanging is qpos = (pi, 0).

     Explicit inertials (MuJoCo would otherwise compute the inertia from the geoms): only the
     moment about the hinge axis (y) enters a planar motion; the other two are set equal to it.
     The geoms are drawn only (no mass, no contacts). RK4 at 0.01 s: one MuJoCo step equals
     one step of empowerment.discretize(double_pendulum(), dt=0.01, method="rk4") to rounding. -->
<mujoco model="acrobot">
  <compiler angle="radian" inertiafromgeom="false"/>
  <option timestep="0.01" integrator="RK4" gravity="0 0 -9.8">
    <flag contact="disable"/>
  </option>
  <worldbody>
    <light pos="0 -4 4" dir="0 1 -1"/>
    <body name="link1" pos="0 0 0">
      <joint name="theta1" type="hinge" axis="0 1 0" damping="0" armature="0"/>
      <inertial pos="0 0 0.5" mass="1" diaginertia="1 1 1"/>
      <geom type="capsule" fromto="0 0 0 0 0 1" size="0.04" mass="0" contype="0" conaffinity="0"/>
      <body name="link2" pos="0 0 1">
        <joint name="theta2" type="hinge" axis="0 1 0" damping="0" armature="0"/>
        <inertial pos="0 0 0.5" mass="1" diaginertia="1 1 1"/>
        <geom type="capsule" fromto="0 0 0 0 0 1" size="0.04" mass="0" contype="0" conaffinity="0"/>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="elbow" joint="theta2" gear="1" ctrllimited="true" ctrlrange="-1 1"/>
  </actuator>
</mujoco>
