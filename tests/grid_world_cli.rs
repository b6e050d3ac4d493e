//! The `grid_world` program's options: rooms too small, too large or too full of walls are
//! refused with a message naming the option, never a panic or an abort.

mod cli_support;

use cli_support::{run, stderr};

#[test]
fn room_sizes_and_wall_counts_are_bounded() {
    let bin = cli_support::program("grid_world");
    for (args, fragments) in [
        (&["--size", "0"][..], &["--size", "2..=32"][..]),
        (&["--size", "1"], &["--size", "2..=32"]),
        (&["--size", "100000"], &["--size", "2..=32"]),
        (
            &["--size", "3", "--walls", "8"],
            &["--walls 8", "at most 7"],
        ),
        (&["--steps", "0"], &["--steps"]),
    ] {
        let out = run(&bin, args);
        let text = stderr(&out);
        assert!(
            matches!(out.status.code(), Some(1 | 2)),
            "{args:?}: {:?} {text}",
            out.status
        );
        assert!(!text.contains("panicked"), "{args:?}: {text}");
        for f in fragments {
            assert!(text.contains(f), "{args:?}: {f:?} missing from {text}");
        }
    }
}
