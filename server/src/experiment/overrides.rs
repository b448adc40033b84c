//! `--set key=value` overrides of the learner, teacher and schedule tunables,
//! so an experiment can vary one parameter without a rebuild. The learner's
//! keys are the rows of [`LEARNER_TUNABLES`]; the simulated teacher's and the
//! schedule's, which mean nothing to a session taught by a person, are the
//! rows of [`EXPERIMENT_TUNABLES`] here, in the same form.

use super::spec::{ExperimentSpec, TeacherKind};
use crate::learn::profile::LearnerProfile;
use crate::learn::tunables::{
    apply_tunables, find_tunable, AppliesWhen, LearnerSetup, Tunable, TunableError, TunableKind,
    TunableValue, LEARNER_TUNABLES,
};

/// Why an override was refused.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum OverrideError {
    /// Not of the form key=value.
    #[error("override {0:?} is not of the form key=value")]
    NotKeyValue(String),
    /// The key is unknown, or its value is refused.
    #[error(transparent)]
    Tunable(#[from] TunableError),
}

const UNIT: TunableKind = TunableKind::Number {
    min: 0.0,
    max: 1.0,
    min_exclusive: false,
};

const HUMAN_TEACHER_ONLY: Option<AppliesWhen> = Some(AppliesWhen::Described(
    "with the human-paced teacher (--teacher human)",
));

/// The simulated teacher's and the schedule's tunables: `--set` only.
pub const EXPERIMENT_TUNABLES: [Tunable<ExperimentSpec>; 10] = [
    Tunable {
        key: "feedback_fraction",
        meaning: "share of learning steps the ideal teacher qualifies",
        kind: UNIT,
        applies_when: None,
        get: |spec| Some(TunableValue::Number(spec.teacher.feedback_fraction)),
        set: |spec, value| spec.teacher.feedback_fraction = value.number(),
    },
    Tunable {
        key: "wrong_command_rate",
        meaning: "share of the teacher's commands that are wrong",
        kind: UNIT,
        applies_when: None,
        get: |spec| Some(TunableValue::Number(spec.teacher.wrong_command_rate)),
        set: |spec, value| spec.teacher.wrong_command_rate = value.number(),
    },
    Tunable {
        key: "wrong_qualifier_rate",
        meaning: "share of the teacher's qualifiers that are flipped",
        kind: UNIT,
        applies_when: None,
        get: |spec| Some(TunableValue::Number(spec.teacher.wrong_qualifier_rate)),
        set: |spec, value| spec.teacher.wrong_qualifier_rate = value.number(),
    },
    Tunable {
        key: "traces",
        meaning: "initial traces in rl-t-f",
        kind: TunableKind::Count { min: 0, max: 1000 },
        applies_when: None,
        get: |spec| Some(TunableValue::Count(u64::from(spec.schedule.n_traces))),
        set: |spec, value| spec.schedule.n_traces = value.count(),
    },
    Tunable {
        key: "evaluations",
        meaning: "consecutive greedy successes that count as learned",
        kind: TunableKind::Count { min: 1, max: 1000 },
        applies_when: None,
        get: |spec| {
            Some(TunableValue::Count(u64::from(
                spec.schedule.evaluations_to_pass,
            )))
        },
        set: |spec, value| spec.schedule.evaluations_to_pass = value.count(),
    },
    Tunable {
        key: "max_steps",
        meaning: "step limit of a training episode",
        kind: TunableKind::Count {
            min: 1,
            max: 10_000_000,
        },
        applies_when: None,
        get: |spec| {
            Some(TunableValue::Count(u64::from(
                spec.schedule.max_steps_per_episode,
            )))
        },
        set: |spec, value| spec.schedule.max_steps_per_episode = value.count(),
    },
    Tunable {
        key: "utterances_per_minute",
        meaning: "the human teacher's pace while there is something to say",
        kind: TunableKind::Number {
            min: 1.0,
            max: 240.0,
            min_exclusive: false,
        },
        applies_when: HUMAN_TEACHER_ONLY,
        get: |spec| human(spec).map(|human| TunableValue::Number(human.utterances_per_minute)),
        set: |spec, value| {
            if let TeacherKind::Human(human) = &mut spec.teacher_kind {
                human.utterances_per_minute = value.number();
            }
        },
    },
    Tunable {
        key: "feedback_delay_s",
        meaning: "the human teacher's median delay, seconds, from the moment judged to the word's arrival",
        kind: TunableKind::Number {
            min: 0.05,
            max: 2.0,
            min_exclusive: false,
        },
        applies_when: HUMAN_TEACHER_ONLY,
        get: |spec| human(spec).map(|human| TunableValue::Number(human.delay.median_s)),
        set: |spec, value| {
            if let TeacherKind::Human(human) = &mut spec.teacher_kind {
                human.delay.median_s = value.number();
            }
        },
    },
    Tunable {
        key: "miss_rate",
        meaning: "share of the moments worth a word that the human teacher misses",
        kind: UNIT,
        applies_when: HUMAN_TEACHER_ONLY,
        get: |spec| human(spec).map(|human| TunableValue::Number(human.miss_rate)),
        set: |spec, value| {
            if let TeacherKind::Human(human) = &mut spec.teacher_kind {
                human.miss_rate = value.number();
            }
        },
    },
    Tunable {
        key: "steer_heading_deg",
        meaning: "heading error from the way, degrees, beyond which the human teacher commands the turn",
        kind: TunableKind::Number {
            min: 0.0,
            max: 180.0,
            min_exclusive: false,
        },
        applies_when: HUMAN_TEACHER_ONLY,
        get: |spec| {
            human(spec).map(|human| {
                TunableValue::Number(f64::from(human.steer_heading_rad.to_degrees()))
            })
        },
        set: |spec, value| {
            if let TeacherKind::Human(human) = &mut spec.teacher_kind {
                human.steer_heading_rad = (value.number() as f32).to_radians();
            }
        },
    },
];

fn human(spec: &ExperimentSpec) -> Option<&crate::teacher::HumanParams> {
    match &spec.teacher_kind {
        TeacherKind::Human(human) => Some(human),
        TeacherKind::Oracle => None,
    }
}

/// Every key `--set` accepts, learner's first.
pub fn override_keys() -> Vec<&'static str> {
    LEARNER_TUNABLES
        .iter()
        .map(|row| row.key)
        .chain(EXPERIMENT_TUNABLES.iter().map(|row| row.key))
        .collect()
}

/// Applies `key=value` overrides to `spec`, on top of its profile: the
/// learner's in [`LEARNER_TUNABLES`]' order, then the rest in
/// [`EXPERIMENT_TUNABLES`]' order, whatever the order given. Nothing changes
/// unless every override is accepted.
pub fn apply_overrides(
    spec: &mut ExperimentSpec,
    assignments: &[String],
) -> Result<(), OverrideError> {
    let mut learner_values = Vec::new();
    let mut experiment_values = Vec::new();
    for assignment in assignments {
        let (key, text) = assignment
            .split_once('=')
            .map(|(key, text)| (key.trim(), text.trim()))
            .ok_or_else(|| OverrideError::NotKeyValue(assignment.to_string()))?;
        if let Some(row) = find_tunable(&LEARNER_TUNABLES, key) {
            learner_values.push((row.key, row.accept_text(text)?));
        } else if let Some(row) = find_tunable(&EXPERIMENT_TUNABLES, key) {
            experiment_values.push((row.key, row.accept_text(text)?));
        } else {
            return Err(TunableError::UnknownKey {
                key: key.to_string(),
                known: override_keys().join(", "),
            }
            .into());
        }
    }
    let mut changed = spec.clone();
    let mut setup = changed.learner_setup();
    apply_tunables(&LEARNER_TUNABLES, &mut setup, &learner_values)?;
    changed.set_learner_setup(setup);
    apply_tunables(&EXPERIMENT_TUNABLES, &mut changed, &experiment_values)?;
    *spec = changed;
    Ok(())
}

/// Applies one override; see [`apply_overrides`].
pub fn apply_override(spec: &mut ExperimentSpec, assignment: &str) -> Result<(), OverrideError> {
    apply_overrides(spec, &[assignment.to_string()])
}

fn cell(value: Option<TunableValue>) -> String {
    value.map_or_else(|| "-".to_string(), |value| format!("`{}`", value.to_text()))
}

/// The table of every tunable in Markdown, as `docs/tunables.md` holds it
/// (`teachbot experiment --set help` prints it).
pub fn tunables_markdown() -> String {
    let mut text = String::from(
        "| key | values | teachbot | paper | session | meaning |\n|---|---|---|---|---|---|\n",
    );
    let teachbot = LearnerSetup::for_profile(LearnerProfile::Teachbot);
    let paper = LearnerSetup::for_profile(LearnerProfile::Paper);
    for row in &LEARNER_TUNABLES {
        text.push_str(&format!(
            "| `{}` | {} | {} | {} | yes | {} |\n",
            row.key,
            row.kind.describe(),
            cell((row.get)(&teachbot)),
            cell((row.get)(&paper)),
            row.meaning
        ));
    }
    let spec = ExperimentSpec::new(Vec::new(), Vec::new(), Vec::new(), 1);
    for row in &EXPERIMENT_TUNABLES {
        let default = cell((row.get)(&spec));
        text.push_str(&format!(
            "| `{}` | {} | {default} | {default} | no | {} |\n",
            row.key,
            row.kind.describe(),
            row.meaning
        ));
    }
    text
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::experiment::spec::TeachingMode;
    use crate::learn::blend::BlendRule;
    use crate::learn::states::StateRepresentation;
    use crate::learn::ActionMode;

    fn spec() -> ExperimentSpec {
        ExperimentSpec::new(
            Vec::new(),
            vec![TeachingMode::Rl],
            vec![ActionMode::Continuous],
            1,
        )
    }

    fn strings(assignments: &[&str]) -> Vec<String> {
        assignments.iter().map(|text| text.to_string()).collect()
    }

    #[test]
    fn overrides_set_the_learners_and_the_experiments_tunables() {
        let mut spec = spec();
        apply_overrides(
            &mut spec,
            &strings(&[
                "traces=4",
                "alpha=0.5",
                "threshold = 0.9",
                "blend=as-printed",
                "max_hold_steps=3",
                "laser_noise_m=0.02",
                "miss_rate=0.25",
            ]),
        )
        .expect("valid overrides");
        assert_eq!(spec.learner.sarsa.alpha, 0.5);
        assert_eq!(spec.learner.blend.rule, BlendRule::AsPrinted);
        assert!(matches!(
            spec.learner.representation,
            StateRepresentation::Pearson { threshold, .. } if threshold == 0.9
        ));
        assert_eq!(spec.schedule.n_traces, 4);
        assert_eq!(spec.schedule.max_hold_steps, 3);
        assert_eq!(spec.sim.laser.noise_std_m, 0.02);
        assert!(matches!(spec.teacher_kind, TeacherKind::Human(human) if human.miss_rate == 0.25));
    }

    #[test]
    fn the_human_teachers_keys_are_refused_for_the_ideal_teacher() {
        let mut spec = spec();
        spec.teacher_kind = TeacherKind::Oracle;
        let error = apply_override(&mut spec, "utterances_per_minute=10").expect_err("oracle");
        assert!(error.to_string().contains("--teacher human"), "{error}");
        apply_override(&mut spec, "feedback_fraction=0.25").expect("the ideal teacher's key");
        assert_eq!(spec.teacher.feedback_fraction, 0.25);
    }

    #[test]
    fn rejects_unknown_keys_bad_values_and_missing_equals_and_changes_nothing() {
        let mut spec = spec();
        let error = apply_override(&mut spec, "alpah=0.5").expect_err("unknown");
        assert!(
            matches!(&error, OverrideError::Tunable(TunableError::UnknownKey { known, .. })
                if known.contains("alpha") && known.contains("miss_rate")),
            "{error}"
        );
        for refused in ["alpha=2", "gamma=NaN", "replacing_traces=yes", "traces=1.5"] {
            assert!(
                matches!(
                    apply_override(&mut spec, refused),
                    Err(OverrideError::Tunable(TunableError::BadValue { .. }))
                ),
                "{refused}"
            );
        }
        assert!(matches!(
            apply_override(&mut spec, "alpha"),
            Err(OverrideError::NotKeyValue(_))
        ));
        // One refused among good ones: nothing applies.
        assert!(apply_overrides(&mut spec, &strings(&["alpha=0.9", "traces=-1"])).is_err());
        assert!(
            apply_overrides(&mut spec, &strings(&["shield=false", "shield_chosen=true"])).is_err()
        );
        assert_eq!(spec.learner_setup(), self::spec().learner_setup());
        assert_eq!(spec.schedule, self::spec().schedule);
    }

    #[test]
    fn the_docs_table_of_tunables_is_the_tables() {
        // docs/tunables.md is `teachbot experiment --set help`: regenerate it
        // with that command when a row changes.
        let docs = include_str!("../../../docs/tunables.md");
        assert!(
            docs.contains(&tunables_markdown()),
            "docs/tunables.md is stale: run `teachbot experiment --set help` and paste its table"
        );
        for key in override_keys() {
            assert!(docs.contains(&format!("| `{key}` |")), "{key}");
        }
    }
}
