"""The kinematic cascaded law (3.7) of Theorem 3.2.1."""

from __future__ import annotations

from swarm.core.geometry import FloatArray
from swarm.core.laws.chapter3.inputs import CascadeGains, CascadeInputs, coupled_feedback


def kinematic_cascade(x: CascadeInputs, g: CascadeGains) -> tuple[FloatArray, FloatArray]:
    """(3.7), with robot-frame errors (3.5):

    v_i = v_i^d + c_i^x x_i^e - c_i^y omega_i^d y_i^e
              + sum_j c~_ij^x (x_i^e - x_j^e) - sum_j c~_ij^y omega_i^d (y_i^e - y_j^e)
    omega_i = omega_i^d + c_i^theta theta_i^e + sum_j c~_ij^theta (theta_i^e - theta_j^e)

    The coupling is the chapter's: differences of errors each robot expresses in its own frame
    (not the world-frame sigma_ij of Chapter 4), and the y coupling is scaled by robot i's own
    omega_i^d, as the closed loop (3.8) has it (Omega^d (C^y + I) Y^e). Heading differences are
    of wrapped errors and are not wrapped again: the proof's Theta^e' = -C^theta Theta^e is
    linear and keeps max_i |theta_i^e| non-increasing, so no error ever crosses +-pi.
    These are also the nominal velocities v_bar_i, omega_bar_i (3.22) of the dynamic law.
    """
    u = coupled_feedback(x.error, x.error_nbr, g)
    return x.v_d + u[:, 0] - x.omega_d * u[:, 1], x.omega_d + u[:, 2]
