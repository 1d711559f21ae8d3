"""The Chapter 3 (cascaded) formation laws for unicycles, as pure functions vectorised over B robots.

- kinematic_cascade: (3.7), Theorem 3.2.1, for the kinematic unicycle (3.1) = (4.1);
- dynamic_cascade: (3.27)/(3.28), Theorem 3.2.7, for the dynamic unicycle (3.21)
  (swarm.core.dynamic_plant: forces and torques in, mass and inertia as parameters);
- saturated_cascade: (3.38), Theorem 3.2.10, with its input bounds (3.52)/(3.53).

Their conditions are pure checks in .conditions (a refusal with the numbers, or None), their
Lyapunov functions in .lyapunov, the reference accelerations (3.28) needs in .reference_rates,
and a small RK4 closed-loop oracle in .closed_loop.

Unlike Chapter 4, every error is Kanayama's robot-frame error (3.5),
(x_i^e, y_i^e, theta_i^e) = (R^T(theta_i) (p_i^d - p_i), theta_i^d - theta_i), and the coupling is
the chapter's: differences x_i^e - x_j^e, y_i^e - y_j^e, theta_i^e - theta_j^e of errors that each
robot expresses in its own frame (not the world-frame sigma_ij = e_i - e_j of (4.10)).

What these laws need on the wire beyond the Chapter 4 ones (AgentState today carries x, y, theta,
the world-frame e_x, e_y, theta_e, and the commanded v, omega):

- (3.7), (3.38): neighbour j's robot-frame error (x_j^e, y_j^e) = R^T(theta_j) (e_x, e_y)_j. It follows
  from fields already sent (theta and e_x, e_y of the same sample), so no new field is strictly
  needed; a receiver must rotate by the sender's heading theta_j, never its own. (3.38) uses only
  x_j^e and theta_j^e, and assumes every robot uses the same alpha and gamma (it applies them to
  the neighbour's raw errors).
- (3.28): neighbour j's error rates (x_j^e', y_j^e', theta_j^e') of (3.6), which need j's measured
  velocities (v_j, omega_j) - the state of the dynamic plant, not a commanded input (the dynamic
  law commands F, tau) - and j's feedforward (v_j^d, omega_j^d). Either j publishes its three
  error rates (3 floats, the simplest: computed by inputs.error_rates) or it publishes measured
  v_j, omega_j and v_j^d, omega_j^d (4 floats) and the receiver applies (3.6). Robot i itself needs
  its own measured (v_i, omega_i), its mass and inertia, and d/dt v_i^d, d/dt omega_i^d from the
  reference (reference_rates.desired_accelerations: local, like the desired states).
- The commanded input fields: for the dynamic law (F_i, tau_i) instead of (v_i, omega_i).
"""

from swarm.core.dynamic_plant import DynamicUnicycles, RigidBodies, dynamic_unicycle_rate, dynamic_unicycle_step
from swarm.core.laws.chapter3.conditions import (
    check_dynamic_gains,
    check_feedforward,
    check_kinematic_gains,
    check_saturated,
)
from swarm.core.laws.chapter3.dynamic import DynamicGains, DynamicInputs, dynamic_cascade, nominal_velocity_rates
from swarm.core.laws.chapter3.inputs import (
    CascadeGains,
    CascadeInputs,
    coupled_feedback,
    error_rates,
    robot_frame_errors,
)
from swarm.core.laws.chapter3.kinematic import kinematic_cascade
from swarm.core.laws.chapter3.reference_rates import desired_accelerations
from swarm.core.laws.chapter3.saturated import SaturatedInputBounds, saturated_cascade, saturated_input_bounds

__all__ = [
    "CascadeGains",
    "CascadeInputs",
    "DynamicGains",
    "DynamicInputs",
    "DynamicUnicycles",
    "RigidBodies",
    "SaturatedInputBounds",
    "check_dynamic_gains",
    "check_feedforward",
    "check_kinematic_gains",
    "check_saturated",
    "coupled_feedback",
    "desired_accelerations",
    "dynamic_cascade",
    "dynamic_unicycle_rate",
    "dynamic_unicycle_step",
    "error_rates",
    "kinematic_cascade",
    "nominal_velocity_rates",
    "robot_frame_errors",
    "saturated_cascade",
    "saturated_input_bounds",
]
