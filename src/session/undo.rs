//! The undo history of a session: the state before the last accepted press, and the cell the last press
//! updated.

use crate::game::Game;
use crate::learner::Learner;

/// The state to return to when a press is undone.
pub(super) struct UndoPoint {
    pub game: Game,
    pub learner: Learner,
    pub problem: u32,
    pub trial: u32,
    pub last_update: Option<(usize, usize)>,
}

/// One step of undo: the last accepted press can be taken back, once.
#[derive(Default)]
pub(super) struct UndoHistory {
    point: Option<UndoPoint>,
    /// The (location, toy) cell of the last update.
    last_update: Option<(usize, usize)>,
}

impl UndoHistory {
    /// Keeps the state before a press that is about to be applied.
    pub fn save(&mut self, game: &Game, learner: &Learner) {
        self.point = Some(UndoPoint {
            game: game.clone(),
            learner: learner.clone(),
            problem: game.problem(),
            trial: game.current_trial(),
            last_update: self.last_update,
        });
    }

    /// The state to go back to, once; the last update becomes the one before the press.
    pub fn take(&mut self) -> Option<UndoPoint> {
        let point = self.point.take()?;
        self.last_update = point.last_update;
        Some(point)
    }

    pub fn can_undo(&self) -> bool {
        self.point.is_some()
    }

    pub fn last_update(&self) -> Option<(usize, usize)> {
        self.last_update
    }

    pub fn updated(&mut self, cell: (usize, usize)) {
        self.last_update = Some(cell);
    }
}
