//! The error context of one derive, as serde_derive's `Ctxt`: parsing and validation
//! record their errors here and go on, and the derive checks the context once at the end,
//! so that one run of the compiler reports every misuse, whichever step found it.

use std::cell::RefCell;
use syn::{Error, Result};

/// The errors recorded so far.
#[derive(Default)]
pub struct Ctxt {
    errors: RefCell<Option<Error>>,
}

impl Ctxt {
    /// Records `error`.
    pub fn push(&self, error: Error) {
        let mut errors = self.errors.borrow_mut();
        match &mut *errors {
            Some(all) => all.combine(error),
            None => *errors = Some(error),
        }
    }

    /// The value of `result`, or `None` with its error recorded.
    pub fn ok<T>(&self, result: Result<T>) -> Option<T> {
        result.map_err(|e| self.push(e)).ok()
    }

    /// `Ok` when nothing was recorded, otherwise every error, combined.
    pub fn check(self) -> Result<()> {
        self.errors.into_inner().map_or(Ok(()), Err)
    }
}
