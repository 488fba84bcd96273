"""Thesis Chapter 4 bench fit: thrust and torque vs Omega^2, and the C_T / C_D that follow.

Pure functions (no printing, no files written); `quad_sitl.cli.bench` does the I/O.

The thesis (section 4.4) fits the Appendix B tables with least squares (eqs. 4.4.2-4.4.3)
and divides the slopes by rho*pi*R^4 (thrust, eq. 4.2.2) and rho*A*R/2 (torque, from
eq. 4.2.1) to get Table 4.1. Two things do not hold up, so the report shows both sides:

* The printed slopes/intercepts of Table 4.1 do not follow from Appendix B, not even from
  the thesis' own column sums: those give thrust 1.3532e-7 / 0.03153 and torque
  1.7000e-9 / -0.00384 (the thesis prints +0.003866). A full-precision fit gives
  1.3545e-7 / 0.03094 and 1.7000e-9 / -0.00384.
* The thesis never prints R or A. Back-solving Table 4.1 (rho = 1.225):
    C_T = m_T / (rho*pi*R^4)  ->  R = 0.0601 m, not 0.1397 m (11-inch prop, radius 5.5 in);
    C_D = m_D / (rho*A*R/2)   ->  A*R = 8.196e-5 m^3, i.e. A = 1.364e-3 m^2 with R = 0.0601 m
                                  (or 5.87e-4 m^2 with R = 0.1397 m).
  Also the thrust slope is in kgf (the scale reads weight), so the "dimensionless" C_T
  is off by g = 9.80665 unless the slope is first converted to newtons.
"""

from __future__ import annotations

import csv
import math
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from quad_sitl.errors import InputError

G_M_S2 = 9.80665  # standard gravity: kgf -> N
RHO_KG_M3 = 1.225  # sea-level ISA air density, the value that reproduces Table 4.1
RADIUS_11IN_M = 0.1397  # 11-inch diameter prop (thesis 2.2.7)

# Thesis Table 4.1, as printed. Thrust slope in kgf/(rad/s)^2, torque slope in N.m/(rad/s)^2.
THESIS_M_T = 1.35949e-7
THESIS_B_T = 2.299292e-2
THESIS_C_T = 2.708042e-3
THESIS_M_D = 1.71363e-9
THESIS_B_D = 3.866275e-3
THESIS_C_D = 3.41347e-5

# What R and A the printed C_T and C_D imply (see module docstring): 0.0601 m, 1.364e-3 m^2.
THESIS_IMPLIED_RADIUS_M = (THESIS_M_T / (RHO_KG_M3 * math.pi * THESIS_C_T)) ** 0.25
THESIS_IMPLIED_AREA_M2 = 2.0 * THESIS_M_D / (RHO_KG_M3 * THESIS_C_D * THESIS_IMPLIED_RADIUS_M)

OMEGA_SQ = "omega_sq_rad2_s2"
THRUST = "thrust_kgf"
TORQUE = "torque_nm"
REQUIRED_COLUMNS = (OMEGA_SQ, THRUST, TORQUE)
MIN_ROWS = 3  # two points always fit a line exactly; stderr needs n - 2 >= 1


@dataclass(frozen=True)
class FitResult:
    """Ordinary least-squares line y = slope*x + intercept."""

    slope: float
    intercept: float
    slope_stderr: float
    intercept_stderr: float
    r_squared: float
    n: int

    def as_dict(self) -> dict:
        return asdict(self)


def read_bench_csv(path: str | Path) -> dict[str, np.ndarray]:
    """Read a bench CSV: '#' lines are comments, then a header row, then numeric rows.

    Returns {column name: float array}. Requires omega_sq_rad2_s2, thrust_kgf, torque_nm;
    other columns (voltage_v, current_a, ...) are read the same way.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputError(str(path), None, "no such file", "an existing bench CSV file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(str(path), None, type(exc).__name__, "a readable UTF-8 CSV file") from None

    # Keep the file's own line numbers so errors point at the right line.
    lines = [(i, line) for i, line in enumerate(text.splitlines(), start=1)
             if line.strip() and not line.lstrip().startswith("#")]
    if not lines:
        raise InputError(str(path), "header", "empty file", "a header row " + ",".join(REQUIRED_COLUMNS))
    header = [name.strip() for name in next(csv.reader([lines[0][1]]))]
    for name in REQUIRED_COLUMNS:
        if name not in header:
            raise InputError(str(path), "header", header, f"a column named {name!r}")

    columns: dict[str, list[float]] = {name: [] for name in header}
    for lineno, line in lines[1:]:
        row = next(csv.reader([line]))
        where = f"{path}:{lineno}"
        if len(row) != len(header):
            raise InputError(where, "row", row, f"{len(header)} comma-separated cells")
        for name, cell in zip(header, row):
            try:
                value = float(cell)
            except ValueError:
                raise InputError(where, name, cell.strip(), "a number") from None
            if not math.isfinite(value):
                raise InputError(where, name, cell.strip(), "a finite number")
            columns[name].append(value)

    n_rows = len(lines) - 1
    if n_rows < MIN_ROWS:
        raise InputError(str(path), "rows", n_rows, f"at least {MIN_ROWS} data rows")
    return {name: np.asarray(values, dtype=float) for name, values in columns.items()}


def linear_fit(x, y) -> FitResult:
    """OLS fit of y on x with the usual standard errors (residual variance over n - 2)."""
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    n = int(x.size)
    if n != y.size or n < MIN_ROWS:
        raise InputError("linear_fit", "n", (n, int(y.size)), f"x and y of equal length >= {MIN_ROWS}")
    x_mean, y_mean = x.mean(), y.mean()
    sxx = float(np.sum((x - x_mean) ** 2))
    if sxx == 0.0:
        raise InputError("linear_fit", "x", float(x[0]), "at least two distinct x values")
    slope = float(np.sum((x - x_mean) * (y - y_mean)) / sxx)
    intercept = float(y_mean - slope * x_mean)
    residuals = y - (slope * x + intercept)
    ss_res = float(np.sum(residuals**2))
    ss_tot = float(np.sum((y - y_mean) ** 2))
    sigma2 = ss_res / (n - 2)
    return FitResult(
        slope=slope,
        intercept=intercept,
        slope_stderr=math.sqrt(sigma2 / sxx),
        intercept_stderr=math.sqrt(sigma2 * (1.0 / n + x_mean**2 / sxx)),
        r_squared=1.0 - ss_res / ss_tot if ss_tot > 0 else 1.0,
        n=n,
    )


def thrust_coeff_thesis(slope: float, radius_m: float, rho: float = RHO_KG_M3) -> float:
    """C_T = slope / (rho*pi*R^4), eq. 4.2.2 (dimensionless only if slope is in N)."""
    return slope / (rho * math.pi * radius_m**4)


def drag_coeff_thesis(slope: float, area_m2: float, radius_m: float, rho: float = RHO_KG_M3) -> float:
    """C_D = slope / (rho*A*R/2), the divisor stated in section 4.4."""
    return slope / (rho * area_m2 * radius_m / 2.0)


def bench_report(data: dict, radius_m: float = RADIUS_11IN_M, rho: float = RHO_KG_M3,
                 blade_area_m2: float = THESIS_IMPLIED_AREA_M2) -> dict:
    """Fit thrust and torque vs Omega^2 and compare with thesis Table 4.1.

    Each C_T / C_D entry has "ours" (our recomputed slope) and "thesis" (the printed
    Table 4.1 slope), both through the thesis formula with the stated radius. With the
    thesis-implied radius the "thesis" values reproduce Table 4.1. The thesis never gives
    A, so the back-solved A is used for every C_D. Returns plain floats (JSON-ready).
    """
    x = data[OMEGA_SQ]
    thrust = linear_fit(x, data[THRUST])
    torque = linear_fit(x, data[TORQUE])

    def c_t(radius: float, si: bool = False) -> dict:
        scale = G_M_S2 if si else 1.0  # kgf slope -> N slope
        return {"radius_m": radius, "slope_units": "N/(rad/s)^2" if si else "kgf/(rad/s)^2",
                "ours": thrust_coeff_thesis(thrust.slope * scale, radius, rho),
                "thesis": thrust_coeff_thesis(THESIS_M_T * scale, radius, rho)}

    def c_d(radius: float) -> dict:
        return {"radius_m": radius, "blade_area_m2": blade_area_m2,
                "ours": drag_coeff_thesis(torque.slope, blade_area_m2, radius, rho),
                "thesis": drag_coeff_thesis(THESIS_M_D, blade_area_m2, radius, rho)}

    r_thesis = THESIS_IMPLIED_RADIUS_M
    return {
        "inputs": {"n_rows": thrust.n, "radius_m": radius_m, "rho_kg_m3": rho,
                   "blade_area_m2": blade_area_m2, "thesis_implied_radius_m": r_thesis,
                   "thesis_implied_area_m2": THESIS_IMPLIED_AREA_M2},
        "thrust": {
            "units": "thrust_kgf vs omega_sq_rad2_s2",
            "ours": {**thrust.as_dict(), "slope_n_per_rad2_s2": thrust.slope * G_M_S2},
            "thesis": {"slope": THESIS_M_T, "intercept": THESIS_B_T,
                       "slope_n_per_rad2_s2": THESIS_M_T * G_M_S2},
        },
        "torque": {
            "units": "torque_nm vs omega_sq_rad2_s2",
            "ours": torque.as_dict(),
            "thesis": {"slope": THESIS_M_D, "intercept": THESIS_B_D},
        },
        "c_t": {"radius": c_t(radius_m), "radius_si_slope": c_t(radius_m, si=True),
                "thesis_radius": c_t(r_thesis)},
        "c_d": {"radius": c_d(radius_m), "thesis_radius": c_d(r_thesis)},
        "thesis_table_4_1": {"m_T": THESIS_M_T, "b_T": THESIS_B_T, "C_T": THESIS_C_T,
                             "m_D": THESIS_M_D, "b_D": THESIS_B_D, "C_D": THESIS_C_D},
    }
