//! Pendulum-v1 with symrl: PPO with an equivariant ensemble of Gaussian policies over the
//! mirror group.
//!
//! ```text
//! cargo run --release --example pendulum                  # train, evaluate, print the result
//! cargo run --release --example pendulum -- train --agent baseline --out runs/pendulum-baseline
//! cargo run --release --example pendulum -- replay --trace tests/reference/gymnasium/pendulum_v1.jsonl
//! ```
//!
//! Without a subcommand it trains the `ensemble` agent (the mixture of the two mirrored
//! Gaussians as actor, the averaged value as critic), evaluates it deterministically (the
//! mixture's mean action) on 20 episodes and ends with `mean_return: X` and `wall_s: Y`;
//! everything it writes goes to `--out` (`runs/pendulum`).

mod train;

use symrl_examples::{classic_cli, classic_train};

use std::process::ExitCode;
use symrl_envs::pendulum::Pendulum;

fn main() -> ExitCode {
    classic_cli::Example {
        name: "pendulum",
        about: "Pendulum-v1 with symrl",
        env: "Pendulum-v1",
        threshold: -250.0,
        return_range: (-1600.0, 0.0),
        // A step costs at most pi^2 + 0.1 * 8^2 + 0.001 * 2^2, for 200 steps.
        return_bounds: (-16.2736044 * 200.0, 0.0),
        replay_env: Pendulum::new,
        train: classic_train::train::<train::PendulumTask>,
        plan: classic_train::plan::<train::PendulumTask>,
    }
    .main()
}
