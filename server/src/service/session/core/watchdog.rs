//! The watchdog: a trace never drives on without its teacher. During a trace
//! that had a teacher connected, losing the last connection halts the robot
//! at once and sets a deadline [`TEACHER_LOST_GRACE`] away; a teacher back in
//! time clears it (the robot waits for the next command), and otherwise the
//! trace ends (`teacher_lost`).

use std::time::Instant;

use crate::episode::{halt_robot, EpisodeEnd, EpisodeMode};

use super::super::effect::{Effects, Outcome, Outside};
use super::super::TEACHER_LOST_GRACE;
use super::SessionCore;

impl SessionCore {
    /// The watchdog's deadline, while it runs.
    pub(crate) fn teacher_lost_deadline(&self) -> Option<Instant> {
        self.running
            .as_ref()
            .and_then(|running| running.teacher_lost_deadline)
    }

    /// The number of teacher connections changed; `outside` says whether
    /// any is left.
    pub(crate) fn teacher_presence_changed(&mut self, outside: &Outside) {
        let Some(running) = self.running.as_mut() else {
            return;
        };
        if running.episode.params.mode != EpisodeMode::Trace {
            return;
        }
        if outside.teacher_connected {
            running.teacher_seen = true;
            running.teacher_lost_deadline = None;
        } else if running.teacher_seen && running.teacher_lost_deadline.is_none() {
            halt_robot(&mut running.episode);
            running.waiting_for_first_command = true;
            running.teacher_lost_deadline = Some(outside.now + TEACHER_LOST_GRACE);
            tracing::warn!(session = %self.row.id, "teacher connection lost during a trace: robot halted");
        }
    }

    /// The watchdog's deadline has come: the trace ends unless a teacher is
    /// back.
    pub(crate) fn teacher_grace_over(&mut self, outside: &Outside) -> Outcome<()> {
        let mut effects = Effects::default();
        let Some(running) = self.running.as_mut() else {
            return effects.reply(Ok(()));
        };
        running.teacher_lost_deadline = None;
        if outside.teacher_connected {
            return effects.reply(Ok(()));
        }
        running.episode.ended = Some(EpisodeEnd::TeacherLost);
        tracing::warn!(session = %self.row.id, "teacher did not come back: trace ended");
        let ended = self.end_episode(None, outside, &mut effects);
        effects.reply(ended.map(|_| ()))
    }
}
