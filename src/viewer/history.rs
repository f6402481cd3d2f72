//! Undo and redo of edits.
//!
//! Before each edit the viewer pushes a [`Snapshot`]: the model and the
//! live system as they were. Undo swaps the present for the last snapshot
//! (and keeps the present for redo); a new edit clears the redo side.
//! Restoring the live system too, not only the model, means undo puts the
//! particles back where they were, not where the model started them.
//! The stack keeps the last [`DEPTH`] edits.

use super::model::Model;
use crate::sim::{ForceHandle, MouseSpring, ParticleSystem};

/// Edits kept for undo.
pub const DEPTH: usize = 200;

/// The state before (or after) one edit.
#[derive(Clone, Debug)]
pub struct Snapshot {
    /// What the edit was ("add particle", …), shown on the undo button.
    pub label: String,
    /// The model.
    pub model: Model,
    /// The live system.
    pub system: ParticleSystem,
    /// Its mouse springs.
    pub mouse: Vec<ForceHandle<MouseSpring>>,
}

/// The undo and redo stacks.
#[derive(Clone, Debug, Default)]
pub struct History {
    undo: Vec<Snapshot>,
    redo: Vec<Snapshot>,
    merge: bool,
}

impl History {
    /// Record the state before an edit; forgets the redo side.
    pub fn push(&mut self, before: Snapshot) {
        let merge = std::mem::take(&mut self.merge);
        if merge && self.redo.is_empty() && self.undo_label() == Some(before.label.as_str()) {
            // The same continuing edit (a slider drag): keep the state from
            // before it began.
            return;
        }
        if self.undo.len() == DEPTH {
            self.undo.remove(0);
        }
        self.undo.push(before);
        self.redo.clear();
    }

    /// Make the next [`push`](Self::push) part of the last edit when it has
    /// the same label (a slider being dragged is one edit, not one per frame).
    pub fn merge_next(&mut self) {
        self.merge = true;
    }

    /// Step back: returns the snapshot to restore, taking `present` for redo.
    pub fn undo(&mut self, present: Snapshot) -> Option<Snapshot> {
        let back = self.undo.pop()?;
        self.redo.push(Snapshot {
            label: back.label.clone(),
            ..present
        });
        Some(back)
    }

    /// Step forward again after an undo.
    pub fn redo(&mut self, present: Snapshot) -> Option<Snapshot> {
        let forward = self.redo.pop()?;
        self.undo.push(Snapshot {
            label: forward.label.clone(),
            ..present
        });
        Some(forward)
    }

    /// The label of the edit undo would revert.
    pub fn undo_label(&self) -> Option<&str> {
        self.undo.last().map(|s| s.label.as_str())
    }

    /// The label of the edit redo would repeat.
    pub fn redo_label(&self) -> Option<&str> {
        self.redo.last().map(|s| s.label.as_str())
    }

    /// Number of edits that can be undone.
    pub fn len(&self) -> usize {
        self.undo.len()
    }

    /// Whether nothing can be undone.
    pub fn is_empty(&self) -> bool {
        self.undo.is_empty()
    }

    /// Forget everything.
    pub fn clear(&mut self) {
        self.undo.clear();
        self.redo.clear();
    }
}
