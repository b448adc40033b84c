//! Aggregates of many runs and the summary.json written beside the figures.
//! The JSON rows are their own structs: run outcomes stay free to change.

use serde::Serialize;

use super::channel::RecognitionTally;
use super::run::RunOutcome;
use super::spec::{action_mode_name, TeacherKind, TeachingMode};
use crate::episode::EpisodeEnd;
use crate::learn::ActionMode;
use crate::teacher::TeacherParams;

/// One run, as written to summary.json.
#[derive(Clone, Debug, Serialize)]
pub struct RunRow {
    /// World name.
    pub world: String,
    /// `rl`, `rl-f` or `rl-t-f`.
    pub mode: String,
    /// `continuous` or `discrete`.
    pub actions: String,
    /// Seed.
    pub seed: u64,
    /// Whether it learned within the budget.
    pub learned: bool,
    /// Training episodes until learned (null if it did not learn).
    pub episodes_to_learn: Option<u32>,
    /// Simulated minutes of training.
    pub sim_minutes: f64,
    /// Wall-clock seconds the run took.
    pub wall_seconds: f64,
    /// Simulated steps, training and evaluation.
    pub steps: u64,
    /// Teaching events.
    pub feedback_events: u32,
    /// States created.
    pub states: usize,
    /// Learning episodes (traces excluded) that reached the goal: whether the
    /// robot's own exploration found it at all.
    pub training_goals: u32,
    /// Learning episodes that ended in a collision.
    pub training_collisions: u32,
    /// Learned greedy path length, metres (null if it did not learn).
    pub path_length_m: Option<f32>,
    /// What the robot heard of the teacher's voice (with `--teacher-voice`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub recognition: Option<RecognitionTally>,
}

/// One world, mode and action mode, over its seeds.
#[derive(Clone, Debug, Serialize)]
pub struct SummaryRow {
    /// World name.
    pub world: String,
    /// Teaching mode name.
    pub mode: String,
    /// Action mode name.
    pub actions: String,
    /// Mean training episodes over all seeds (a run that did not learn counts its whole budget).
    pub episodes_mean: f64,
    /// Standard deviation of the same.
    pub episodes_std: f64,
    /// Lower quartile, median and upper quartile of the training episodes
    /// over the seeds (the spread of Table 2's figure; linear interpolation).
    pub episodes_quartiles: [f64; 3],
    /// Mean simulated minutes of training over all seeds.
    pub sim_minutes_mean: f64,
    /// Quartiles of the simulated minutes, as for the episodes.
    pub sim_minutes_quartiles: [f64; 3],
    /// Fraction of seeds that learned.
    pub learned_fraction: f64,
    /// Mean learned path length over the seeds that learned (null if none).
    pub path_length_m_mean: Option<f64>,
    /// Mean states created.
    pub states_mean: f64,
    /// Share of all learning episodes (traces excluded) that reached the goal.
    pub learning_goal_fraction: f64,
    /// Share of all learning episodes that ended in a collision.
    pub learning_collision_fraction: f64,
    /// The learner's profile (`teachbot` or `paper`).
    pub learner: String,
    /// The teacher's utterances per simulated minute of learning episodes
    /// (traces excluded), mean over the row's runs (0 without feedback).
    pub utterances_per_minute: f64,
    /// Mean delay from the moment judged to the word's arrival at the
    /// learner, seconds, over the row's utterances (null if none).
    pub feedback_delay_s_mean: Option<f64>,
}

/// The simulated teacher of an experiment, as written to summary.json.
#[derive(Clone, Debug, Serialize)]
pub struct TeacherSummary {
    /// `human` or `oracle`.
    pub kind: String,
    /// Human: utterances a minute while there is something to say.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub utterances_per_minute: Option<f64>,
    /// Human: fewest seconds between two words.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub min_gap_s: Option<f64>,
    /// Human: median delay from the moment judged to the word's arrival, seconds.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub delay_median_s: Option<f64>,
    /// Human: standard deviation of the delay's logarithm.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub delay_log_sigma: Option<f64>,
    /// Human: share of moments worth a word that pass unremarked.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub miss_rate: Option<f64>,
    /// Oracle: share of learning steps judged aloud.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub feedback_fraction: Option<f64>,
    /// Share of commands heard as another action.
    pub wrong_command_rate: f64,
    /// Share of qualifiers flipped to their opposite.
    pub wrong_qualifier_rate: f64,
}

impl TeacherSummary {
    /// The summary of a teacher of `kind` with `params`.
    pub fn new(kind: &TeacherKind, params: &TeacherParams) -> TeacherSummary {
        let human = match kind {
            TeacherKind::Human(human) => Some(human),
            TeacherKind::Oracle => None,
        };
        TeacherSummary {
            kind: kind.name().to_string(),
            utterances_per_minute: human.map(|h| h.utterances_per_minute),
            min_gap_s: human.map(|h| h.min_gap_s),
            delay_median_s: human.map(|h| h.delay.median_s),
            delay_log_sigma: human.map(|h| h.delay.log_sigma),
            miss_rate: human.map(|h| h.miss_rate),
            feedback_fraction: human.is_none().then_some(params.feedback_fraction),
            wrong_command_rate: params.wrong_command_rate,
            wrong_qualifier_rate: params.wrong_qualifier_rate,
        }
    }
}

/// The whole summary.json.
#[derive(Clone, Debug, Serialize)]
pub struct SummaryFile {
    /// Every run.
    pub runs: Vec<RunRow>,
    /// Aggregates per world, mode and action mode.
    pub summary: Vec<SummaryRow>,
    /// Simulated steps per second of wall time over the whole experiment.
    pub sim_steps_per_second: f64,
    /// The definition of "learned" used for every mode.
    pub learned_definition: String,
    /// The simulated teacher.
    pub teacher: TeacherSummary,
    /// The teacher's real voice, when it spoke (`--teacher-voice`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub teacher_voice: Option<TeacherVoiceSummary>,
}

/// How well the recognizer heard the teacher's voice over a whole experiment.
#[derive(Clone, Debug, Serialize)]
pub struct TeacherVoiceSummary {
    /// The language spoken.
    pub language: String,
    /// The recognizer.
    pub engine: String,
    /// Counts over every run.
    #[serde(flatten)]
    pub tally: RecognitionTally,
    /// Share understood with exactly the meaning said.
    pub accuracy: Option<f64>,
    /// The same, of the words said alone.
    pub accuracy_alone: Option<f64>,
    /// The same, of the words said inside carrier sentences.
    pub accuracy_in_sentences: Option<f64>,
}

impl TeacherVoiceSummary {
    /// The summary of `tally`.
    pub fn new(language: &str, engine: &str, tally: RecognitionTally) -> TeacherVoiceSummary {
        TeacherVoiceSummary {
            language: language.to_string(),
            engine: engine.to_string(),
            tally,
            accuracy: tally.accuracy(),
            accuracy_alone: tally.accuracy_alone(),
            accuracy_in_sentences: tally.accuracy_in_sentences(),
        }
    }

    /// One line for the terminal.
    pub fn line(&self) -> String {
        let share = |n: u32| 100.0 * f64::from(n) / f64::from(self.tally.utterances.max(1));
        let percent = |accuracy: Option<f64>| {
            accuracy.map_or_else(|| "-".to_owned(), |a| format!("{:.1}%", 100.0 * a))
        };
        format!(
            "teacher's voice ({}, espeak-ng -> {}): {} utterances, {:.1}% understood, {:.1}% misheard, {:.1}% missed \
             (words alone {}, inside {} sentences {})",
            self.language,
            self.engine,
            self.tally.utterances,
            share(self.tally.understood),
            share(self.tally.misheard),
            share(self.tally.missed),
            percent(self.accuracy_alone),
            self.tally.in_sentences,
            percent(self.accuracy_in_sentences),
        )
    }
}

/// Learning episodes (traces excluded) of a run that ended as `end`.
fn count_learning_episodes(outcome: &RunOutcome, end: EpisodeEnd) -> u32 {
    outcome
        .episode_figures
        .iter()
        .filter(|figures| !figures.is_trace && figures.end == Some(end))
        .count() as u32
}

/// Converts one outcome (with its wall time) into its JSON row.
pub fn run_row(outcome: &RunOutcome, wall_seconds: f64) -> RunRow {
    RunRow {
        world: outcome.world.clone(),
        mode: outcome.mode.name().to_string(),
        actions: action_mode_name(outcome.action_mode).to_string(),
        seed: outcome.seed,
        learned: outcome.learned,
        episodes_to_learn: outcome.learned.then_some(outcome.episodes),
        sim_minutes: outcome.sim_minutes,
        wall_seconds,
        steps: outcome.steps,
        feedback_events: outcome.feedback_events,
        states: outcome.states,
        training_goals: count_learning_episodes(outcome, EpisodeEnd::ReachedGoal),
        training_collisions: count_learning_episodes(outcome, EpisodeEnd::Collided),
        path_length_m: outcome.path_length_m,
        recognition: outcome.recognition,
    }
}

/// Mean and population standard deviation; (0, 0) for no values.
pub fn mean_and_std(values: &[f64]) -> (f64, f64) {
    if values.is_empty() {
        return (0.0, 0.0);
    }
    let n = values.len() as f64;
    let mean = values.iter().sum::<f64>() / n;
    let variance = values.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / n;
    (mean, variance.sqrt())
}

/// The quartiles (25%, 50%, 75%) of `values`, by linear interpolation
/// between order statistics; zeros for no values.
pub fn quartiles(values: &[f64]) -> [f64; 3] {
    if values.is_empty() {
        return [0.0; 3];
    }
    let mut sorted = values.to_vec();
    sorted.sort_by(f64::total_cmp);
    let at = |q: f64| {
        let position = q * (sorted.len() - 1) as f64;
        let (low, high) = (position.floor() as usize, position.ceil() as usize);
        sorted[low] + (position - low as f64) * (sorted[high] - sorted[low])
    };
    [at(0.25), at(0.5), at(0.75)]
}

/// Aggregates the outcomes of one world, mode and action mode.
pub fn summarize(
    world: &str,
    mode: TeachingMode,
    action_mode: ActionMode,
    learner: &str,
    outcomes: &[&RunOutcome],
) -> SummaryRow {
    let learning = |o: &&RunOutcome| {
        o.episode_figures.iter().filter(|f| !f.is_trace).fold(
            (0u32, 0.0, 0.0),
            |(n, seconds, delay), f| {
                (
                    n + f.utterances,
                    seconds + f.sim_seconds,
                    delay + f.feedback_delay_sum_s,
                )
            },
        )
    };
    let per_run: Vec<(u32, f64, f64)> = outcomes.iter().map(learning).collect();
    let rates: Vec<f64> = per_run
        .iter()
        .map(|&(n, seconds, _)| f64::from(n) / (seconds / 60.0).max(1e-9))
        .collect();
    let utterances: u32 = per_run.iter().map(|r| r.0).sum();
    let delay_sum_s: f64 = per_run.iter().map(|r| r.2).sum();
    let episodes: Vec<f64> = outcomes.iter().map(|o| o.episodes as f64).collect();
    let minutes: Vec<f64> = outcomes.iter().map(|o| o.sim_minutes).collect();
    let states: Vec<f64> = outcomes.iter().map(|o| o.states as f64).collect();
    let paths: Vec<f64> = outcomes
        .iter()
        .filter_map(|o| o.path_length_m.map(f64::from))
        .collect();
    let (episodes_mean, episodes_std) = mean_and_std(&episodes);
    let learning_episodes: u32 = outcomes
        .iter()
        .map(|o| o.episode_figures.iter().filter(|f| !f.is_trace).count() as u32)
        .sum();
    let share_ending = |end| {
        let count: u32 = outcomes
            .iter()
            .map(|o| count_learning_episodes(o, end))
            .sum();
        f64::from(count) / f64::from(learning_episodes.max(1))
    };
    SummaryRow {
        world: world.to_string(),
        mode: mode.name().to_string(),
        actions: action_mode_name(action_mode).to_string(),
        episodes_mean,
        episodes_std,
        episodes_quartiles: quartiles(&episodes),
        sim_minutes_mean: mean_and_std(&minutes).0,
        sim_minutes_quartiles: quartiles(&minutes),
        learned_fraction: if outcomes.is_empty() {
            0.0
        } else {
            outcomes.iter().filter(|o| o.learned).count() as f64 / outcomes.len() as f64
        },
        path_length_m_mean: (!paths.is_empty()).then(|| mean_and_std(&paths).0),
        states_mean: mean_and_std(&states).0,
        learning_goal_fraction: share_ending(EpisodeEnd::ReachedGoal),
        learning_collision_fraction: share_ending(EpisodeEnd::Collided),
        learner: learner.to_string(),
        utterances_per_minute: mean_and_std(&rates).0,
        feedback_delay_s_mean: (utterances > 0).then(|| delay_sum_s / f64::from(utterances)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::experiment::run::EpisodeFigures;

    fn figures(is_trace: bool, end: EpisodeEnd) -> EpisodeFigures {
        EpisodeFigures {
            is_trace,
            steps: 10,
            sim_seconds: 2.5,
            total_reward: 0.0,
            end: Some(end),
            states_after: 1,
            feedback_events: 0,
            evaluation_end: None,
            utterances: 0,
            feedback_delay_sum_s: 0.0,
        }
    }

    #[test]
    fn learning_episodes_are_counted_by_how_they_ended_and_traces_are_not() {
        let outcome = RunOutcome {
            world: "t1".into(),
            mode: TeachingMode::RlTF,
            action_mode: ActionMode::Continuous,
            seed: 0,
            learned: false,
            episodes: 5,
            sim_minutes: 0.2,
            steps: 50,
            feedback_events: 0,
            states: 1,
            path_length_m: None,
            greedy_path: Vec::new(),
            episode_figures: vec![
                // A trace that reached the goal is the teacher's doing.
                figures(true, EpisodeEnd::ReachedGoal),
                figures(false, EpisodeEnd::ReachedGoal),
                figures(false, EpisodeEnd::Collided),
                figures(false, EpisodeEnd::Collided),
                figures(false, EpisodeEnd::StepLimit),
            ],
            recognition: None,
        };
        let row = run_row(&outcome, 1.0);
        assert_eq!((row.training_goals, row.training_collisions), (1, 2));
        let summary = summarize(
            "t1",
            TeachingMode::RlTF,
            ActionMode::Continuous,
            "teachbot",
            &[&outcome],
        );
        assert!((summary.learning_goal_fraction - 0.25).abs() < 1e-12);
        assert!((summary.learning_collision_fraction - 0.5).abs() < 1e-12);
    }

    #[test]
    fn quartiles_interpolate_between_order_statistics() {
        // 1..=5: positions 1, 2, 3 of 0..4.
        assert_eq!(quartiles(&[5.0, 1.0, 3.0, 2.0, 4.0]), [2.0, 3.0, 4.0]);
        // 1, 2, 3, 4: positions 0.75, 1.5, 2.25.
        assert_eq!(quartiles(&[1.0, 2.0, 3.0, 4.0]), [1.75, 2.5, 3.25]);
        assert_eq!(quartiles(&[]), [0.0; 3]);
    }

    #[test]
    fn mean_and_std_of_a_small_sample() {
        // 2, 4, 4, 4, 5, 5, 7, 9: mean 5, population std 2.
        let (mean, std) = mean_and_std(&[2.0, 4.0, 4.0, 4.0, 5.0, 5.0, 7.0, 9.0]);
        assert!((mean - 5.0).abs() < 1e-12 && (std - 2.0).abs() < 1e-12);
        assert_eq!(mean_and_std(&[]), (0.0, 0.0));
    }
}
