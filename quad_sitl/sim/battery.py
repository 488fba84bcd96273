"""LiPo pack: open-circuit voltage from state of charge, internal-resistance sag, draw.

The pack's state is a flat array (layout below) owned by ``Battery``; ``pack_update`` is the one
implementation of the draw, called by ``Battery.update`` (the Python substeps) and compiled into
the plant kernel (plant_jit), which settles the pack at the end of every tick.
"""

from __future__ import annotations

from quad_sitl import jit

# Resting LiPo cell voltage against state of charge (fraction). Source: common LiPo
# discharge tables (ArduPilot SIM_Battery uses a similar 4.2 V..3.3 V table).
SOC_POINTS = (0.00, 0.05, 0.10, 0.20, 0.30, 0.40, 0.50, 0.60, 0.70, 0.80, 0.90, 1.00)
CELL_V_POINTS = (3.30, 3.50, 3.60, 3.70, 3.75, 3.79, 3.83, 3.87, 3.92, 3.97, 4.06, 4.20)
N_POINTS = len(SOC_POINTS)
AVIONICS_A = 0.35  # APM, GPS, receiver (estimate)
V_OC_TOLERANCE = 1e-5  # the resting voltage is looked up again when the SoC moved this much

# --- layout of the pack's state array ----------------------------------------------------
SOC, CURRENT_A, CONSUMED_MAH, VOLTAGE_V = 0, 1, 2, 3
V_OC_SOC, V_OC = 4, 5                  # the SoC of the cached resting voltage, and that voltage
CELLS, CAPACITY_AS, CELL_FULL_V, CELL_EMPTY_V, R_OHM = 6, 7, 8, 9, 10
# 0.5, read at run time: numba folds a literal x ** 0.5 into sqrt(x), which is not libm's pow
# (CPython's x ** 0.5) in the last bit for ~0.1 % of x; a run-time exponent calls pow in both
ROOT_EXP = 11
STATE_SIZE = 12


@jit.helper
def cell_voltage(soc, cell_empty_v, cell_full_v):
    """Resting cell voltage, the table rescaled to the pack's empty..full range."""
    lo, hi = CELL_V_POINTS[0], CELL_V_POINTS[N_POINTS - 1]
    if soc <= 0.0:
        v = lo
    elif soc >= 1.0:
        v = hi
    else:
        v = hi
        for j in range(1, N_POINTS):
            if soc <= SOC_POINTS[j]:
                s0, v0, s1, v1 = SOC_POINTS[j - 1], CELL_V_POINTS[j - 1], SOC_POINTS[j], CELL_V_POINTS[j]
                v = v0 + (v1 - v0) * (soc - s0) / (s1 - s0)
                break
    return cell_empty_v + (v - lo) * (cell_full_v - cell_empty_v) / (hi - lo)


@jit.helper
def resting_voltage(b):
    """The pack's open-circuit voltage; the table lookup is cached (SoC moves ~1e-6 per step)."""
    if abs(b[SOC] - b[V_OC_SOC]) > V_OC_TOLERANCE:
        b[V_OC_SOC] = b[SOC]
        b[V_OC] = b[CELLS] * cell_voltage(b[SOC], b[CELL_EMPTY_V], b[CELL_FULL_V])
    return b[V_OC]


@jit.helper
def pack_update(b, shaft_power_w, efficiency, dt_s):
    """Draw the electrical power of the motors for dt from the pack ``b``; the loaded voltage."""
    v_oc = resting_voltage(b)
    # Solve P = V*I with V = Voc - I*R (take the physical root).
    r = b[R_OHM]
    p_elec = shaft_power_w / efficiency
    disc = v_oc * v_oc - 4.0 * r * p_elec
    if r > 0.0 and disc > 0.0:
        i = (v_oc - disc ** b[ROOT_EXP]) / (2.0 * r)
    elif r > 0.0:
        i = v_oc / (2.0 * r)
    else:
        i = p_elec / v_oc if v_oc > 0.0 else 0.0
    i += AVIONICS_A
    b[CURRENT_A] = i
    b[VOLTAGE_V] = v_oc - i * r
    soc = b[SOC] - i * dt_s / b[CAPACITY_AS]
    b[SOC] = 0.0 if soc < 0.0 else soc
    b[CONSUMED_MAH] = b[CONSUMED_MAH] + i * dt_s / 3.6
    return b[VOLTAGE_V]


def _field(i, doc):
    return property(lambda self: float(self.state[i]), lambda self, v: self.state.__setitem__(i, v), doc=doc)


class Battery:
    AVIONICS_A = AVIONICS_A

    def __init__(self, cells, capacity_mah, cell_full_v, cell_empty_v, internal_resistance_ohm, initial_soc,
                 state=None):
        """``state``: the STATE_SIZE floats to keep the state in (a view of the plant's buffer),
        or None for an array of its own."""
        self.state = b = jit.new_state(STATE_SIZE) if state is None else state
        self.cells = int(cells)
        b[CELLS] = float(self.cells)
        b[CAPACITY_AS] = capacity_mah * 3.6  # ampere-seconds
        b[CELL_FULL_V], b[CELL_EMPTY_V], b[R_OHM] = cell_full_v, cell_empty_v, internal_resistance_ohm
        b[SOC] = initial_soc
        b[V_OC_SOC] = -1.0
        b[ROOT_EXP] = 0.5
        b[VOLTAGE_V] = self.resting_voltage()

    soc = _field(SOC, "state of charge (fraction)")
    current_a = _field(CURRENT_A, "pack current (A), avionics included")
    consumed_mah = _field(CONSUMED_MAH, "charge drawn (mAh)")
    voltage_v = _field(VOLTAGE_V, "loaded pack voltage (V)")
    capacity_as = _field(CAPACITY_AS, "capacity (ampere-seconds)")
    cell_full_v = _field(CELL_FULL_V, "full cell voltage (V)")
    cell_empty_v = _field(CELL_EMPTY_V, "empty cell voltage (V)")
    r_ohm = _field(R_OHM, "internal resistance (ohm)")

    def set_pack(self, full_v: float, capacity_mah: float) -> None:
        """Another full-pack voltage (shared by the cells) and capacity, at the present state of
        charge: SIM_BATT_VOLTAGE and SIM_BATT_CAP_AH changed."""
        b = self.state
        b[CELL_FULL_V] = full_v / self.cells
        b[CAPACITY_AS] = capacity_mah * 3.6
        b[V_OC_SOC] = -1.0              # the cached resting voltage is stale

    def resting_voltage(self) -> float:
        return float(resting_voltage(self.state))

    def update(self, shaft_power_w: float, efficiency: float, dt_s: float) -> float:
        """Draw the electrical power of the motors for dt; returns the loaded voltage."""
        return float(pack_update(self.state, shaft_power_w, efficiency, dt_s))
