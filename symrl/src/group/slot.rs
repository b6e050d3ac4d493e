//! Groups built at run time as [`Group`]s: a [`Slot`] holds a [`FiniteGroup`], and the
//! [`Element`]s of the slot's type are its elements.
//!
//! A [`Group`] lists its elements without a value at hand (`G::elements()`), so a group
//! built at run time lives where its type can find it: in a `static` slot that belongs to a
//! type (a [`GroupSlot`], declared with [`group_slot!`](crate::group_slot)). Each type holds
//! one group at a time; two groups in one program are two slot types. Elements are indices
//! (`Copy`, two bytes) and compose through the installed table, so the trainer, the
//! ensemble, the regularizers, the normaliser and checkpoints take them like any group.
//!
//! ```
//! use symrl::group::{Element, FiniteGroup, Group, GroupSlot, Sym};
//!
//! symrl::group_slot! {
//!     /// The permutations of three legs.
//!     pub Legs
//! }
//!
//! let group = FiniteGroup::of(&[Sym::<3>::swap(0, 1), Sym::<3>::swap(1, 2)])?;
//! Legs::install(&group)?;
//! type G = Element<Legs>;
//! assert_eq!(G::order(), 6);
//! let g = G::elements()[3];
//! assert_eq!(g.compose(g.inverse()), G::identity());
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

use super::{FiniteGroup, Group};
use std::fmt;
use std::hash::{Hash, Hasher};
use std::marker::PhantomData;
use std::sync::{Mutex, PoisonError, RwLock};

/// A type that owns a [`Slot`]: its [`Element`]s are the elements of the group installed
/// there. Declare one with [`group_slot!`](crate::group_slot).
pub trait GroupSlot: Sized + Send + Sync + 'static {
    /// The slot.
    fn slot() -> &'static Slot<Self>;

    /// Installs `group` in the slot, once: installing the same group again is a no-op.
    ///
    /// # Errors
    /// When the slot holds another group (its elements may be in use).
    fn install(group: &FiniteGroup) -> Result<(), SlotError> {
        Self::slot().install(group)
    }
}

/// Why a group cannot be installed.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum SlotError {
    /// The slot holds another group.
    #[error(
        "the group slot {slot} holds another group ({installed} elements); declare another \
         slot type for a second group"
    )]
    Occupied {
        /// The slot's type.
        slot: &'static str,
        /// The order of the group it holds.
        installed: usize,
    },
}

/// The installed group with its elements as values of the slot's element type.
struct Installed<S: 'static> {
    group: FiniteGroup,
    elements: Vec<Element<S>>,
}

/// Where a [`GroupSlot`] type keeps its group: the current one, and every one installed
/// before (kept, so that `'static` element lists stay valid; a slot holds as many groups as
/// were ever installed in it, each once).
pub struct Slot<S: 'static> {
    current: RwLock<Option<&'static Installed<S>>>,
    installed: Mutex<Vec<&'static Installed<S>>>,
}

impl<S: GroupSlot> Default for Slot<S> {
    fn default() -> Self {
        Self::new()
    }
}

impl<S: GroupSlot> Slot<S> {
    /// An empty slot (for a `static`).
    pub const fn new() -> Self {
        Slot {
            current: RwLock::new(None),
            installed: Mutex::new(Vec::new()),
        }
    }

    /// Installs `group`, once (see [`GroupSlot::install`]).
    ///
    /// # Errors
    /// When the slot holds another group.
    pub fn install(&self, group: &FiniteGroup) -> Result<(), SlotError> {
        match self.get() {
            Some(current) if current == group => Ok(()),
            Some(current) => Err(SlotError::Occupied {
                slot: std::any::type_name::<S>(),
                installed: current.order(),
            }),
            None => {
                self.replace(group);
                Ok(())
            }
        }
    }

    /// Makes `group` the slot's group, whatever it held. For hosts that run one job at a
    /// time with a group each (the Python package): elements of the group held before
    /// become elements of `group`, so replace only between jobs.
    pub fn replace(&self, group: &FiniteGroup) {
        let mut installed = self
            .installed
            .lock()
            .unwrap_or_else(PoisonError::into_inner);
        let entry = match installed.iter().find(|i| i.group == *group) {
            Some(&entry) => entry,
            None => {
                let entry: &'static Installed<S> = Box::leak(Box::new(Installed {
                    group: group.clone(),
                    elements: (0..group.order()).map(Element::new).collect(),
                }));
                installed.push(entry);
                entry
            }
        };
        *self.current.write().unwrap_or_else(PoisonError::into_inner) = Some(entry);
    }

    /// The group installed, if any.
    pub fn get(&self) -> Option<&'static FiniteGroup> {
        self.entry().map(|i| &i.group)
    }

    fn entry(&self) -> Option<&'static Installed<S>> {
        *self.current.read().unwrap_or_else(PoisonError::into_inner)
    }

    fn installed(&self) -> &'static Installed<S> {
        self.entry().unwrap_or_else(|| {
            panic!(
                "no group is installed in the slot {0}: call {0}::install(&group) before using its elements",
                std::any::type_name::<S>()
            )
        })
    }
}

/// Declares a [`GroupSlot`] type: `symrl::group_slot!(pub Quadruped);` makes a unit struct
/// `Quadruped` with a slot of its own, so that
/// [`Element<Quadruped>`](crate::group::Element) is a group once
/// `Quadruped::install(&group)` ran.
#[macro_export]
macro_rules! group_slot {
    ($(#[$meta:meta])* $vis:vis $name:ident) => {
        $(#[$meta])*
        #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
        $vis struct $name;

        impl $crate::group::GroupSlot for $name {
            fn slot() -> &'static $crate::group::Slot<Self> {
                static SLOT: $crate::group::Slot<$name> = $crate::group::Slot::new();
                &SLOT
            }
        }
    };
}

/// An element of the group installed in the slot of `S`.
///
/// # Panics
/// The group operations panic while no group is installed (the message says which slot).
pub struct Element<S> {
    index: u16,
    slot: PhantomData<fn() -> S>,
}

impl<S> Element<S> {
    fn new(index: usize) -> Self {
        Element {
            index: u16::try_from(index).expect("MAX_ORDER fits u16"),
            slot: PhantomData,
        }
    }

    /// The element's index in its group (the position in `elements()`).
    pub fn index(self) -> usize {
        usize::from(self.index)
    }
}

impl<S: GroupSlot> Element<S> {
    /// The installed group's element of index `index`, if it has one.
    pub fn from_index(index: usize) -> Option<Self> {
        (index < S::slot().installed().group.order()).then(|| Element::new(index))
    }

    /// The group the element belongs to.
    pub fn group() -> &'static FiniteGroup {
        &S::slot().installed().group
    }
}

impl<S> Clone for Element<S> {
    fn clone(&self) -> Self {
        *self
    }
}

impl<S> Copy for Element<S> {}

impl<S> PartialEq for Element<S> {
    fn eq(&self, other: &Self) -> bool {
        self.index == other.index
    }
}

impl<S> Eq for Element<S> {}

impl<S> Hash for Element<S> {
    fn hash<H: Hasher>(&self, state: &mut H) {
        self.index.hash(state);
    }
}

impl<S: GroupSlot> fmt::Debug for Element<S> {
    /// The element's name in the installed group (`#index` while none is installed).
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match S::slot().get() {
            Some(group) if self.index() < group.order() => {
                f.write_str(&group.names()[self.index()])
            }
            _ => write!(f, "#{}", self.index),
        }
    }
}

impl<S: GroupSlot> Group for Element<S> {
    fn elements() -> &'static [Self] {
        &S::slot().installed().elements
    }

    fn identity() -> Self {
        Element::new(0)
    }

    fn compose(self, other: Self) -> Self {
        Element::new(Self::group().compose(self.index(), other.index()))
    }

    fn inverse(self) -> Self {
        Element::new(Self::group().inverse(self.index()))
    }

    fn order() -> usize {
        Self::group().order()
    }

    fn element_index(self) -> usize {
        self.index()
    }

    fn signature() -> String {
        Self::group().signature().to_owned()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::group::{Mirror, D4};
    use crate::laws::check_group;

    crate::group_slot!(Square);
    crate::group_slot!(Once);

    #[test]
    fn a_slot_group_obeys_the_group_laws_and_names_its_elements() {
        let group = FiniteGroup::of(&[D4::rotation(1), D4::FLIP_X]).unwrap();
        Square::install(&group).unwrap();
        check_group::<Element<Square>>().unwrap();
        let names: Vec<String> = Element::<Square>::elements()
            .iter()
            .map(|g| format!("{g:?}"))
            .collect();
        assert_eq!(names, group.names());
        assert!(Element::<Square>::from_index(8).is_none());
    }

    #[test]
    fn a_slot_takes_one_group() {
        let mirror = FiniteGroup::of(&[Mirror::Reflect]).unwrap();
        let square = FiniteGroup::of(&[D4::rotation(1), D4::FLIP_X]).unwrap();
        Once::install(&mirror).unwrap();
        Once::install(&mirror).unwrap();
        let err = Once::install(&square).unwrap_err();
        assert!(
            err.to_string().contains("another group (2 elements)"),
            "{err}"
        );
        Once::slot().replace(&square);
        assert_eq!(Element::<Once>::order(), 8);
        Once::slot().replace(&mirror);
        assert_eq!(Element::<Once>::order(), 2);
        assert_eq!(
            Once::slot().installed.lock().unwrap().len(),
            2,
            "each group kept once"
        );
    }
}
