//! The storage-fault policy, the core's half: while the writer waits out a
//! storage fault (a full disk, a read-only file), the running episode ends at
//! once (`storage_unavailable`), so that no more steps pile up in memory, and
//! new episodes and teaching are refused with a 503 naming the cause
//! (`refuse_while_storage_fails`, called by every input that would have to be
//! stored). Watchers are told once per fault, and each time it ends an
//! episode. The shell's half, `persist.rs`, never lets the session wait on
//! the disk for that episode's end: the writer keeps it and it is announced
//! once it commits.

use crate::store::StorageFault;

use super::super::effect::{Broadcast, Effects, Outcome, Outside};
use super::super::STORAGE_UNAVAILABLE_END;
use super::SessionCore;

impl SessionCore {
    /// The writer's storage fault changed (to `outside.storage_fault`).
    pub(crate) fn storage_changed(&mut self, outside: &Outside) -> Outcome<()> {
        let mut effects = Effects::default();
        match outside.storage_fault {
            Some(fault) => self.storage_failed(fault, outside, &mut effects),
            None => self.announced_fault = None,
        }
        effects.reply(Ok(()))
    }

    /// The writer cannot store: say so to every watcher and end the running
    /// episode now. The episode is kept by the writer and stored once the
    /// storage is back.
    pub(super) fn storage_failed(
        &mut self,
        fault: StorageFault,
        outside: &Outside,
        effects: &mut Effects,
    ) {
        let running = self.running.as_ref().map(|running| running.number);
        let message = match running {
            Some(number) => format!(
                "{}: episode {number} was ended and is kept in memory until it can be stored; \
                 no new episode can start until then",
                fault.describe()
            ),
            None => format!(
                "{}: no new episode can start until it can be stored again",
                fault.describe()
            ),
        };
        if self.announced_fault != Some(fault) || running.is_some() {
            self.announced_fault = Some(fault);
            effects.broadcast(Broadcast::StorageUnavailable(message));
        }
        if running.is_some() {
            tracing::warn!(
                session = %self.row.id,
                cause = fault.name(),
                "storage unavailable: running episode ended",
            );
            // There is an episode to end, so this cannot fail.
            let _ = self.end_episode(Some(STORAGE_UNAVAILABLE_END), outside, effects);
        }
    }
}
