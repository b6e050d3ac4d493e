//! The group and the action types of Python runs, acted on by tables.
//!
//! symrl's traits ask a group for its elements and an action type for its size without a
//! value at hand ([`Group::elements`], [`DiscreteAction::count`], [`BoxAction::dim`]). A
//! Python run's group, action count and tables arrive at run time, so every call into a
//! trainer installs its run's [`RunTables`] first ([`ActiveTables::install`]; one call runs
//! at a time):
//!
//! - the group is [`PyElement`], the elements of the group installed in the [`PyGroup`]
//!   slot: a named group of the library (its elements in the library's order) or one
//!   generated from tables;
//! - a `Discrete(n)` space becomes [`TableDiscrete`], `n` actions;
//! - a `Box` of `d` entries becomes [`TableBox`], `d` entries within the box's bounds.
//!
//! So one compiled trainer serves every group and every size.

use pyo3::exceptions::PyRuntimeError;
use pyo3::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::{Arc, Mutex, PoisonError, RwLock, TryLockError};
use symrl::group::{Element, FiniteGroup, Group, GroupSlot};
use symrl::space::{box_probes, ActionSpace, BoxAction, Continuous, Unmasked};
use symrl::{ActionMask, DiscreteAction, GroupAction, Permutation, SignedPermutation};

/// The most discrete actions a Python environment may have.
pub const MAX_DISCRETE: usize = 1 << 16;

/// The most entries of a continuous action.
pub const MAX_BOX: usize = 1 << 16;

symrl::group_slot! {
    /// The slot of the group of the Python run in progress.
    pub PyGroup
}

/// An element of the group of the run in progress.
pub type PyElement = Element<PyGroup>;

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

/// What a run installs for its calls: its group and how the group moves its actions.
#[derive(Clone, Debug, PartialEq)]
pub struct RunTables {
    /// The group.
    pub group: FiniteGroup,
    /// Its action on the actions.
    pub actions: ActionTables,
}

/// The tables of the run in progress.
static ACTIVE: RwLock<Option<Arc<RunTables>>> = RwLock::new(None);
/// Held while a run is in progress.
static RUNNING: Mutex<()> = Mutex::new(());

/// Installs a run's tables for the duration of one call into symrl.
pub struct ActiveTables;

/// Uninstalls the tables when dropped (also when the call panics).
struct Uninstall;

impl Drop for Uninstall {
    fn drop(&mut self) {
        *ACTIVE.write().unwrap_or_else(PoisonError::into_inner) = None;
    }
}

impl ActiveTables {
    /// Runs `f` with `tables` installed. A panic inside `f` (a bug of symrl's) becomes a
    /// `RuntimeError`, and later calls run as usual.
    ///
    /// # Errors
    /// When another call is in progress (from another Python thread, or from inside an
    /// environment's `step`), or `f` panicked.
    pub fn install<R>(tables: &Arc<RunTables>, f: impl FnOnce() -> R) -> PyResult<R> {
        let _running = match RUNNING.try_lock() {
            Ok(guard) => guard,
            // A call that panicked poisons the lock; nothing it guards is left half-done.
            Err(TryLockError::Poisoned(poisoned)) => poisoned.into_inner(),
            Err(TryLockError::WouldBlock) => {
                return Err(PyRuntimeError::new_err(
                    "another symrl agent call is in progress (from another thread, or from \
                     inside an environment's step); symrl runs one agent call at a time",
                ))
            }
        };
        PyGroup::slot().replace(&tables.group);
        *ACTIVE.write().unwrap_or_else(PoisonError::into_inner) = Some(tables.clone());
        let _uninstall = Uninstall;
        catch_unwind(AssertUnwindSafe(f)).map_err(|panic| {
            let message = panic
                .downcast_ref::<String>()
                .map(String::as_str)
                .or_else(|| panic.downcast_ref::<&str>().copied())
                .unwrap_or("(no message)");
            PyRuntimeError::new_err(format!(
                "internal error in symrl (please report it): {message}"
            ))
        })
    }

    /// Reads the installed action tables.
    ///
    /// # Panics
    /// When none are installed: an action was acted on outside [`ActiveTables::install`].
    fn with<R>(f: impl FnOnce(&ActionTables) -> R) -> R {
        let active = ACTIVE.read().unwrap_or_else(PoisonError::into_inner);
        f(&active
            .as_deref()
            .expect("action tables are installed for every call into symrl")
            .actions)
    }
}

/// One of the `n` actions of the run's `Discrete(n)` space.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct TableDiscrete(u32);

impl TableDiscrete {
    /// The action `index` (any index: [`DiscreteAction::from_index`] checks the range).
    pub fn new(index: usize) -> Self {
        TableDiscrete(u32::try_from(index).unwrap_or(u32::MAX))
    }

    /// Every action allowed: a Gymnasium `Discrete` space has no mask.
    pub fn mask() -> ActionMask<Self> {
        ActionMask::all_allowed()
    }
}

/// The names `"0"`, `"1"`, ... of `n` actions, made once for each `n`.
fn action_names(n: usize) -> &'static [&'static str] {
    static NAMES: Mutex<Option<HashMap<usize, &'static [&'static str]>>> = Mutex::new(None);
    let mut names = NAMES.lock().unwrap_or_else(PoisonError::into_inner);
    names
        .get_or_insert_with(HashMap::new)
        .entry(n)
        .or_insert_with(|| {
            let list: Vec<&'static str> = (0..n)
                .map(|i| &*Box::leak(i.to_string().into_boxed_str()))
                .collect();
            Box::leak(list.into_boxed_slice())
        })
}

impl DiscreteAction for TableDiscrete {
    /// The `n` of the run's space.
    fn count() -> usize {
        ActiveTables::with(|tables| match tables {
            ActionTables::Discrete(perms) => perms.first().map_or(0, Permutation::len),
            ActionTables::Box { .. } => unreachable!("a discrete run installs discrete tables"),
        })
    }

    fn index(self) -> usize {
        self.0 as usize
    }

    fn from_index(index: usize) -> Option<Self> {
        (index < Self::count()).then(|| TableDiscrete::new(index))
    }

    fn names() -> &'static [&'static str] {
        action_names(Self::count())
    }
}

impl<G: Group> GroupAction<G> for TableDiscrete {
    /// `K_g a`.
    fn act(&self, g: G) -> Self {
        ActiveTables::with(|tables| match tables {
            ActionTables::Discrete(perms) => {
                TableDiscrete::new(perms[g.element_index()].apply(self.index()))
            }
            ActionTables::Box { .. } => unreachable!("a discrete run installs discrete tables"),
        })
    }
}

/// A continuous action, bounded by the run's box.
#[derive(Clone, Debug, PartialEq)]
pub struct TableBox(Vec<f32>);

impl TableBox {
    /// The bounds of the installed box.
    fn bounds() -> (Vec<f32>, Vec<f32>) {
        ActiveTables::with(|tables| match tables {
            ActionTables::Box { low, high, .. } => (low.clone(), high.clone()),
            ActionTables::Discrete(_) => unreachable!("a continuous run installs box tables"),
        })
    }
}

impl BoxAction for TableBox {
    /// The entries of the run's box.
    fn dim() -> usize {
        ActiveTables::with(|tables| match tables {
            ActionTables::Box { low, .. } => low.len(),
            ActionTables::Discrete(_) => unreachable!("a continuous run installs box tables"),
        })
    }

    fn low() -> Vec<f32> {
        Self::bounds().0
    }

    fn high() -> Vec<f32> {
        Self::bounds().1
    }

    fn to_vec(&self) -> Vec<f32> {
        self.0.clone()
    }

    fn from_slice(values: &[f32]) -> Option<Self> {
        (values.len() == Self::dim()).then(|| TableBox(values.to_vec()))
    }
}

impl ActionSpace for TableBox {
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

impl<G: Group> GroupAction<G> for TableBox {
    fn act(&self, g: G) -> Self {
        ActiveTables::with(|tables| match tables {
            ActionTables::Box { tables, .. } => TableBox(tables[g.element_index()].apply(&self.0)),
            ActionTables::Discrete(_) => unreachable!("a continuous run installs box tables"),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use symrl::group::{Mirror, C4};

    /// The tests install tables, one at a time.
    static SERIAL: Mutex<()> = Mutex::new(());

    fn serial() -> std::sync::MutexGuard<'static, ()> {
        SERIAL.lock().unwrap_or_else(PoisonError::into_inner)
    }

    fn mirror_tables(n: usize) -> Arc<RunTables> {
        let mut images: Vec<usize> = (0..n).collect();
        images.swap(0, 1);
        let swap = Permutation::from_images(images).unwrap();
        Arc::new(RunTables {
            group: FiniteGroup::of(&[Mirror::Reflect]).unwrap(),
            actions: ActionTables::Discrete(vec![Permutation::identity(n), swap]),
        })
    }

    #[test]
    fn discrete_actions_move_by_the_installed_tables_and_count_them() {
        let _serial = serial();
        let (moved, count, names) = ActiveTables::install(&mirror_tables(300), || {
            let reflect = PyElement::elements()[1];
            let moved: Vec<usize> = [0, 1, 2, 299]
                .iter()
                .map(|&i| TableDiscrete::new(i).act(reflect).index())
                .collect();
            (moved, TableDiscrete::count(), TableDiscrete::names().len())
        })
        .unwrap();
        assert_eq!(moved, [1, 0, 2, 299]);
        assert_eq!((count, names), (300, 300));
        let none = ActiveTables::install(&mirror_tables(3), || TableDiscrete::from_index(3));
        assert_eq!(none.unwrap(), None);
    }

    #[test]
    fn one_call_runs_at_a_time_and_a_panic_is_an_error_not_a_busy_lock() {
        let _serial = serial();
        let tables = mirror_tables(3);
        let nested =
            ActiveTables::install(&tables, || ActiveTables::install(&tables, || ()).is_err());
        assert_eq!(nested.ok(), Some(true));
        let panicked = ActiveTables::install(&tables, || panic!("a bug"));
        pyo3::prepare_freethreaded_python();
        let err = panicked.unwrap_err().to_string();
        assert!(
            err.contains("internal error in symrl") && err.contains("a bug"),
            "{err}"
        );
        assert_eq!(ActiveTables::install(&tables, || 7).unwrap(), 7);
    }

    #[test]
    fn boxes_take_the_installed_bounds_size_and_signed_permutations() {
        let _serial = serial();
        let turn = symrl::tables::signed_from_gather(&[1, 0], &[-1.0, 1.0]).unwrap();
        let c4 = symrl::tables::GroupTables::<C4, _>::from_generators(vec![turn]).unwrap();
        let tables = Arc::new(RunTables {
            group: FiniteGroup::of(&[C4::new(1)]).unwrap(),
            actions: ActionTables::Box {
                tables: c4.tables().to_vec(),
                low: vec![-1.0; 2],
                high: vec![1.0; 2],
            },
        });
        let (moved, low, dim, short) = ActiveTables::install(&tables, || {
            let a = TableBox::from_slice(&[0.5, 0.25]).unwrap();
            (
                a.act(PyElement::elements()[1]).to_vec(),
                TableBox::low(),
                TableBox::dim(),
                TableBox::from_slice(&[1.0]),
            )
        })
        .unwrap();
        assert_eq!(moved, [-0.25, 0.5]);
        assert_eq!(low, [-1.0, -1.0]);
        assert_eq!((dim, short), (2, None));
    }
}
