//! The action types of Python environments, acted on by tables.
//!
//! symrl's action traits fix the number of actions at compile time
//! ([`DiscreteAction::count`], [`BoxAction::dim`]), and `GroupAction::act` sees no value
//! but the action. A Python environment's actions arrive at run time, so:
//!
//! - a `Discrete(n)` space becomes [`TableDiscrete`]: [`MAX_DISCRETE`] actions of which
//!   the first `n` are allowed (the others are masked in every state, so the policy never
//!   picks them and they carry no probability);
//! - a `Box` of `d` entries becomes [`TableBox<d>`], for `d` up to [`MAX_BOX`];
//! - their tables (and the box's bounds) are those of the run in progress: every call into
//!   a trainer installs them first ([`ActiveTables::install`]); one call runs at a time.

use pyo3::exceptions::PyRuntimeError;
use pyo3::prelude::*;
use serde::{Deserialize, Serialize};
use std::sync::{Arc, Mutex, PoisonError, RwLock};
use symrl::group::Group;
use symrl::space::{box_probes, ActionSpace, BoxAction, Continuous, Unmasked};
use symrl::{ActionMask, DiscreteAction, GroupAction, Permutation, SignedPermutation};

/// The most discrete actions a Python environment may have.
pub const MAX_DISCRETE: usize = 16;

/// The most entries of a continuous action.
pub const MAX_BOX: usize = 8;

/// How the group moves the actions, one entry per group element (in the group's order).
#[derive(Clone, Debug, PartialEq)]
pub enum ActionTables {
    /// `Discrete(n)`: action `a` becomes `tables[g].apply(a)`.
    Discrete(Vec<Permutation>),
    /// A box: the vector moves by `tables[g]`, within the bounds.
    Box {
        /// One signed permutation per element.
        tables: Vec<SignedPermutation>,
        /// The lower bounds.
        low: Vec<f32>,
        /// The upper bounds.
        high: Vec<f32>,
    },
}

/// The tables of the run in progress.
static ACTIVE: RwLock<Option<Arc<ActionTables>>> = RwLock::new(None);
/// Held while a run is in progress.
static RUNNING: Mutex<()> = Mutex::new(());

/// Installs action tables for the duration of one call into symrl.
pub struct ActiveTables;

impl ActiveTables {
    /// Runs `f` with `tables` installed.
    ///
    /// # Errors
    /// When another call is in progress (from another Python thread, or from inside an
    /// environment's `step`).
    pub fn install<R>(tables: &Arc<ActionTables>, f: impl FnOnce() -> R) -> PyResult<R> {
        let _running = RUNNING.try_lock().map_err(|_| {
            PyRuntimeError::new_err(
                "another symrl agent call is in progress (from another thread, or from inside \
                 an environment's step); symrl runs one agent call at a time",
            )
        })?;
        *ACTIVE.write().unwrap_or_else(PoisonError::into_inner) = Some(tables.clone());
        let out = f();
        *ACTIVE.write().unwrap_or_else(PoisonError::into_inner) = None;
        Ok(out)
    }

    /// Reads the installed tables.
    ///
    /// # Panics
    /// When none are installed: an action was acted on outside [`ActiveTables::install`].
    fn with<R>(f: impl FnOnce(&ActionTables) -> R) -> R {
        let active = ACTIVE.read().unwrap_or_else(PoisonError::into_inner);
        f(active
            .as_deref()
            .expect("action tables are installed for every call into symrl"))
    }
}

/// One of [`MAX_DISCRETE`] actions, of which a run allows the first `n`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct TableDiscrete(u8);

impl TableDiscrete {
    /// The action `index`, if below [`MAX_DISCRETE`].
    pub fn new(index: usize) -> Option<Self> {
        (index < MAX_DISCRETE).then_some(TableDiscrete(index as u8))
    }

    /// The mask of a `Discrete(n)` space: the first `n` actions.
    pub fn mask(n: usize) -> ActionMask<Self> {
        ActionMask::from_fn(|a: Self| a.index() < n)
    }
}

impl DiscreteAction for TableDiscrete {
    fn count() -> usize {
        MAX_DISCRETE
    }

    fn index(self) -> usize {
        usize::from(self.0)
    }

    fn from_index(index: usize) -> Option<Self> {
        TableDiscrete::new(index)
    }

    fn names() -> &'static [&'static str] {
        &[
            "0", "1", "2", "3", "4", "5", "6", "7", "8", "9", "10", "11", "12", "13", "14", "15",
        ]
    }
}

impl<G: Group> GroupAction<G> for TableDiscrete {
    /// `K_g a`; the actions beyond the space's `n` stay where they are.
    fn act(&self, g: G) -> Self {
        ActiveTables::with(|tables| match tables {
            ActionTables::Discrete(perms) => {
                let perm = &perms[g.element_index()];
                let i = self.index();
                TableDiscrete(if i < perm.len() {
                    perm.apply(i) as u8
                } else {
                    self.0
                })
            }
            ActionTables::Box { .. } => unreachable!("a discrete run installs discrete tables"),
        })
    }
}

/// A continuous action of `D` entries, bounded by the run's box.
#[derive(Clone, Debug, PartialEq)]
pub struct TableBox<const D: usize>([f32; D]);

impl<const D: usize> TableBox<D> {
    /// The bounds of the installed box.
    fn bounds() -> (Vec<f32>, Vec<f32>) {
        ActiveTables::with(|tables| match tables {
            ActionTables::Box { low, high, .. } => (low.clone(), high.clone()),
            ActionTables::Discrete(_) => unreachable!("a continuous run installs box tables"),
        })
    }
}

impl<const D: usize> BoxAction for TableBox<D> {
    fn dim() -> usize {
        D
    }

    fn low() -> Vec<f32> {
        Self::bounds().0
    }

    fn high() -> Vec<f32> {
        Self::bounds().1
    }

    fn to_vec(&self) -> Vec<f32> {
        self.0.to_vec()
    }

    fn from_slice(values: &[f32]) -> Option<Self> {
        values.try_into().ok().map(TableBox)
    }
}

impl<const D: usize> ActionSpace for TableBox<D> {
    type Mask = Unmasked;
    type Record = Vec<f32>;
    type Kind = Continuous<Self>;

    fn record(&self) -> Vec<f32> {
        self.to_vec()
    }

    fn from_record(record: &Vec<f32>) -> Option<Self> {
        Self::from_slice(record)
    }

    fn probes() -> Vec<Self> {
        box_probes::<Self>()
    }
}

impl<G: Group, const D: usize> GroupAction<G> for TableBox<D> {
    fn act(&self, g: G) -> Self {
        ActiveTables::with(|tables| match tables {
            ActionTables::Box { tables, .. } => {
                TableBox::from_slice(&tables[g.element_index()].apply(&self.0))
                    .expect("the tables act on D entries")
            }
            ActionTables::Discrete(_) => unreachable!("a continuous run installs box tables"),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use symrl::group::{Mirror, C4};

    fn mirror_tables() -> Arc<ActionTables> {
        let swap = Permutation::from_images(vec![1, 0, 2]).unwrap();
        Arc::new(ActionTables::Discrete(vec![Permutation::identity(3), swap]))
    }

    #[test]
    fn discrete_actions_move_by_the_installed_tables_and_beyond_n_stay() {
        let moved = ActiveTables::install(&mirror_tables(), || {
            (0..5)
                .map(|i| TableDiscrete::new(i).unwrap().act(Mirror::Reflect).index())
                .collect::<Vec<_>>()
        })
        .unwrap();
        assert_eq!(moved, [1, 0, 2, 3, 4]);
        let mask = TableDiscrete::mask(3);
        assert_eq!(mask.count_allowed(), 3);
        assert!(!mask.allows(TableDiscrete::new(3).unwrap()));
        assert_eq!(TableDiscrete::new(MAX_DISCRETE), None);
    }

    #[test]
    fn one_call_runs_at_a_time() {
        let tables = mirror_tables();
        let nested =
            ActiveTables::install(&tables, || ActiveTables::install(&tables, || ()).is_err());
        assert_eq!(nested.ok(), Some(true));
    }

    #[test]
    fn boxes_take_the_installed_bounds_and_signed_permutations() {
        let turn = symrl::tables::signed_from_gather(&[1, 0], &[-1.0, 1.0]).unwrap();
        let c4 = symrl::tables::GroupTables::<C4, _>::from_generators(vec![turn]).unwrap();
        let tables = Arc::new(ActionTables::Box {
            tables: c4.tables().to_vec(),
            low: vec![-1.0; 2],
            high: vec![1.0; 2],
        });
        let (moved, low) = ActiveTables::install(&tables, || {
            let a = TableBox::<2>::from_slice(&[0.5, 0.25]).unwrap();
            (a.act(C4::new(1)).to_vec(), TableBox::<2>::low())
        })
        .unwrap();
        assert_eq!(moved, [-0.25, 0.5]);
        assert_eq!(low, [-1.0, -1.0]);
    }
}
