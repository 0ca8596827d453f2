"""IPOPT through CasADi for an NLP whose pieces are NumPy callables (here JAX-compiled).

    min_z f(z)   subject to   g(z) = 0,   lbx <= z <= ubx

The objective and the constraints enter CasADi as `casadi.Callback`s that also provide their
exact Jacobians (the gradient of f, and the sparse Jacobian of g with its sparsity pattern given,
else CasADi would take it as dense); the Hessian of the Lagrangian is IPOPT's limited-memory
quasi-Newton update (the caller's options). An iteration callback records f at every IPOPT
iterate and lets the caller stop the solve. CasADi (its wheel bundles IPOPT) is imported only
here, when a solver is built: the `plan` extra.
"""

from __future__ import annotations

import functools
from typing import Any, Callable

import numpy as np

from ._checks import EmpowermentError


def casadi() -> Any:
    """The `casadi` module, or an `EmpowermentError` naming the extra that installs it."""
    try:
        import casadi as ca
    except ImportError:
        raise EmpowermentError("the trajectory maximizer needs CasADi (it bundles IPOPT): "
                               "pip install empowerment[plan]") from None
    return ca


def _vector(arg) -> np.ndarray:
    return np.asarray(arg.full() if hasattr(arg, "full") else arg, float).ravel()


@functools.lru_cache(maxsize=1)
def _classes():
    """The callback classes (their base class exists only once CasADi is imported)."""
    ca = casadi()
    return _function_class(ca, _jacobian_class(ca)), _iteration_class(ca)


def _jacobian_class(ca):
    class Jacobian(ca.Callback):
        # Inputs: z and the nominal output (structurally empty, not used); output: the Jacobian.
        def __init__(self, name, n, nominal_rows, out_sp, fn, opts):
            ca.Callback.__init__(self)
            self.n, self.nominal_rows, self.out_sp, self.fn = n, nominal_rows, out_sp, fn
            self.construct(name, opts)

        def get_n_in(self):
            return 2

        def get_n_out(self):
            return 1

        def get_sparsity_in(self, i):
            return ca.Sparsity.dense(self.n, 1) if i == 0 else ca.Sparsity(self.nominal_rows, 1)

        def get_sparsity_out(self, i):
            return self.out_sp

        def eval(self, arg):
            return [ca.DM(self.out_sp, self.fn(_vector(arg[0])))]

    return Jacobian


def _function_class(ca, Jacobian):
    class Function(ca.Callback):
        # One input z (n,), one dense output (out_rows,), with an exact Jacobian of sparsity jac_sp.
        def __init__(self, name, n, out_rows, fn, jac_sp, jac_fn, opts):
            ca.Callback.__init__(self)
            self.n, self.out_rows, self.fn, self.jac_sp, self.jac_fn = n, out_rows, fn, jac_sp, jac_fn
            self.construct(name, opts)

        def get_n_in(self):
            return 1

        def get_n_out(self):
            return 1

        def get_sparsity_in(self, i):
            return ca.Sparsity.dense(self.n, 1)

        def get_sparsity_out(self, i):
            return ca.Sparsity.dense(self.out_rows, 1)

        def eval(self, arg):
            return [ca.DM(self.fn(_vector(arg[0])))]

        def has_jacobian(self):
            return True

        def has_jac_sparsity(self, oind, iind):
            return True

        def get_jac_sparsity(self, oind, iind, symmetric):
            return self.jac_sp

        def get_jacobian(self, name, inames, onames, opts):
            self._jacobian = Jacobian(name, self.n, self.out_rows, self.jac_sp, self.jac_fn, opts)  # kept alive
            return self._jacobian

    return Function


def _iteration_class(ca):
    class Iteration(ca.Callback):
        # After each IPOPT iteration: `on_iteration(f, z)`; a true return value stops IPOPT.
        def __init__(self, n, m, on_iteration):
            ca.Callback.__init__(self)
            self.n, self.m, self.on_iteration = n, m, on_iteration
            self.construct("trajectory_iteration", {})

        def get_n_in(self):
            return ca.nlpsol_n_out()

        def get_n_out(self):
            return 1

        def get_name_in(self, i):
            return ca.nlpsol_out(i)

        def get_name_out(self, i):
            return "ret"

        def get_sparsity_in(self, i):
            name = ca.nlpsol_out(i)
            if name == "f":
                return ca.Sparsity.dense(1, 1)
            if name in ("x", "lam_x"):
                return ca.Sparsity.dense(self.n, 1)
            if name in ("g", "lam_g"):
                return ca.Sparsity.dense(self.m, 1)
            return ca.Sparsity.dense(0, 1)  # lam_p: the NLP has no parameters

        def eval(self, arg):
            f = float(arg[ca.nlpsol_out().index("f")])
            stop = self.on_iteration(f, _vector(arg[ca.nlpsol_out().index("x")]))
            return [1 if stop else 0]  # CasADi: nonzero stops IPOPT

    return Iteration


class Solver:
    """An IPOPT solver of one NLP, built once (see the module docstring).

    **Arguments:**

    - `n`, `m`: the numbers of variables and of equality constraints.
    - `sparsity`: `(rows, cols)` of the constraint Jacobian's nonzeros.
    - `objective(z) -> float`, `gradient(z) -> (n,)`: f and its exact gradient.
    - `constraints(z) -> (m,)`, `jacobian(z) -> (nnz,)`: g and its nonzeros, in the order of
      `sparsity`.
    - `options`: IPOPT's options by name (e.g. `hessian_approximation`, `max_iter`, `tol`).
    - `on_iteration(f, z) -> bool`: called after each iteration; True stops the solve.

    `solve(z0, lbx, ubx)` returns `(z, stats)`; `functions` are the objective's and the
    constraints' callbacks as IPOPT sees them (for tests)."""

    def __init__(self, n: int, m: int, sparsity: tuple[np.ndarray, np.ndarray], objective: Callable,
                 gradient: Callable, constraints: Callable, jacobian: Callable, options: dict,
                 on_iteration: Callable[[float, np.ndarray], bool]):
        ca = casadi()
        Function, Iteration = _classes()
        rows, cols = sparsity
        order = np.lexsort((rows, cols))  # CasADi stores nonzeros column by column
        colind = np.searchsorted(cols[order], np.arange(n + 1)).astype(np.int64)
        jac_sp = ca.Sparsity(m, n, colind.tolist(), rows[order].astype(np.int64).tolist())
        self.functions = (
            Function("trajectory_f", n, 1, objective, ca.Sparsity.dense(1, n), gradient, {"enable_fd": False}),
            Function("trajectory_g", n, m, constraints, jac_sp, lambda z: jacobian(z)[order], {"enable_fd": False}))
        z = ca.MX.sym("z", n)
        nlp = {"x": z, "f": self.functions[0](z), "g": self.functions[1](z)}
        self._iteration = Iteration(n, m, on_iteration)
        opts = {**{"ipopt." + k: v for k, v in options.items()}, "print_time": False, "calc_lam_p": False,
                "iteration_callback": self._iteration}
        self._solver = ca.nlpsol("trajectory", "ipopt", nlp, opts)

    def solve(self, z0: np.ndarray, lbx: np.ndarray, ubx: np.ndarray) -> tuple[np.ndarray, dict]:
        """IPOPT from `z0` within the box [lbx, ubx], g(z) = 0: the answer z (n,) and IPOPT's
        statistics (`return_status`, `iter_count`, `success`, ...)."""
        sol = self._solver(x0=z0, lbx=lbx, ubx=ubx, lbg=0.0, ubg=0.0)
        return np.asarray(sol["x"].full(), float).ravel(), self._solver.stats()
