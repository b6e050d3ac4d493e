//! What the integration tests share: the library's proptest strategies, and a loop over
//! the grid groups.
#![allow(dead_code)] // each test binary uses a different subset

pub mod quadruped;
pub mod thrust;

#[allow(unused_imports)] // each test binary uses a different subset
pub use symrl::testing::{config, dir, grid, grid_and_pos, pos_in, vec2};

/// A Gymnasium reference trace: the copy that ships with the project
/// (`tests/reference/gymnasium`), or the one in `$SYMRL_GYMNASIUM_REFERENCE`.
///
/// # Panics
/// When the trace is not there (the message names the file).
pub fn gymnasium_trace(file: &str) -> std::path::PathBuf {
    let dir = std::env::var_os("SYMRL_GYMNASIUM_REFERENCE")
        .map(std::path::PathBuf::from)
        .unwrap_or_else(|| {
            std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/reference/gymnasium")
        });
    let path = dir.join(file);
    assert!(
        path.is_file(),
        "no Gymnasium trace at {} (it ships with the project; $SYMRL_GYMNASIUM_REFERENCE may \
         name another folder)",
        path.display()
    );
    path
}

/// Runs `$body` with the type alias `$g` bound to every grid symmetry group in turn.
#[macro_export]
macro_rules! for_each_group {
    ($g:ident => $body:block) => {
        for_each_group!(@each $g $body; Trivial C2 C4 FlipX FlipY FlipDiagonal Klein4 D4)
    };
    (@each $g:ident $body:block; $($group:ident)*) => {{
        $({
            type $g = symrl::group::$group;
            $body
        })*
    }};
}
