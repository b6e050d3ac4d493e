//! Standalone runner of `uav_cpp/bench_nn.rs` (`cargo run --release --example bench_nn`), until
//! `cargo run --release --example uav_cpp -- bench nn` runs it.

#[path = "uav_cpp/bench_nn.rs"]
mod bench_nn;

fn main() {
    bench_nn::conv_vs_gemm();
    bench_nn::network_costs();
    bench_nn::batch_scaling();
}
