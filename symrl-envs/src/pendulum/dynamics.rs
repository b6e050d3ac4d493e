//! The pendulum's equations of motion, in Gymnasium's order of operations and precisions.

use symrl_core::GroupAction;

/// The internal state `[theta, theta_dot]` in `f64` (`theta = 0` is upright); the mirror
/// negates both.
#[derive(Clone, Copy, Debug, PartialEq, GroupAction)]
pub struct PendulumState {
    #[act(negate)]
    values: [f64; 2],
}

impl PendulumState {
    /// The state `[theta, theta_dot]`.
    pub const fn new(values: [f64; 2]) -> Self {
        PendulumState { values }
    }

    /// `[theta, theta_dot]`.
    pub const fn values(&self) -> [f64; 2] {
        self.values
    }
}

/// The constants of the system (Gymnasium's `PendulumEnv.__init__`, default `g = 10`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Physics {
    /// `g`, m/s².
    pub gravity: f64,
    /// `m`, kg.
    pub mass: f64,
    /// `l`, m.
    pub length: f64,
    /// `dt`, seconds per step.
    pub dt: f64,
    /// `max_speed`: `theta_dot` is clipped to `[-max_speed, max_speed]`.
    pub max_speed: f64,
    /// `max_torque`: the torque is clipped to `[-max_torque, max_torque]` (in `f32`).
    pub max_torque: f32,
}

impl Default for Physics {
    fn default() -> Self {
        Physics {
            gravity: 10.0,
            mass: 1.0,
            length: 1.0,
            dt: 0.05,
            max_speed: 8.0,
            max_torque: 2.0,
        }
    }
}

/// `((x + pi) mod 2 pi) - pi` with NumPy's floored modulo (the result has the sign of the
/// divisor), as Gymnasium's `angle_normalize`.
pub fn angle_normalize(x: f64) -> f64 {
    use std::f64::consts::PI;
    let divisor = 2.0 * PI;
    let mut r = (x + PI) % divisor;
    if r != 0.0 && (r < 0.0) != (divisor < 0.0) {
        r += divisor;
    }
    r - PI
}

/// `x**2` as NumPy computes it for a float64 scalar: the C library's `pow(x, 2.0)`, which
/// is not always the correctly rounded `x * x` (glibc's `pow` errs by up to 0.52 ulp).
/// The exponent goes through `black_box` so that the compiler does not turn the call into
/// `x * x`.
fn square(x: f64) -> f64 {
    x.powf(std::hint::black_box(2.0))
}

/// `u**2` for a float32 scalar: the C library's `powf(u, 2.0f)`, as [`square`].
fn square_f32(u: f32) -> f32 {
    u.powf(std::hint::black_box(2.0))
}

impl Physics {
    /// One step with the torque `u` (a float32, as Gymnasium receives it): the next state
    /// and the reward.
    ///
    /// NumPy 2's promotion rules decide the precision of every term: `u` is an
    /// `np.float32`, so `0.001 * u**2` and `3.0 / (m * l**2) * u` are computed in `f32`
    /// (a Python float is "weak") and widened to `f64` only where they meet a `f64` term;
    /// the squares are the C library's `pow` (NumPy's scalar `**`), not `x * x`.
    pub fn step(&self, state: &PendulumState, u: f32) -> (PendulumState, f64) {
        let [th, thdot] = state.values;
        let u = u.clamp(-self.max_torque, self.max_torque);
        let torque_cost = 0.001f32 * square_f32(u);
        let costs = square(angle_normalize(th)) + 0.1 * square(thdot) + f64::from(torque_cost);
        // `3.0 / (m * l**2)` is a Python float; times the float32 `u` it stays float32.
        let torque_term = (3.0 / (self.mass * (self.length * self.length))) as f32 * u;
        let gravity_term = 3.0 * self.gravity / (2.0 * self.length) * th.sin();
        let newthdot = thdot + (gravity_term + f64::from(torque_term)) * self.dt;
        let newthdot = newthdot.clamp(-self.max_speed, self.max_speed);
        let newth = th + newthdot * self.dt;
        (PendulumState::new([newth, newthdot]), -costs)
    }
}
