//! Conversions between the core's types, the store's rows and the wire's JSON,
//! written out by hand so each side can change on its own.

use crate::episode::{EpisodeEnd, StepRecord};
use crate::learn::states::StoredState;
use crate::learn::{Action, Learner, N_ACTIONS};
use crate::service::params::SessionParams;
use crate::service::wire::{
    ComponentWire, DefaultMaxStepsWire, EpisodeSummary, QValuesWire, StateWire, StepWire, WorldWire,
};
use crate::service::world_catalog::CatalogWorld;
use crate::sim::World;
use crate::store::{EpisodeRow, EpisodeStatus, StateRow, StateTableChange, StepRow};

/// The wire name of how an episode ended.
pub fn end_reason_name(end: EpisodeEnd) -> &'static str {
    match end {
        EpisodeEnd::ReachedGoal => "reached_goal",
        EpisodeEnd::Collided => "collided",
        EpisodeEnd::StepLimit => "step_limit",
        EpisodeEnd::TeacherStopped => "stopped",
        EpisodeEnd::TeacherLost => "teacher_lost",
    }
}

/// The wire name of an episode's status.
pub fn status_name(status: &EpisodeStatus) -> &'static str {
    match status {
        EpisodeStatus::Running => "running",
        EpisodeStatus::Ended => "ended",
        EpisodeStatus::Interrupted => "interrupted",
    }
}

/// The step row of a step record; `user_reward` is filled in as the teacher speaks.
pub fn step_row(session_id: &str, episode_number: i64, record: &StepRecord) -> StepRow {
    let first = record.choice.map(|choice| choice.first);
    let second = record.choice.and_then(|choice| choice.second);
    let velocity = record
        .choice
        .map(|choice| choice.velocity)
        .unwrap_or_default();
    StepRow {
        session_id: session_id.to_string(),
        episode_number,
        step_idx: i64::from(record.step_idx),
        x_m: f64::from(record.pose_after.x_m),
        y_m: f64::from(record.pose_after.y_m),
        heading_rad: f64::from(record.pose_after.heading_rad),
        state_id: record.state.map(|state| state as i64),
        state_is_new: record.state_is_new,
        first_action: first.map(|(action, _)| action.name().to_string()),
        first_weight: first.map(|(_, weight)| weight),
        second_action: second.map(|(action, _)| action.name().to_string()),
        second_weight: second.map(|(_, weight)| weight),
        linear_m_s: f64::from(velocity.linear_m_s),
        angular_rad_s: f64::from(velocity.angular_rad_s),
        reward: record.task_reward,
        user_reward: 0.0,
    }
}

/// The wire form of a step row.
pub fn step_wire(row: &StepRow) -> StepWire {
    let components = [
        (row.first_action.as_ref(), row.first_weight),
        (row.second_action.as_ref(), row.second_weight),
    ]
    .into_iter()
    .filter_map(|(action, weight)| {
        Some(ComponentWire {
            action: action?.clone(),
            weight: weight?,
        })
    })
    .collect();
    StepWire {
        step_idx: row.step_idx,
        x_m: row.x_m,
        y_m: row.y_m,
        heading_rad: row.heading_rad,
        state_id: row.state_id,
        state_is_new: row.state_is_new,
        components,
        linear_m_s: row.linear_m_s,
        angular_rad_s: row.angular_rad_s,
        reward: row.reward,
        user_reward: row.user_reward,
    }
}

/// The wire form of an episode row.
pub fn episode_summary(row: &EpisodeRow) -> EpisodeSummary {
    let end = row.end.as_ref();
    EpisodeSummary {
        number: row.start.number,
        mode: row.start.mode.clone(),
        status: status_name(&row.status).to_string(),
        speed: row.start.speed,
        max_steps: row.start.max_steps,
        steps: end.map_or(0, |e| e.steps),
        total_reward: end.map_or(0.0, |e| e.total_reward),
        user_reward: end.map_or(0.0, |e| e.user_reward),
        reached_goal: end.is_some_and(|e| e.reached_goal),
        collided: end.is_some_and(|e| e.collided),
        end_reason: end.map(|e| e.end_reason.clone()),
        sim_seconds: end.map_or(0.0, |e| e.sim_seconds),
        path_length_m: end.map_or(0.0, |e| e.path_length_m),
        feedback_events: end.map_or(0, |e| e.feedback_events),
        states_created: end.map_or(0, |e| e.states_created),
        started_at: row.start.started_at.clone(),
        ended_at: end.map(|e| e.ended_at.clone()),
    }
}

/// The rows of every state of a learner. Pearson states store their
/// prototype alone; Gaussian states also their running statistics.
pub fn state_rows(
    session_id: &str,
    learner: &Learner,
    created_in_episode: &[i64],
) -> Vec<StateRow> {
    (0..learner.states.len())
        .map(|state| state_row(session_id, learner, created_in_episode, state))
        .collect()
}

/// The row of one state of a learner.
fn state_row(
    session_id: &str,
    learner: &Learner,
    created_in_episode: &[i64],
    state: usize,
) -> StateRow {
    let gaussian = matches!(
        learner.states.representation(),
        crate::learn::states::StateRepresentation::Gaussian { .. }
    );
    let stored = learner.states.export_state(state);
    StateRow {
        session_id: session_id.to_string(),
        state_id: state as i64,
        mean: gaussian.then(|| stored.mean.clone()),
        sq_dev: gaussian.then(|| stored.sq_dev.clone()),
        count: i64::from(stored.count),
        prototype: stored.prototype,
        q: learner.q.row(state),
        created_in_episode: created_in_episode.get(state).copied().unwrap_or(0),
    }
}

/// What tells whether a state's stored row is out of date: its Q-values
/// (bit for bit), its count (a state's scans change only with it, see
/// `StateStore::count`) and the episode that created it. A few bytes a
/// state, where a copy of the rows would double the learners' memory.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct StoredStateMark {
    q_bits: [u64; N_ACTIONS],
    count: u32,
    created_in_episode: i64,
}

/// The mark of every state of a learner, as it is now.
pub fn state_marks(learner: &Learner, created_in_episode: &[i64]) -> Vec<StoredStateMark> {
    (0..learner.states.len())
        .map(|state| state_mark(learner, created_in_episode, state))
        .collect()
}

fn state_mark(learner: &Learner, created_in_episode: &[i64], state: usize) -> StoredStateMark {
    StoredStateMark {
        q_bits: learner.q.row(state).map(f64::to_bits),
        count: learner.states.count(state),
        created_in_episode: created_in_episode.get(state).copied().unwrap_or(0),
    }
}

/// The change that brings a stored state table marked `stored` to the
/// learner's: the rows of the states that are new or whose mark differs.
/// `stored` becomes the learner's marks, as they will be once the change
/// has committed (if it does not, the caller forgets them, and the next
/// change is the whole table).
pub fn state_table_change(
    session_id: &str,
    learner: &Learner,
    created_in_episode: &[i64],
    stored: &mut Vec<StoredStateMark>,
) -> StateTableChange {
    let now = state_marks(learner, created_in_episode);
    let changed = (0..now.len())
        .filter(|&state| stored.get(state) != Some(&now[state]))
        .map(|state| state_row(session_id, learner, created_in_episode, state))
        .collect();
    let n_states = now.len();
    *stored = now;
    StateTableChange {
        n_states: i64::try_from(n_states).unwrap_or(i64::MAX),
        changed,
    }
}

/// Rebuilds a learner from its stored states, and the episode each state was
/// created in. Refuses rows that are out of order or of the wrong length.
pub fn learner_from_rows(
    params: &SessionParams,
    rows: &[StateRow],
) -> Result<(Learner, Vec<i64>), String> {
    let n_beams = params.sim.laser.n_beams;
    let mut learner = Learner::new(params.learner, n_beams);
    let mut created_in_episode = Vec::with_capacity(rows.len());
    for (expected_id, row) in rows.iter().enumerate() {
        if row.state_id != expected_id as i64 {
            return Err(format!(
                "state ids are not contiguous: found {} where {expected_id} was expected",
                row.state_id
            ));
        }
        let stored = StoredState {
            prototype: row.prototype.clone(),
            mean: row.mean.clone().unwrap_or_else(|| row.prototype.clone()),
            sq_dev: row.sq_dev.clone().unwrap_or_else(|| vec![0.0; n_beams]),
            count: u32::try_from(row.count.max(1)).unwrap_or(u32::MAX),
        };
        let state = learner
            .states
            .restore_state(&stored)
            .map_err(|error| error.to_string())?;
        learner.q.ensure_state(state);
        for (index, value) in row.q.iter().enumerate().take(N_ACTIONS) {
            if let Some(action) = Action::from_index(index) {
                learner.q.set(state, action, *value);
            }
        }
        created_in_episode.push(row.created_in_episode);
    }
    Ok((learner, created_in_episode))
}

/// The wire form of a learner's states and Q-values.
pub fn state_wires(learner: &Learner) -> Vec<StateWire> {
    (0..learner.states.len())
        .map(|state| state_wire(learner, state))
        .collect()
}

/// One state's wire form; `state` must be below `learner.states.len()`.
pub fn state_wire(learner: &Learner, state: usize) -> StateWire {
    let q = learner.q.row(state);
    StateWire {
        id: state as i64,
        prototype: learner.states.prototype(state).to_vec(),
        q: QValuesWire {
            forward: q[Action::Forward.index()],
            backward: q[Action::Backward.index()],
            left: q[Action::Left.index()],
            right: q[Action::Right.index()],
        },
    }
}

/// The wire form of a world of the catalog.
pub fn world_wire(entry: &CatalogWorld) -> WorldWire {
    let world: &World = &entry.world;
    WorldWire {
        name: world.name.clone(),
        origin: entry.origin.as_str().to_string(),
        default_max_steps: DefaultMaxStepsWire {
            trace: entry.step_limits.trace,
            learn: entry.step_limits.learn,
            evaluate: entry.step_limits.learn,
        },
        description: world.description.clone(),
        walls: world
            .walls
            .iter()
            .map(|wall| [wall.a.x, wall.a.y, wall.b.x, wall.b.y])
            .collect(),
        start: [
            world.start.x_m,
            world.start.y_m,
            world.start.heading_rad.to_degrees(),
        ],
        goal_center: [world.goal.center.x, world.goal.center.y],
        goal_radius_m: world.goal.radius_m,
        bounds_min: [world.bounds_min.x, world.bounds_min.y],
        bounds_max: [world.bounds_max.x, world.bounds_max.y],
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::service::params::session_params_from_json;

    #[test]
    fn a_learner_survives_the_round_trip_through_rows() {
        let params = session_params_from_json(None).expect("defaults");
        let n_beams = params.sim.laser.n_beams;
        let mut learner = Learner::new(params.learner, n_beams);
        let scan_a: Vec<f32> = (0..n_beams).map(|beam| 1.0 + beam as f32 * 0.01).collect();
        let scan_b: Vec<f32> = (0..n_beams).map(|beam| 5.0 - beam as f32 * 0.02).collect();
        let a = learner.perceive(&scan_a, true).state.expect("a state");
        let b = learner.perceive(&scan_b, true).state.expect("a state");
        learner.q.set(a, Action::Left, 3.5);
        learner.q.set(b, Action::Backward, -7.25);
        let rows = state_rows("s", &learner, &[1, 2]);
        let (restored, created) = learner_from_rows(&params, &rows).expect("valid rows");
        assert_eq!(created, vec![1, 2]);
        assert_eq!(restored.states, learner.states);
        assert_eq!(restored.q.row(a), learner.q.row(a));
        assert_eq!(restored.q.row(b), learner.q.row(b));

        let mut gap = rows.clone();
        gap.remove(0);
        assert!(learner_from_rows(&params, &gap).is_err());
    }
}
