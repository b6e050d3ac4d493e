//! CartPole-v1 with symrl: PPO with an equivariant ensemble over the mirror group.
//!
//! ```text
//! cargo run --release --example cartpole                  # train, evaluate, print the result
//! cargo run --release --example cartpole -- train --agent baseline --out runs/cartpole-baseline
//! cargo run --release --example cartpole -- replay --trace tests/reference/gymnasium/cartpole_v1.jsonl
//! ```
//!
//! Without a subcommand it trains the `ensemble` agent (the ensemble over the mirror as
//! actor and critic), evaluates it greedily on 20 episodes and ends with `mean_return: X`
//! and `wall_s: Y`; everything it writes goes to `--out` (`runs/cartpole`).

mod train;

use symrl_examples::{classic_cli, classic_train};

use std::process::ExitCode;
use symrl_envs::cartpole::CartPole;

fn main() -> ExitCode {
    classic_cli::Example {
        name: "cartpole",
        about: "CartPole-v1 with symrl",
        env: "CartPole-v1",
        threshold: 475.0,
        return_range: (0.0, 500.0),
        return_bounds: (0.0, 500.0),
        replay_env: CartPole::new,
        train: classic_train::train::<train::CartPoleTask>,
        plan: classic_train::plan::<train::CartPoleTask>,
    }
    .main()
}
