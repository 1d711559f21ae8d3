"""Chapter 5: formation control of car-like robots by backstepping, (5.1)-(5.38).

Pure numpy, vectorised over B robots with K neighbour slots, like the Chapter 4 laws (a slot with
zero gain contributes nothing, so padding is exact). The plant is swarm.core.carlike.

Modules
- desired:      the desired states (5.3) and feedforward (5.4): p_i^d, theta_i^d, v_i^d, the
                steering angle phi_i^d = atan(l kappa_i^d) and the steering rate omega_i^d.
- backstepping: eps_ij (5.12), the speed law (5.19), the virtual control (5.20), the backstepping
                error (5.30), the steering law (5.35)/(5.36) and its pure-coordination variant
                (Corollary 5.2.2, c_i^e = 0); the Lyapunov function and its rate.
- conditions:   Theorem 5.2.1 / Corollary 5.2.2 conditions as refusal strings with the numbers.
- closed_loop:  a small centralised harness (continuous DOP853 and sampled on the plant).

Model and inputs, as the thesis defines them ((2.22), (5.1)): state (x, y, theta, phi), inputs the
forward speed v and the steering *rate* omega = phi'. Gains per robot: c_i^e (a scalar here, not
Chapter 4's 2-vector), c_i^theta, c_i^z, one c_ij per edge (scalar), a C^1 saturation chi_i with
chi(s) s > 0 and sup|chi_i| < min v_i^d, and the wheelbase l.

Misprints and ambiguities resolved (the details are in each module's docstring):
- (5.3): phi_i^d = atan(l_iy^d / l_ix^d) as printed is not a steering angle of the desired path;
  phi_i^d = atan(l kappa_i^d), from theta' = (v/l) tan phi, is. The constraint used for theta_i^d
  is printed x' sin + y' cos = 0; it is (2.17), x' sin - y' cos = 0.
- (5.2) and (5.4) lost the third derivatives in the text (y'' x' - x'' y' in the first product and
  y' x' - x' y' = 0 in the second); the steering rate implemented is the exact d/dt phi_i^d, which
  is (5.4) with them restored (checked term by term against `desired.steering_rate_5_4`).
- (5.30): z_i = l mubar_i - v_i tan(phi_i) (the printed text drops l on the last two terms;
  (5.31) and (5.32) hold only with it). (5.36): l mubar_i', not l mu_i'.
- (5.18)-(5.21) drop a factor 2, and with (5.35) as printed neither (5.33) (V + z^2/2) nor (5.37)
  (V + z^2/l) has its cross terms cancel; V = (5.17) + sum z_i^2 does, exactly, with
  V' = -2 sum (c^theta theta_e^2 + c^z z^2 + eta chi(eta)) (tested pointwise and along runs).
- (5.20)'s condition "chi_i(.) < v_min^d" is read |chi_i| < v_min^d (what keeps v_i > 0).
- Corollary 5.2.2 prints c_i^g > 0: c_i^theta > 0.
- Sections 6.3 / 6.4 start the car-like robots at phi_i(0) = pi/2, the model's singularity:
  refused (`carlike-initial-steering`). Section 6.2 uses chi = (2/pi) atan (sup 1 m/s) while on
  (3.56) with its triangle v_i^d drops to 0.0249 m/s (robot 3): sup|chi| < min v_i^d fails
  (`carlike-chi`), so v_i can reach 0, where (5.35) has its pole. Section 5.3's
  chi = (0.2/pi) atan (sup 0.1 m/s) needs min v_i^d > 0.1 m/s; 5.3 prints no virtual-centre
  trajectory to check it against. Section 6.2 gives no c_i^z and no l (5.3: l = 0.1, c^z = 44).
- Theta errors are wrapped to (-pi, pi] as in Chapter 4 (the law is discontinuous where
  theta_i^e crosses pi, like the Chapter 4 laws; the proof takes theta_i^e in R).

What this law needs on the wire beyond the Chapter 4 fields
Chapter 4 agents exchange e_j = p_j^d - p_j (e_x, e_y) and theta_j^e. The speed law (5.19) needs
nothing more: eps_ij = R^T(theta_i)(e_i - e_j) uses the receiver's own heading. The steering law
(5.35) needs the time derivative of w_i, i.e. each neighbour's error rate

    e_j' = p_j^d' - v_j (cos theta_j, sin theta_j)     (world frame, 2 floats: `error_rate`)

at the same instant as e_j, with v_j the neighbour's speed (5.19) of this tick. v_j depends on
j's own neighbours' errors, so a tick needs two exchanges: (1) publish e_j, theta_j^e; compute
v_j (5.19) from the neighbours' e_k; (2) publish e_j' (new fields e_rate_x, e_rate_y; equivalently
v_j and theta_j, from which and the shared reference the receiver rebuilds it); compute omega_j.
Using the previous tick's e_j' instead is a one-tick delay outside the theory. Robots also report
phi_j (for logs and the dashboard; the law does not need neighbours' phi). Each robot needs
its own desired v_i^d', theta_i^d' and theta_i^d'' (from `carlike_desired_states`, evaluated
locally from the shared reference, as Chapter 4's v_i^d, omega_i^d are).
"""

from __future__ import annotations

from swarm.core.laws.chapter5.backstepping import (
    CarLikeCommand,
    CarLikeGains,
    CarLikeInputs,
    backstepping_error,
    chi_derivative,
    epsilon,
    error_rate,
    lyapunov,
    lyapunov_rate,
    pure_coordination,
    pure_coordination_gains,
    speed_law,
    steering_law,
    tracking_coordination,
    virtual_control,
)
from swarm.core.laws.chapter5.conditions import CONDITIONS, check_formation, reference_extremes
from swarm.core.laws.chapter5.desired import CarLikeDesiredStates, carlike_desired_states

__all__ = [
    "CONDITIONS",
    "CarLikeCommand",
    "CarLikeDesiredStates",
    "CarLikeGains",
    "CarLikeInputs",
    "backstepping_error",
    "carlike_desired_states",
    "check_formation",
    "chi_derivative",
    "epsilon",
    "error_rate",
    "lyapunov",
    "lyapunov_rate",
    "pure_coordination",
    "pure_coordination_gains",
    "reference_extremes",
    "speed_law",
    "steering_law",
    "tracking_coordination",
    "virtual_control",
]
