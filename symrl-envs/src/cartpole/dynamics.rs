//! The cart-pole equations of motion, in Gymnasium's order of operations.

use symrl_core::GroupAction;

/// The internal state `[x, x_dot, theta, theta_dot]` in `f64`; the mirror negates every
/// component.
#[derive(Clone, Copy, Debug, PartialEq, GroupAction)]
pub struct CartPoleState {
    #[act(negate)]
    values: [f64; 4],
}

impl CartPoleState {
    /// The state `[x, x_dot, theta, theta_dot]`.
    pub const fn new(values: [f64; 4]) -> Self {
        CartPoleState { values }
    }

    /// `[x, x_dot, theta, theta_dot]`.
    pub const fn values(&self) -> [f64; 4] {
        self.values
    }
}

/// The constants of the system (Gymnasium's `CartPoleEnv.__init__`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Physics {
    /// `gravity`, m/s².
    pub gravity: f64,
    /// `masscart`, kg.
    pub mass_cart: f64,
    /// `masspole`, kg.
    pub mass_pole: f64,
    /// `length`: half the pole's length, m.
    pub half_length: f64,
    /// `force_mag`, N.
    pub force: f64,
    /// `tau`: seconds per step.
    pub tau: f64,
    /// `theta_threshold_radians`.
    pub theta_threshold: f64,
    /// `x_threshold`, m.
    pub x_threshold: f64,
}

impl Default for Physics {
    fn default() -> Self {
        Physics {
            gravity: 9.8,
            mass_cart: 1.0,
            mass_pole: 0.1,
            half_length: 0.5,
            force: 10.0,
            tau: 0.02,
            theta_threshold: 12.0 * 2.0 * std::f64::consts::PI / 360.0,
            x_threshold: 2.4,
        }
    }
}

impl Physics {
    /// One Euler step with the force pushing right (`push_right`) or left.
    pub fn step(&self, state: &CartPoleState, push_right: bool) -> CartPoleState {
        let [x, x_dot, theta, theta_dot] = state.values;
        let total_mass = self.mass_pole + self.mass_cart;
        let polemass_length = self.mass_pole * self.half_length;
        let force = if push_right { self.force } else { -self.force };
        let (sin, cos) = (theta.sin(), theta.cos());
        let temp = (force + polemass_length * (theta_dot * theta_dot) * sin) / total_mass;
        let theta_acc = (self.gravity * sin - cos * temp)
            / (self.half_length * (4.0 / 3.0 - self.mass_pole * (cos * cos) / total_mass));
        let x_acc = temp - polemass_length * theta_acc * cos / total_mass;
        CartPoleState::new([
            x + self.tau * x_dot,
            x_dot + self.tau * x_acc,
            theta + self.tau * theta_dot,
            theta_dot + self.tau * theta_acc,
        ])
    }

    /// Whether the cart left the track or the pole fell.
    pub fn fails(&self, state: &CartPoleState) -> bool {
        let [x, _, theta, _] = state.values;
        x < -self.x_threshold
            || x > self.x_threshold
            || theta < -self.theta_threshold
            || theta > self.theta_threshold
    }
}
