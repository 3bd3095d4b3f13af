"""Shaping of the moment about z_B that the rotors are asked for.

In hover the rotors make that moment through the reaction -s_j (c w_j^2 + J_p w_j'). The static
allocation only knows the drag torque c w^2; the rotor-inertia term J_p w' (w' = (w_c - w)/tau_m
for a speed step) is, right after a command change, J_p/(2 c w tau_m) ~ 20 times larger. Per unit
of commanded moment the rotors deliver (1 + T_z s)/(1 + tau_m s) with T_z = J_p/(2 c w): a strong
lead that makes a fast yaw-rate loop chatter. Filtering the command by the inverse,
(1 + tau_m s)/(1 + T_z s) (Tustin, at the loop period), leaves the delivered moment equal to the
commanded one, as the rate loop's design model assumes.
"""

from __future__ import annotations


class YawMomentShaper:
    def __init__(
        self, rotor_inertia: float, drag_coeff: float, motor_lag: float, dt: float
    ) -> None:
        """``drag_coeff``: c [N m/(rad/s)^2]; times in s; ``rotor_inertia`` J_p [kg m^2]."""
        self.rotor_inertia = rotor_inertia
        self.drag_coeff = drag_coeff
        self.motor_lag = motor_lag
        self.dt = dt
        self._x = 0.0
        self._y = 0.0

    def reset(self, moment: float = 0.0) -> None:
        self._x = self._y = moment

    def shape(self, moment: float, mean_rotor_speed: float) -> float:
        """Moment [N m] to allocate for the desired ``moment`` at the current mean rotor speed
        [rad/s] (in axial inflow V the speed at which 2 c w is the drag torque's slope
        c (2 w - g_Q V): w - g_Q V / 2)."""
        if self.rotor_inertia <= 0.0 or mean_rotor_speed <= 1.0:
            self.reset(moment)
            return moment
        t_z = self.rotor_inertia / (2.0 * self.drag_coeff * mean_rotor_speed)
        a = 2.0 * self.motor_lag / self.dt
        b = 2.0 * t_z / self.dt
        y = ((1.0 + a) * moment + (1.0 - a) * self._x - (1.0 - b) * self._y) / (1.0 + b)
        self._x, self._y = moment, y
        return y
