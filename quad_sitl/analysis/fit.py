"""Fit one effect of the library to a log, and write the improved model file.

    res = fit_effect(ld, model, "ground_effect")   # params +- stderr, correlations, held-out RMS
    write_model(res["model"], "m2.toml", fitted=res)

The effect is always evaluated through the model (``Model.with_effect(...).predict``): the
same hook code as the simulation. Parameters come from ``scipy.optimize.least_squares``
(bounds from the effect's EffectParam, robust loss soft_l1, x_scale='jac') on the
equation-error residual of the airborne samples, each channel scaled by the robust spread
of the current model's residual. Statistics:

* stderr: Gauss-Newton covariance (J^T W J)^-1 s^2 at the solution (W: soft_l1 weights),
  inflated by the residual correlation time (the samples are not independent), and never
  below the delete-a-block jackknife over the K held-out folds (``stderr_blocks``): what
  the model lacks makes the time blocks disagree, which the residual's noise cannot show;
* delta_bic: sum over channels of n_eff,c log(RSS0_c / RSS1_c) - p log(sum n_eff,c), with
  n_eff,c = n / tau_c and tau_c the integrated autocorrelation time of the fitted residual;
* explained: share of the residual energy removed (per channel, and in total with each
  channel in units of its noise floor, so channels with structure dominate);
  heldout_explained is the same share on the held-out blocks (the ranking score);
* error_drop: 1 - RMS_after / RMS_before on HELD-OUT time blocks (K contiguous folds; the
  fold's parameters are one weighted Gauss-Newton step from the full fit using the other
  folds only, and its held-out residual is linearised about the fit: both exact for effects
  linear in their parameters, second order otherwise), over the effect's channels.

Speed: the fit runs on a 50 Hz copy of the log, motor lag on a 100 Hz copy (see
quad_sitl.analysis.fit_data). Vibration is a sensor effect with no low-pass signature: it
is fitted in the spectrum and as a phase-tracked waveform (vibration_fit.fit_vibration), on the
log's own rate (a 50 Hz copy would fold an 83 Hz line to 17 Hz), or on the IMU batch sampler's
bursts where the IMU records are slower than the line needs.
"""

from __future__ import annotations

import math
from datetime import date
from pathlib import Path

import numpy as np

from quad_sitl.analysis.fit_data import FAST, K_FOLDS, FitData, Grid, airborne, jackknife_se, tau_samples  # noqa: F401
from quad_sitl.analysis.model import Model, load_model, model_toml
from quad_sitl.analysis.vibration_fit import fit_vibration
from quad_sitl.errors import InputError
from quad_sitl.params.files import atomic_write_text
from quad_sitl.sim.effects import REGISTRY
from quad_sitl.sim.effects.base import CHANNELS

F_SCALE = 3.0          # soft_l1 knee, in units of each channel's robust residual spread
SPECTRAL = ("vibration",)

# What is fitted per effect; the other parameters stay at `fixed` or the effect default.
# Geometric constants the user knows (rotor height, tether vertical rope, wind turbulence,
# vibration reference speed) are not fitted: they are not identifiable from these signals.
SPEC: dict[str, dict] = {
    # rotor_height_m is free: it also absorbs an offset of the log's height reference (the
    # EKF height near the ground is often a few cm off), which would otherwise bias k
    "ground_effect": {"free": ("k", "rotor_height_m")},
    "rotor_drag": {"free": ("k_d",)},
    "parasitic_drag": {"free": ("cd_xy", "cd_z")},
    "motor_lag": {"free": ("tau_s",)},
    "battery_sag": {"free": ("v_ref_v",)},
    "gyroscopic": {"free": ("j_r_kgm2",)},
    "cg_offset": {"free": ("dx_m", "dy_m"), "start": {"dx_m": 0.0, "dy_m": 0.0}},
    "motor_mismatch": {"free": ("eps1", "eps2", "eps3", "eps4"), "fixed": {"fail_motor": 0.0, "fail_factor": 1.0}},
    "tether": {"free": ("k_xy_n_m", "c_xy_n_s_m", "anchor_n_m", "anchor_e_m"),
               "fixed": {"k_z_n_m": 0.0, "c_z_n_s_m": 0.0, "line_length_m": 50.0},
               "start": {"k_xy_n_m": 0.2, "c_xy_n_s_m": 0.05}},
    "wind": {"free": ("speed_m_s", "direction_deg"), "periodic": ("direction_deg",),
             "fixed": {"turb_m_s": 0.0, "gust_m_s": 0.0},
             "starts": [{"direction_deg": d} for d in (0.0, 90.0, 180.0, 270.0)],
             "needs_any": ("rotor_drag", "parasitic_drag")},
    "vibration": {"free": ("accel_amp_m_s2", "gyro_amp_rad_s", "z_ratio", "rotating")},
    "thrust_scale": {"free": ("scale",)},
    "torque_scale": {"free": ("scale",)},
}


# --- one effect --------------------------------------------------------------------------------
def _param_table(name: str, base: dict | None):
    cls = REGISTRY[name]
    spec = SPEC.get(name, {"free": tuple(p.name for p in cls.params)})
    values = {p.name: p.default for p in cls.params}
    values.update(spec.get("start", {}))
    values.update(spec.get("fixed", {}))
    values.update(base or {})
    values.update(spec.get("fixed", {}))
    by = {p.name: p for p in cls.params}
    free = [by[k] for k in spec["free"]]
    return spec, values, free


def _fd_jac(fun, x, f, free):
    """Forward differences, step 1e-3 of each parameter's range (backwards at the upper bound)."""
    jac = np.empty((len(f), len(free)))
    for j, p in enumerate(free):
        h = 1e-3 * (p.hi - p.lo)
        xh = x.copy()
        xh[j] = x[j] + h if x[j] + h <= p.hi else x[j] - h
        jac[:, j] = (fun(xh) - f) / (xh[j] - x[j])
    return jac


class _Solver:
    """Residual and Jacobian for least_squares with as few model predictions as possible.

    The Jacobian comes from forward differences once (or a seed from an earlier round),
    then Broyden rank-one updates from the residuals least_squares evaluates anyway. If the
    first real step lands where the Jacobian said (the effect is linear in its parameters,
    as most are), the rest of the robust solve runs on that exact linear model, and the
    solution is checked against one more real prediction (``verify``)."""

    def __init__(self, fun, free, x0, seed=None, seed_exact=False):
        self.fun, self.free = fun, free
        self.x0 = np.asarray(x0, float).copy()
        self.f0 = fun(self.x0)
        self.jac = seed if seed is not None else _fd_jac(fun, self.x0, self.f0, free)
        self.exact = seed is None or seed_exact     # forward differences at x0
        self.linear = False
        self.cache = {self.x0.tobytes(): self.f0}
        self.x, self.fx = self.x0, self.f0

    def f(self, x):
        x = np.asarray(x, float)
        key = x.tobytes()
        if key in self.cache:
            return self.cache[key]
        if self.linear:
            return self.f0 + self.jac @ (x - self.x0)
        fx = self.fun(x)
        if self.exact and len(self.cache) == 1:
            lin = self.f0 + self.jac @ (x - self.x0)
            self.linear = float(np.sum((fx - lin) ** 2)) <= 1e-10 * float(np.sum((fx - self.f0) ** 2)) + 1e-300
        if len(self.cache) > 4:
            self.cache.pop(next(iter(self.cache)))
        self.cache[key] = fx
        return fx

    def __call__(self, x):
        x = np.asarray(x, float).copy()
        fx = self.f(x)
        if not self.linear and not np.array_equal(x, self.x):
            dx = x - self.x
            u = fx - self.fx - self.jac @ dx
            if float(u @ u) > 1e-10 * float(np.sum((fx - self.fx) ** 2)) + 1e-300:
                self.exact = False
            self.jac = self.jac + np.outer(u, dx / float(dx @ dx))
        self.x, self.fx = x, fx
        return self.jac

    def verify(self, x) -> bool:
        """After a linear solve: does the real model agree at the solution?"""
        if not self.linear:
            return True
        lin = self.f0 + self.jac @ (np.asarray(x, float) - self.x0)
        self.linear = False
        real = self.f(x)
        ok = float(np.sum((real - lin) ** 2)) <= 1e-8 * float(np.sum((real - self.f0) ** 2)) + 1e-300
        self.linear = ok
        return ok


def _joint_table(model: Model, joint: tuple):
    """The values of the effects ``joint`` of ``model``, and their free parameters in order."""
    tables, owner, free = {}, [], []
    for j in joint:
        _, tables[j], fj = _param_table(j, model.effects[j])
        free += fj
        owner += [j] * len(fj)
    return tables, owner, free


def joint_jacobian(grid: Grid, model: Model, joint: tuple) -> np.ndarray:
    """d prediction / d (free parameters of the effects ``joint`` of ``model``) at its values:
    (rows, 6, p), forward differences as _fd_jac. One per model and grid, shared by every
    candidate that fit_on_grid screens with those effects linearised."""
    from dataclasses import replace

    tables, owner, free = _joint_table(model, joint)
    x0 = np.array([tables[e][p.name] for e, p in zip(owner, free)])

    def pred(x):
        v = {e: dict(t) for e, t in tables.items()}
        for e, p, xi in zip(owner, free, x):
            v[e][p.name] = float(xi)
        return grid.pred(Model(replace(model.vehicle, effects={**model.vehicle.effects, **v}), model.name)).ravel()

    return _fd_jac(pred, x0, pred(x0), free).reshape(len(grid.rows), 6, -1)


def fit_on_grid(grid: Grid, model: Model, name: str, start: dict | None = None, prior: dict | None = None,
                joint: tuple = (), joint_jac: np.ndarray | None = None) -> dict:
    """Fit effect ``name`` on top of ``model`` (which must not have it); all statistics.

    ``prior``: this effect's fit from an earlier round (warm start: its Jacobian seeds the
    solver and its channels are the ones the effect can change). ``joint``: effects of
    ``model`` refitted together with it, all their free parameters free (the accepted
    effects of a diagnosis: a candidate fitted against their frozen values could only
    explain what they left, and one of them may have absorbed part of it). Their values
    and standard errors are in ``joint``; delta BIC counts only the candidate's parameters.
    ``joint_jac`` (joint_jacobian of the same model and grid): screen with the joint effects
    linearised about their values (one Gauss-Newton step in them: exact when they enter
    linearly and do not interact with the candidate), no model prediction spent on them."""
    from dataclasses import replace

    from scipy.optimize import least_squares

    spec, values, free = _param_table(name, start)
    periodic = set(spec.get("periodic", ()))
    if start is not None and any(min(values[p.name] - p.lo, p.hi - values[p.name]) < 1e-4 * (p.hi - p.lo)
                                 for p in free if p.name not in periodic):
        # a warm start on a bound (an earlier fit that found nothing) can be a dead end
        # (ground effect at k = 0 has no gradient in rotor height): start afresh
        spec, values, free = _param_table(name, None)
        prior = None
    joint = tuple(j for j in joint if j != name)
    before = tuple(prior.get("_joint_names", ())) if prior is not None else ()
    if prior is not None and before != joint and not (joint_jac is not None and joint[:len(before)] == before):
        prior = None        # its Jacobian has other columns (screening appends the new ones)
    tables, owner, jfree = _joint_table(model, joint)
    tables = {name: values, **tables}
    n_own = len(free)
    free, owner = free + jfree, [name] * n_own + owner
    periodic = {(e, q) for e in tables for q in SPEC.get(e, {}).get("periodic", ())}
    lb = np.array([p.lo for p in free])
    ub = np.array([p.hi for p in free])
    xj0 = np.array([tables[e][p.name] for e, p in zip(owner[n_own:], jfree)])
    proto = model.with_effect(name, values)         # validated once; variants share its constants
    cache: dict[bytes, np.ndarray] = {}

    def params(x) -> dict[str, dict]:
        v = {e: dict(t) for e, t in tables.items()}
        for e, p, xi in zip(owner, free, x):
            v[e][p.name] = float(xi)
        return v

    def pred(x):
        x = np.asarray(x, float)
        if joint_jac is not None:       # the joint effects linearised about the model's values
            x = np.concatenate([x[:n_own], xj0])
        key = x.tobytes()
        if key not in cache:
            if len(cache) > 6:
                cache.pop(next(iter(cache)))
            veh = replace(proto.vehicle, effects={**proto.vehicle.effects, **params(x)})
            cache[key] = grid.pred(Model(veh, proto.name))
        return cache[key]
    if joint_jac is not None:
        real = pred

        def pred(x):
            return real(x) + joint_jac @ (np.asarray(x, float)[n_own:] - xj0)

    inside = lambda x: np.clip(x, lb + 1e-9 * (ub - lb), ub - 1e-9 * (ub - lb))  # noqa: E731
    starts = [inside(np.array([tables[e][p.name] for e, p in zip(owner, free)]))]
    for st in spec.get("starts", ()) if start is None else ():
        starts.append(inside(np.array([st.get(p.name, values[p.name]) if e == name else tables[e][p.name]
                                       for e, p in zip(owner, free)])))
    base = grid.meas - grid.r0
    if prior is not None and "_channels" in prior:
        ch = prior["_channels"]
        seed = None if prior["_jac"] is None else prior["_jac"].astype(float)
        seed_exact = False
        extra = len(free) - prior["_n_cols"]
        if extra:       # effects accepted since: their channels and (linearised) columns join
            jj = joint_jac[:, :, joint_jac.shape[2] - extra:] / grid.scale[None, :, None]
            size = np.abs(jj).max(axis=(0, 2))
            wide = np.union1d(ch, np.flatnonzero(size > 1e-4 * max(size.max(), 1e-300)))
            if seed is not None:
                old = np.zeros((len(grid.rows), len(wide), seed.shape[1]))
                old[:, np.searchsorted(wide, ch)] = seed.reshape(len(grid.rows), len(ch), -1)
                seed = np.concatenate([old, -jj[:, wide]], axis=2).reshape(-1, len(free))
            ch = wide
    else:   # which channels can the effect change: the start and one step per parameter
        x0 = starts[0]
        full = lambda x: ((grid.meas - pred(x)) / grid.scale).ravel()  # noqa: E731
        j_all = _fd_jac(full, x0, full(x0), free).reshape(len(grid.rows), 6, -1)
        size = np.maximum(np.abs((pred(x0) - base) / grid.scale).max(0), np.abs(j_all).max(axis=(0, 2)))
        ch = np.flatnonzero(size > 1e-4 * max(size.max(), 1e-300))   # not touchdown smear
        seed = j_all[:, ch].reshape(-1, len(free)) if len(ch) else None
        seed_exact = True
    if not grid.resolved[ch].all():      # a channel the log cannot resolve never informs a fit
        keep = grid.resolved[ch]
        seed = None if seed is None else seed.reshape(len(grid.rows), len(ch), -1)[:, keep].reshape(-1, len(free))
        ch = ch[keep]
    if len(ch) == 0:
        ch = np.flatnonzero(grid.resolved)
        seed = None
    scale = grid.scale[ch]

    def fun(x):
        return ((grid.meas[:, ch] - pred(x)[:, ch]) / scale).ravel()

    if len(starts) > 1:
        costs = [np.sum(np.log1p((fun(x) / F_SCALE) ** 2)) for x in starts]
        starts = [starts[int(np.argmin(costs))]]
        seed = None
    opts = dict(bounds=(lb, ub), loss="soft_l1", f_scale=F_SCALE, x_scale="jac",
                max_nfev=30 + 10 * len(free), xtol=1e-5, ftol=1e-4, gtol=1e-6)
    solver = _Solver(fun, free, starts[0], seed, seed_exact)
    res = least_squares(solver.f, starts[0], jac=solver, **opts)
    if not solver.verify(res.x):       # not linear after all: solve on the real model from here
        res = least_squares(solver.f, res.x, jac=solver, **opts)
    x = res.x
    # reweight: each channel by the spread of ITS residual after the fit (the current
    # model's residual overweights channels the effect is about to explain), then re-solve
    # (skipped when the effect explains < 1 % of its channels: nothing to reweight for)
    r_fit = grid.meas[:, ch] - pred(x)[:, ch]
    if np.sum((r_fit / scale) ** 2) < 0.99 * np.sum((grid.r0[:, ch] / scale) ** 2):
        new_scale = np.maximum(1.4826 * np.median(np.abs(r_fit - np.median(r_fit, 0)), 0), grid.noise[ch])
        jac_x = solver.jac if solver.linear else None
        seed = None if jac_x is None else (jac_x.reshape(len(grid.rows), len(ch), -1)
                                           * (scale / new_scale)[None, :, None]).reshape(jac_x.shape)
        scale = new_scale
        solver = _Solver(fun, free, x, seed, seed is not None)
        x = least_squares(solver.f, x, jac=solver, **opts).x
        if not solver.verify(x):
            x = least_squares(solver.f, x, jac=solver, **opts).x
    for polish in range(3):
        f1 = fun(x)
        # the Jacobian at the solution: exact for a linear effect, else forward differences
        # (never least_squares' own: it is modified by the robust loss)
        J = solver.jac if solver.linear else _fd_jac(fun, x, f1, free)
        w = 1.0 / np.sqrt(1.0 + (f1 / F_SCALE) ** 2)
        sw = np.sqrt(w)[:, None]
        if solver.linear:
            break
        # a Broyden Jacobian can stop the solver short: polish with the exact one if a
        # Gauss-Newton step from here is more than a quarter of a standard error
        a = J * sw
        step = np.linalg.lstsq(a, -f1 * sw[:, 0], rcond=None)[0]
        sd = np.sqrt(np.maximum(np.diag(np.linalg.pinv(a.T @ a)), 0.0) * np.mean(w * f1 ** 2))
        if polish == 2 or np.all(np.abs(step) <= 0.25 * sd + 1e-12 * (ub - lb)):
            break
        solver = _Solver(fun, free, x, J, True)
        x = least_squares(solver.f, x, jac=solver, **opts).x
    p1 = pred(x)
    r0, r1 = grid.r0, grid.meas - p1
    n, nch = len(r1), len(ch)
    tau = tau_samples(r1 / grid.scale)
    jtj = (J * sw).T @ (J * sw)
    cov = np.linalg.pinv(jtj) * (np.sum(w * f1 ** 2) / max(len(f1) - len(free), 1)) * float(np.mean(tau[ch]))
    std = np.sqrt(np.maximum(np.diag(cov), 0.0))
    corr = cov / np.maximum(np.outer(std, std), 1e-300)
    rss0, rss1 = np.sum(r0 ** 2, 0), np.sum(r1 ** 2, 0)
    n_eff = n / tau
    lr = float(np.sum(n_eff * np.log(np.maximum(rss0, 1e-300) / np.maximum(rss1, 1e-300))))
    dbic = lr - n_own * math.log(float(np.sum(n_eff)))    # the joint ones were free before too
    wn = 1.0 / grid.noise ** 2
    explained_c = np.clip(1.0 - rss1 / np.maximum(rss0, 1e-300), 0.0, 1.0)
    explained = float(np.clip(np.sum(wn * (rss0 - rss1)) / np.sum(wn * rss0), 0.0, 1.0))
    # held-out blocks: per fold one weighted Gauss-Newton step using the other folds only,
    # and the held-out residual linearised about the fit (both exact for linear effects)
    h0, h1 = np.sum(r0 ** 2, 0), np.sum(r1 ** 2, 0)      # channels the effect cannot change
    h1[ch] = 0.0
    jr, fr, swr = J.reshape(n, nch, -1), f1.reshape(n, nch), sw.reshape(n, nch)
    x_out = []         # the leave-one-block-out estimates: a block jackknife of the stderr
    for fold in grid.folds:
        train = np.ones(n, bool)
        train[fold] = False
        a = (jr[train] * swr[train][..., None]).reshape(-1, len(free))
        b = -(fr[train] * swr[train]).ravel()
        step = np.clip(x + np.linalg.lstsq(a, b, rcond=None)[0], lb, ub) - x
        x_out.append(x + step)
        h1[ch] += np.sum(((fr[fold] + jr[fold] @ step) * scale) ** 2, 0)
    # the Gauss-Newton stderr holds for noise alone; structure the model lacks (a noisy
    # regressor, another vehicle's dynamics) makes the blocks disagree: report the larger
    std_blocks = jackknife_se(np.array(x_out))
    std = np.maximum(std, std_blocks)
    own = np.array([c in REGISTRY[name].channels for c in CHANNELS]) & grid.resolved
    drop_c = 1.0 - np.sqrt(h1 / np.maximum(h0, 1e-300))
    drop = 1.0 - math.sqrt(np.sum((wn * h1)[own]) / max(np.sum((wn * h0)[own]), 1e-300))
    tol = 1e-3 * (ub - lb)
    at_bound = [k for k, p in enumerate(free) if (owner[k], p.name) not in periodic and (
        (x[k] - lb[k] < tol[k] and lb[k] != 0.0) or (ub[k] - x[k] < tol[k] and ub[k] != 0.0))]
    pinned = [free[k].name for k in at_bound if k < n_own]
    fitted = params(x)
    own_free = free[:n_own]
    units = {p.name: p.units for p in REGISTRY[name].params}
    joint_out = {j: {"params": {p.name: float(x[k]) for k, p in enumerate(free) if owner[k] == j},
                     "stderr": {p.name: float(std[k]) for k, p in enumerate(free) if owner[k] == j},
                     "pinned": [free[k].name for k in at_bound if owner[k] == j],
                     # the candidate's correlation with each of them (confounded if near +-1)
                     "correlation": {p.name: {q.name: float(corr[k, i]) for i, q in enumerate(own_free)}
                                     for k, p in enumerate(free) if owner[k] == j}} for j in joint}
    return {
        "effect": name,
        "params": {p.name: float(xi) for p, xi in zip(own_free, x)},
        "stderr": {p.name: float(sd) for p, sd in zip(own_free, std)},
        "stderr_blocks": {p.name: float(sd) for p, sd in zip(own_free, std_blocks)},
        "units": {p.name: units[p.name] for p in own_free},
        "fixed": {k: v for k, v in fitted[name].items() if k not in {p.name for p in own_free}},
        "correlation": {a.name: {b.name: float(corr[i, j]) for j, b in enumerate(own_free)}
                        for i, a in enumerate(own_free)},
        "joint": joint_out,
        "delta_bic": float(dbic), "log_lr": lr,
        "explained": explained, "explained_per_channel": dict(zip(CHANNELS, map(float, explained_c))),
        "error_drop": float(np.clip(drop, 0.0, 1.0)), "error_drop_raw": float(drop),
        "error_drop_per_channel": dict(zip(CHANNELS, map(float, drop_c))),
        "heldout_explained": float(np.sum(wn * (h0 - h1)) / np.sum(wn * h0)),
        "rms_heldout_before": dict(zip(CHANNELS, map(float, np.sqrt(h0 / n)))),
        "rms_heldout_after": dict(zip(CHANNELS, map(float, np.sqrt(h1 / n)))),
        "channels_changed": [CHANNELS[c] for c in ch],
        "pinned": pinned, "n_samples": int(n), "n_eff": float(np.mean(n_eff)), "rate_hz": grid.rate_hz,
        "nfev": int(res.nfev), "status": res.message,
        "_all_params": fitted[name], "_joint_params": {j: fitted[j] for j in joint}, "_joint_names": joint,
        "_linearised": joint_jac is not None and bool(joint),
        # a linear fit's Jacobian is recomputed exactly when needed; a seed needs no float64
        "_channels": ch, "_jac": None if solver.linear else J.astype(np.float32), "_n_cols": J.shape[1],
        "_linear": solver.linear, "_gain": wn * (h0 - h1),
        "_signature": ((p1 - base) / grid.noise).astype(np.float32),
    }


def fit_in(data: FitData, model: Model, name: str, start: dict | None = None, prior: dict | None = None,
           joint: tuple = (), linearised: dict | None = None) -> dict:
    """Fit ``name`` against ``model``: in the spectrum for vibration, else on the right grid,
    jointly with the effects ``joint`` of the model (spectral ones have no say in the grid fit).
    ``linearised``: a dict kept for one model, where the joint_jacobian per grid and joint
    set is cached: the fit is then a screening one, with the joint effects linearised."""
    if name in SPECTRAL:
        return fit_vibration(data.ld, model, start=start)
    grid = data.grid(name)
    # only the ones acting on a channel it acts on: with none in common the joint fit
    # falls apart into separate ones (its Jacobian is block diagonal)
    own = set(REGISTRY[name].channels)
    joint = tuple(j for j in joint if j not in SPECTRAL and j in model.effects and j != name
                  and own & set(REGISTRY[j].channels))
    jac = None
    if linearised is not None and joint:
        if (grid.rate_hz, joint) not in linearised:
            linearised[grid.rate_hz, joint] = joint_jacobian(grid, model, joint)
        jac = linearised[grid.rate_hz, joint]
    return fit_on_grid(grid, model, name, start, prior if prior and prior.get("rate_hz") == grid.rate_hz else None,
                       joint, jac)


def with_fit(model: Model, res: dict) -> Model:
    """``model`` with a fit's effect and the values its joint fit gave the others."""
    for j, values in res.get("_joint_params", {}).items():
        model = model.with_effect(j, values)
    return model.with_effect(res["effect"], res["_all_params"])


def fit_effect(log, model, effect_name: str, data: FitData | None = None) -> dict:
    """Fit one effect to a log (``model fit``). The result has the fitted ``model``.

    If the model already has the effect it is refitted, starting from its current values.
    """
    from quad_sitl.analysis.logdata import LogData, load_log

    if effect_name not in REGISTRY:
        raise InputError("--effect", None, effect_name, "an effect name, one of " + ", ".join(sorted(REGISTRY)))
    ld = log if isinstance(log, LogData) else load_log(log)
    model = load_model(model)
    ld.require("accel")
    start = model.effects.get(effect_name)
    base = model.without_effect(effect_name)
    needs = SPEC.get(effect_name, {}).get("needs_any")
    if needs and not any(n in base.effects for n in needs):
        raise InputError("--effect", None, effect_name, f"a model with one of {', '.join(needs)} "
                         f"({effect_name} acts only through them)")
    why = ld.effect_limit(effect_name, REGISTRY[effect_name].channels)
    if why:
        raise InputError(ld.path, "--effect", effect_name, f"an effect this log can identify ({effect_name} {why})")
    warnings = base.check_log(ld) + ld.rate_warnings("accel", [effect_name])
    if effect_name in SPECTRAL:
        res = fit_vibration(ld, base, start=start)
    else:
        res = fit_on_grid((data or FitData(ld, base)).grid(effect_name), base, effect_name, start)
    res["model"] = base.with_effect(effect_name, res["_all_params"])
    res["log"] = ld.path
    res["base_model"] = base.path
    res["warnings"] = warnings + res.get("warnings", [])
    return res


def public(res: dict) -> dict:
    """The JSON-able part of a fit result."""
    return {k: v for k, v in res.items() if not k.startswith("_") and k not in ("model",)}


# --- the model file ------------------------------------------------------------------------------
def _toml_str(s: str) -> str:
    return '"' + str(s).replace("\\", "\\\\").replace('"', '\\"') + '"'


def write_model(model: Model, path, fitted: dict | None = None, log_path: str | None = None) -> Path:
    """Write ``model`` as a model file, atomically (temp file + rename).

    With ``fitted`` (a fit result), that effect's table carries every fitted value with its
    units and a source "fitted by quad-sitl model fit from LOG on DATE (+- stderr)".
    """
    path = Path(path)
    name = fitted["effect"] if fitted else None
    log_path = log_path or (fitted or {}).get("log", "?")
    today = date.today().isoformat()
    head = f"Model file written by quad-sitl model fit on {today}"
    if fitted:
        head += f"\nfrom log {log_path}, base model {fitted.get('base_model', model.path)}:"
        head += f"\neffect {name} added (delta BIC {fitted['delta_bic']:.1f}, held-out error drop " \
                f"{100 * fitted['error_drop']:.1f} %)"
    body = model_toml(model.without_effect(name) if name else model, head)
    if name:
        cls = REGISTRY[name]
        values = model.effects[name]
        lines = ["", f"[effects.{name}]", "enabled = true"]
        for p in cls.params:
            val = float(values.get(p.name, p.default))
            if p.name in fitted["params"]:
                src = (f"fitted by quad-sitl model fit from {log_path} on {today} "
                       f"(+- {fitted['stderr'][p.name]:.3g} {p.units})")
            else:
                src = "held fixed by quad-sitl model fit (not identifiable from the log)"
            lines.append(f"{p.name} = {{ value = {val!r}, units = {_toml_str(p.units)}, source = {_toml_str(src)} }}")
        body += "\n".join(lines) + "\n"
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(path, body)
    load_model(path)      # it must load back (units and bounds checked by the loader)
    return path
