<!-- Single pendulum matching empowerment.systems.pendulum() (m = 1 kg point mass, l = 1 m,
     g = 9.81 m/s^2, torque |a| <= 1 N m at the pivot, no damping).

     Convention: the pose written here (qpos = 0) is UPRIGHT, so qpos[0] is the built-in
     theta (angle from the upright vertical) with the same sign: the hinge axis is +y, and
     rotating by theta about +y carries the mass from (0, 0, l) to l (sin theta, 0, cos theta),
     giving theta'' = (g/l) sin theta + a/(m l^2) exactly as the built-in. Hanging is qpos = pi.

     The mass is an explicit point inertial (MuJoCo would otherwise compute inertia from the
     geoms; it refuses an exactly zero inertia, so 1e-12 kg m^2 stands for zero, a relative
     change of 1e-12 in m l^2); the geoms are drawn only (no contacts, no mass). RK4 at 0.01 s: MuJoCo's RK4 with
     no constraints is the classical RK4 step, so one MuJoCo step equals one step of
     empowerment.discretize(pendulum(), dt=0.01, method="rk4") to rounding. -->
<mujoco model="pendulum">
  <compiler angle="radian" inertiafromgeom="false"/>
  <option timestep="0.01" integrator="RK4" gravity="0 0 -9.81">
    <flag contact="disable"/>
  </option>
  <worldbody>
    <light pos="0 -3 3" dir="0 1 -1"/>
    <body name="pole" pos="0 0 0">
      <joint name="theta" type="hinge" axis="0 1 0" damping="0" armature="0"/>
      <inertial pos="0 0 1" mass="1" diaginertia="1e-12 1e-12 1e-12"/>
      <geom type="capsule" fromto="0 0 0 0 0 1" size="0.02" mass="0" contype="0" conaffinity="0"/>
      <geom type="sphere" pos="0 0 1" size="0.06" mass="0" contype="0" conaffinity="0"/>
    </body>
  </worldbody>
  <actuator>
    <motor name="torque" joint="theta" gear="1" ctrllimited="true" ctrlrange="-1 1"/>
  </actuator>
</mujoco>
