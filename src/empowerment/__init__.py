"""empowerment: information-theoretic intrinsic motivation for dynamical control systems.

Linear-response generalized empowerment (Tiomkin, Nemenman, Polani & Tishby, "Intrinsic
Motivation in Dynamical Control Systems"): linearize the discretized dynamics around the
action-free trajectory, treat the response of future states to past actions as a linear
Gaussian channel, and water-fill its gains under an action-energy budget P.

Quick start::

    import jax; jax.config.update("jax_enable_x64", True)
    import empowerment as emp
    pend = emp.discretize(emp.systems.pendulum(), dt=1e-3)       # RK4 steps of 1 ms
    emp.empowerment(pend, [0.0, 0.0], T_e=pend.steps(0.5), power=1.0)   # nats
"""

from . import compile_cache, distributed, sharding, systems
from ._checks import EmpowermentError, NonFiniteDynamicsError
from ._version import __version__
from .capacity import (
    WaterFilling,
    capacity_from_gains,
    gaussian_channel_capacity,
    to_units,
    water_filling,
    whitened_gains,
)
from .compile_cache import enable as enable_compile_cache
from .discretize import discretize, euler_step, rk4_step
from .devices import use_cpu_cores
from .experiments.landscape_files import labelled_landscape
from .landscape import landscape, state_grid
from .measure_spec import MeasureSpec, from_script_units
from .linearize import Linearization, finite_difference_jacobian, linearize, nominal_trajectory, step_jacobians
from .lyapunov import controlled_lyapunov_spectrum, lyapunov_spectrum
from .measures import (
    MEASURES,
    channel_gains,
    check_window,
    controlled_lyapunov,
    empowerment,
    generalized_empowerment,
    kicked_cef,
    measure,
    named_window,
)
from .nonlinear import ChannelCheck, nonlinear_channel, relative_gap_function
from .response import (
    final_state_gramians,
    final_state_response,
    information_matrix,
    observed_noise_covariance,
    sensitivity_matrix,
)
from .systems import BlackBoxSystem, ControlSystem, DiscreteSystem, as_black_box, discrete_map
from .stability import Stability, closed_loop_stability, stability_sweep

__all__ = [
    "BlackBoxSystem", "ChannelCheck", "ControlSystem", "DiscreteSystem", "EmpowermentError", "Linearization",
    "MEASURES", "MeasureSpec", "NonFiniteDynamicsError", "WaterFilling", "as_black_box", "capacity_from_gains",
    "channel_gains", "check_window", "closed_loop_stability", "compile_cache", "controlled_lyapunov", "controlled_lyapunov_spectrum",
    "discrete_map", "discretize", "distributed", "empowerment", "enable_compile_cache", "euler_step", "final_state_gramians",
    "final_state_response", "finite_difference_jacobian", "from_script_units", "gaussian_channel_capacity",
    "generalized_empowerment", "information_matrix", "kicked_cef", "labelled_landscape", "landscape", "linearize",
    "lyapunov_spectrum", "measure", "named_window", "nominal_trajectory", "nonlinear_channel",
    "observed_noise_covariance", "relative_gap_function", "rk4_step", "sensitivity_matrix", "sharding", "Stability", "stability_sweep", "state_grid",
    "step_jacobians", "systems", "to_units", "use_cpu_cores", "water_filling", "whitened_gains",
]
