<!-- Cart-pole matching empowerment.systems.cart_pole(): cart M = 1 kg on a frictionless,
     unbounded rail along x, pole a point mass m = 0.1 kg on a massless rod of l = 0.5 m,
     g = 9.81 m/s^2, horizontal force |a| <= 1 N on the cart, no damping.

     Convention: the pose written here (qpos = 0) is the pole UPRIGHT, and qpos = (x, theta) are
     the built-in's coordinates with the same signs: x the cart position, theta the pole's angle
     from the upright vertical, with the hinge axis -y so that the pole's mass is at
     (x - l sin theta, 0, l cos theta) (x right, z up): theta > 0 leans the pole towards -x and
     a > 0 pushes the cart towards +x, as in the built-in. Hanging is qpos = (0, pi).
     The state (qpos, qvel) = (x, theta, x_dot, theta_dot) is the built-in's state order.

     Explicit inertials (MuJoCo would otherwise compute them from the geoms): the cart's
     rotational inertia does not enter (it only slides); the pole's 1e-12 kg m^2 stands for a
     point mass (MuJoCo refuses exactly zero). The geoms are drawn only (no mass, no contacts).
     RK4 at 0.01 s: one MuJoCo step equals one step of
     empowerment.discretize(cart_pole(), dt=0.01, method="rk4") to rounding. -->
<mujoco model="cart-pole">
  <compiler angle="radian" inertiafromgeom="false"/>
  <option timestep="0.01" integrator="RK4" gravity="0 0 -9.81">
    <flag contact="disable"/>
  </option>
  <worldbody>
    <light pos="0 -4 4" dir="0 1 -1"/>
    <geom name="rail" type="capsule" fromto="-3 0 0 3 0 0" size="0.01" mass="0" contype="0" conaffinity="0"/>
    <body name="cart" pos="0 0 0">
      <joint name="x" type="slide" axis="1 0 0" damping="0" armature="0"/>
      <inertial pos="0 0 0" mass="1" diaginertia="0.01 0.01 0.01"/>
      <geom type="box" size="0.15 0.1 0.05" mass="0" contype="0" conaffinity="0"/>
      <body name="pole" pos="0 0 0">
        <joint name="theta" type="hinge" axis="0 -1 0" damping="0" armature="0"/>
        <inertial pos="0 0 0.5" mass="0.1" diaginertia="1e-12 1e-12 1e-12"/>
        <geom type="capsule" fromto="0 0 0 0 0 0.5" size="0.01" mass="0" contype="0" conaffinity="0"/>
        <geom type="sphere" pos="0 0 0.5" size="0.04" mass="0" contype="0" conaffinity="0"/>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="force" joint="x" gear="1" ctrllimited="true" ctrlrange="-1 1"/>
  </actuator>
</mujoco>
