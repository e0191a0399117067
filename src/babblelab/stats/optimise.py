"""BFGS whose inverse-Hessian update costs O(n²) instead of O(n³).

SciPy's BFGS updates its inverse Hessian H as (I − ρsyᵀ) H (I − ρysᵀ) + ρssᵀ with two dense
matrix products, O(n³) per iteration: for the mixed logit of a few hundred participants (four
variational parameters each) that is minutes. Expanded, the same update is two rank-one terms,
H + s(c·s − ρv)ᵀ − ρvsᵀ with v = Hy and c = ρ + ρ²·yᵀv, which is O(n²). Everything else (start,
line search, stopping rules) is SciPy's, so the iterates agree with SciPy's BFGS up to rounding.
The line search is SciPy's algorithm, written in :mod:`babblelab.stats.line_search`, because
SciPy offers it only under private names. Pass :func:`bfgs` as ``method`` to
``scipy.optimize.minimize``.
"""

from __future__ import annotations

import inspect
from collections.abc import Callable

import numpy as np
from scipy.optimize import OptimizeResult

from babblelab import kernels
from babblelab.kernels import kernel
from babblelab.stats.line_search import LineSearchError, strong_wolfe_step

# SciPy's own fallback when yᵀs is exactly 0 (a step that taught nothing about curvature).
_RHO_WHEN_FLAT = 1000.0


def bfgs(fun: Callable, x0, args=(), jac: Callable | None = None, callback=None, gtol: float = 1e-5,
         maxiter: int | None = None, c1: float = 1e-4, c2: float = 0.9, **_unused) -> OptimizeResult:
    """Minimise ``fun`` from ``x0`` with its gradient ``jac``; stops when the largest gradient
    component is at most ``gtol`` (SciPy's BFGS default rule). The result counts the evaluations
    of f and ∇f (``nfev``, ``njev``), as SciPy's does. ``callback`` is called after every
    iteration as SciPy calls it: with ``intermediate_result`` (x and fun) when that is its one
    parameter, else with x; raising StopIteration stops the search (status 99)."""
    if jac is None:
        raise ValueError("this BFGS needs the gradient (jac)")
    calls = [0, 0]

    def value_of(x):
        calls[0] += 1
        return fun(x, *args)

    def gradient_of(x):
        calls[1] += 1
        return jac(x, *args)

    x = np.asarray(x0, dtype=float).ravel().copy()
    limit = 200 * len(x) if maxiter is None else maxiter
    value, gradient = value_of(x), gradient_of(x)
    inverse_hessian = np.eye(len(x))
    report = _reporter(callback)
    previous_value = value + np.linalg.norm(gradient) / 2  # so the first step has length about 1
    iterations, status = 0, 0
    while np.max(np.abs(gradient)) > gtol and iterations < limit:
        direction = -(inverse_hessian @ gradient)
        try:
            found = strong_wolfe_step(value_of, gradient_of, x, direction, gradient, value, previous_value,
                                      c1=c1, c2=c2, amin=1e-100, amax=1e100)
        except LineSearchError:
            status = 2
            break
        previous_value, value = value, found.value
        moved = found.size * direction
        x = x + moved
        new_gradient = gradient_of(x) if found.gradient is None else found.gradient
        change, gradient = new_gradient - gradient, new_gradient
        iterations += 1
        if report is not None and not report(x, value):
            status = 99
            break
        if np.max(np.abs(gradient)) <= gtol:
            break
        if not moved.any():  # a zero step: nothing left to learn from
            break
        if not np.isfinite(value):
            status = 2
            break
        _update_inverse_hessian(inverse_hessian, moved, change)
    return _result(x, value, gradient, iterations, limit, status, calls)


def _update_inverse_hessian(inverse_hessian: np.ndarray, moved: np.ndarray, change: np.ndarray) -> None:
    """The BFGS update of H in place, as two rank-one terms."""
    curvature = float(change @ moved)
    rho = _RHO_WHEN_FLAT if curvature == 0.0 else 1.0 / curvature
    projected = inverse_hessian @ change
    scale = rho + rho * rho * float(change @ projected)
    inverse_hessian += np.outer(moved, scale * moved - rho * projected)
    inverse_hessian -= np.outer(rho * projected, moved)


def _reporter(callback: Callable | None) -> Callable[[np.ndarray, float], bool] | None:
    """The callback in SciPy's two conventions, as a function that says whether to go on."""
    if callback is None:
        return None
    try:
        wants_result = list(inspect.signature(callback).parameters) == ["intermediate_result"]
    except (TypeError, ValueError):  # a builtin without a signature takes x
        wants_result = False

    def report(x: np.ndarray, value: float) -> bool:
        try:
            if wants_result:
                callback(intermediate_result=OptimizeResult(x=x.copy(), fun=value))
            else:
                callback(x.copy())
        except StopIteration:
            return False
        return True

    return report


def _result(x, value, gradient, iterations: int, limit: int, status: int, calls: list[int]) -> OptimizeResult:
    if status == 0 and iterations >= limit:
        status = 1
    elif status == 0 and (np.isnan(value) or np.isnan(x).any() or np.isnan(gradient).any()):
        status = 3
    message = {0: "Optimization terminated successfully.", 1: "Maximum number of iterations has been exceeded.",
               2: "Desired error not necessarily achieved due to precision loss.",
               3: "NaN result encountered.", 99: "`callback` raised `StopIteration`."}[status]
    return OptimizeResult(x=x, fun=value, jac=gradient, nit=iterations, nfev=calls[0], njev=calls[1], status=status,
                          success=status == 0, message=message)


def summed_gradient_glm():
    """statsmodels' BinomialBayesMixedGLM with the same ELBO and a cheaper gradient, both made in
    one pass over the quadrature nodes.

    - The gradient sums the per-trial weights over the Gauss–Legendre nodes first and does each
      sparse product once (statsmodels does one per node); each term is linear in the node's
      weights, so this is statsmodels' gradient up to rounding.
    - The optimisers ask for the ELBO and then its gradient at the same point, and both need the
      same linear predictor and the same exponentials at every node: they are made once, and the
      gradient is kept for the call that follows. Every value is made by the same floating-point
      operations as before, so the ELBO is statsmodels' to the bit and a fit is the same fit.
    Built on call: statsmodels is imported only when a model is fitted."""
    from statsmodels.genmod.bayes_mixed_glm import BinomialBayesMixedGLM, glw

    class SummedGradientGLM(BinomialBayesMixedGLM):
        _last_point: tuple[bytes, bytes] | None = None
        evaluations = 0
        after_evaluation: Callable[[int], None] | None = None  # hears the count after each new point

        def vb_elbo(self, vb_mean, vb_sd):
            return self._elbo_and_gradient(vb_mean, vb_sd)[0]

        def vb_elbo_grad(self, vb_mean, vb_sd):
            mean_grad, sd_grad = self._elbo_and_gradient(vb_mean, vb_sd)[1]
            return mean_grad.copy(), sd_grad.copy()  # fit_vb scales the SD gradient in place

        def _elbo_and_gradient(self, vb_mean, vb_sd):
            point = (vb_mean.tobytes(), vb_sd.tobytes())
            if self._last_point != point:
                self._last_value = self._evaluate(vb_mean, vb_sd)
                self._last_point = point
                self.evaluations += 1
                if self.after_evaluation is not None:
                    self.after_evaluation(self.evaluations)
            return self._last_value

        def _evaluate(self, vb_mean, vb_sd):
            if not hasattr(self, "_transposed"):
                vc_t = self.exog_vc.T.tocsr()
                # the outcome's products are the same at every point: made once, by the same operations
                self._transposed = (vc_t, self.exog_vc2.T.tocsr(), self.exog**2, self.endog @ self.exog,
                                    vc_t @ self.endog)
            vc_t, vc2_t, exog2, endog_fixed, endog_random = self._transposed
            fep_mean, vcp_mean, vc_mean = self._unpack(vb_mean)
            fep_sd, vcp_sd, vc_sd = self._unpack(vb_sd)
            mean = np.dot(self.exog, fep_mean) + self.exog_vc.dot(vc_mean)
            variance = np.dot(exog2, fep_sd**2) + self.exog_vc2.dot(vc_sd**2)
            if not (np.isfinite(mean).all() and np.isfinite(variance).all()):
                # statsmodels' own code decides what trials with an infinite predictor give
                return super().vb_elbo(vb_mean, vb_sd), super().vb_elbo_grad(vb_mean, vb_sd)
            expected_log, u_sum, r_sum = _quadrature_sums(mean, np.sqrt(variance), self.rng, glw)
            elbo = ((expected_log / SQRT_2PI) * self.rng + self.endog * mean).sum()
            elbo += self._elbo_common(fep_mean, fep_sd, vcp_mean, vcp_sd, vc_mean, vc_sd)
            elbo = elbo + np.sum(np.log(fep_sd)) + np.sum(np.log(vcp_sd)) + np.sum(np.log(vc_sd))
            common = self._elbo_grad_common(fep_mean, fep_sd, vcp_mean, vcp_sd, vc_mean, vc_sd)
            fep_mean_grad = self.rng * (u_sum @ self.exog) + endog_fixed + common[0]
            vc_mean_grad = self.rng * (vc_t @ u_sum) + endog_random + common[4]
            fep_sd_grad = self.rng * (r_sum @ exog2) * fep_sd + common[1] + 1 / fep_sd
            vc_sd_grad = self.rng * (vc2_t @ r_sum) * vc_sd + common[5] + 1 / vc_sd
            return elbo, (np.concatenate((fep_mean_grad, common[2], vc_mean_grad)),
                          np.concatenate((fep_sd_grad, common[3] + 1 / vcp_sd, vc_sd_grad)))

    return SummedGradientGLM


SQRT_2PI = np.sqrt(2 * np.pi)
_QUADRATURE_BLOCK = 16384  # trials per pass: the node loop's dozen temporaries stay in cache


def _quadrature_sums(mean, sd, half_width: float, nodes) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per trial, over the Gauss–Legendre ``nodes`` (weight, position) on ±``half_width``: the
    weighted E log(1 − σ) terms of the ELBO, and the weights of the mean and SD gradients.

    The operations are statsmodels', in its order (``−log(1 + eᵗ)``; σ(t) as 1/(1 + e⁻ᵗ) where
    t > 0 and eᵗ/(1 + eᵗ) elsewhere), so each value is the same to the bit; a negated product is
    subtracted instead of added, which IEEE arithmetic rounds alike."""
    expected_log, mean_weights, sd_weights = np.zeros(len(mean)), np.zeros(len(mean)), np.zeros(len(mean))
    for start in range(0, len(mean), _QUADRATURE_BLOCK):
        block = slice(start, start + _QUADRATURE_BLOCK)
        _add_block(mean[block], sd[block], half_width, nodes,
                   expected_log[block], mean_weights[block], sd_weights[block])
    return expected_log, mean_weights, sd_weights


def _add_block(mean, sd, half_width, nodes, expected_log, mean_weights, sd_weights) -> None:
    """One block's share of :func:`_quadrature_sums`: compiled when numba runs (NumPy makes the
    exponentials and logarithms either way, so both give the same bits), else in NumPy."""
    if kernels.on(len(mean)):
        _add_block_compiled(mean, sd, half_width, nodes, expected_log, mean_weights, sd_weights)
    else:
        _add_block_numpy(mean, sd, half_width, nodes, expected_log, mean_weights, sd_weights)


def _add_block_compiled(mean, sd, half_width, nodes, expected_log, mean_weights, sd_weights) -> None:
    predictor, negated, exponential, exponential_of_negated, one_plus, log_one_plus = (
        np.empty(len(mean)) for _ in range(6))
    for weight, position in nodes:
        z = half_width * position
        _predictors(mean, sd, z, predictor, negated)
        np.add(1, np.exp(predictor, out=exponential), out=one_plus)
        np.log(one_plus, out=log_one_plus)
        np.exp(negated, out=exponential_of_negated)
        _add_node(predictor, exponential, exponential_of_negated, one_plus, log_one_plus, sd, weight,
                  np.exp(-(z**2) / 2), weight * z, expected_log, mean_weights, sd_weights)


@kernel
def _predictors(mean, sd, z, predictor, negated):
    for i in range(len(mean)):
        predictor[i] = mean[i] + sd[i] * z
        negated[i] = -predictor[i]


@kernel
def _add_node(predictor, exponential, exponential_of_negated, one_plus, log_one_plus, sd, weight, density, weight_z,
              expected_log, mean_weights, sd_weights):
    """The NumPy block's operations after the exponentials, one trial at a time, in its order."""
    for i in range(len(predictor)):
        expected_log[i] -= (log_one_plus[i] * weight) * density
        if predictor[i] > 0:
            sigmoid = 1 / (1 + exponential_of_negated[i])
        else:
            sigmoid = exponential[i] / one_plus[i]
        sigmoid = (sigmoid * density) / SQRT_2PI
        mean_weights[i] -= sigmoid * weight
        sd_weights[i] -= (sigmoid / sd[i]) * weight_z


def _add_block_numpy(mean, sd, half_width, nodes, expected_log, mean_weights, sd_weights) -> None:
    predictor, exponential, one_plus, scratch, sigmoid = (np.empty(len(mean)) for _ in range(5))
    for weight, position in nodes:
        z = half_width * position
        density = np.exp(-(z**2) / 2)
        np.add(mean, np.multiply(sd, z, out=predictor), out=predictor)
        np.add(1, np.exp(predictor, out=exponential), out=one_plus)
        np.multiply(np.multiply(np.log(one_plus, out=scratch), weight, out=scratch), density, out=scratch)
        np.subtract(expected_log, scratch, out=expected_log)
        np.divide(1, np.add(1, np.exp(np.negative(predictor, out=scratch), out=scratch), out=scratch), out=scratch)
        np.divide(exponential, one_plus, out=sigmoid)
        np.copyto(sigmoid, scratch, where=predictor > 0)
        np.divide(np.multiply(sigmoid, density, out=sigmoid), SQRT_2PI, out=sigmoid)
        np.subtract(mean_weights, np.multiply(sigmoid, weight, out=scratch), out=mean_weights)
        np.multiply(np.divide(sigmoid, sd, out=sigmoid), weight * z, out=sigmoid)
        np.subtract(sd_weights, sigmoid, out=sd_weights)
