"""LiPo pack: open-circuit voltage from state of charge, internal-resistance sag, draw."""

from __future__ import annotations

# Resting LiPo cell voltage against state of charge (fraction). Source: common LiPo
# discharge tables (ArduPilot SIM_Battery uses a similar 4.2 V..3.3 V table).
_SOC_TABLE = (
    (0.00, 3.30), (0.05, 3.50), (0.10, 3.60), (0.20, 3.70), (0.30, 3.75), (0.40, 3.79),
    (0.50, 3.83), (0.60, 3.87), (0.70, 3.92), (0.80, 3.97), (0.90, 4.06), (1.00, 4.20),
)


def cell_voltage(soc: float, cell_empty_v: float, cell_full_v: float) -> float:
    """Resting cell voltage, the table rescaled to the pack's empty..full range."""
    if soc <= 0.0:
        v = _SOC_TABLE[0][1]
    elif soc >= 1.0:
        v = _SOC_TABLE[-1][1]
    else:
        for (s0, v0), (s1, v1) in zip(_SOC_TABLE, _SOC_TABLE[1:]):
            if soc <= s1:
                v = v0 + (v1 - v0) * (soc - s0) / (s1 - s0)
                break
    lo, hi = _SOC_TABLE[0][1], _SOC_TABLE[-1][1]
    return cell_empty_v + (v - lo) * (cell_full_v - cell_empty_v) / (hi - lo)


class Battery:
    AVIONICS_A = 0.35  # APM, GPS, receiver (estimate)

    def __init__(self, cells, capacity_mah, cell_full_v, cell_empty_v, internal_resistance_ohm, initial_soc):
        self.cells = int(cells)
        self.capacity_as = capacity_mah * 3.6  # ampere-seconds
        self.cell_full_v = cell_full_v
        self.cell_empty_v = cell_empty_v
        self.r_ohm = internal_resistance_ohm
        self.soc = initial_soc
        self.current_a = 0.0
        self.consumed_mah = 0.0
        self._v_oc_soc = -1.0
        self._v_oc = 0.0
        self.voltage_v = self.resting_voltage()

    def set_pack(self, full_v: float, capacity_mah: float) -> None:
        """Another full-pack voltage (shared by the cells) and capacity, at the present state of
        charge: SIM_BATT_VOLTAGE and SIM_BATT_CAP_AH changed."""
        self.cell_full_v = full_v / self.cells
        self.capacity_as = capacity_mah * 3.6
        self._v_oc_soc = -1.0           # the cached resting voltage is stale

    def resting_voltage(self) -> float:
        # The table lookup is cached: SoC moves ~1e-6 per physics step.
        if abs(self.soc - self._v_oc_soc) > 1e-5:
            self._v_oc_soc = self.soc
            self._v_oc = self.cells * cell_voltage(self.soc, self.cell_empty_v, self.cell_full_v)
        return self._v_oc

    def update(self, shaft_power_w: float, efficiency: float, dt_s: float) -> float:
        """Draw the electrical power of the motors for dt; returns the loaded voltage."""
        v_oc = self.resting_voltage()
        # Solve P = V*I with V = Voc - I*R (take the physical root).
        p_elec = shaft_power_w / efficiency
        disc = v_oc * v_oc - 4.0 * self.r_ohm * p_elec
        if self.r_ohm > 0.0 and disc > 0.0:
            i = (v_oc - disc ** 0.5) / (2.0 * self.r_ohm)
        elif self.r_ohm > 0.0:
            i = v_oc / (2.0 * self.r_ohm)
        else:
            i = p_elec / v_oc if v_oc > 0.0 else 0.0
        i += self.AVIONICS_A
        self.current_a = i
        self.voltage_v = v_oc - i * self.r_ohm
        self.soc -= i * dt_s / self.capacity_as
        if self.soc < 0.0:
            self.soc = 0.0
        self.consumed_mah += i * dt_s / 3.6
        return self.voltage_v
