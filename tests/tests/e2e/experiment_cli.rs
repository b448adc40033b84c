//! `teachbot experiment` end to end: the real binary, small experiments, and
//! what it writes and prints.

use anyhow::Context;
use serde_json::Value;
use teachbot_e2e::{is_png_file, read_summary, run_experiment};

/// The fields of every row of `runs` in summary.json.
const RUN_FIELDS: [&str; 14] = [
    "world",
    "mode",
    "actions",
    "seed",
    "learned",
    "episodes_to_learn",
    "sim_minutes",
    "wall_seconds",
    "steps",
    "feedback_events",
    "states",
    "training_goals",
    "training_collisions",
    "path_length_m",
];

/// The fields of every row of `summary` in summary.json.
const SUMMARY_FIELDS: [&str; 10] = [
    "world",
    "mode",
    "actions",
    "episodes_mean",
    "episodes_std",
    "sim_minutes_mean",
    "learned_fraction",
    "path_length_m_mean",
    "learning_goal_fraction",
    "learning_collision_fraction",
];

/// A small experiment: two seeds of RL+T+F on t1, six episodes at most.
const SMALL_EXPERIMENT: [&str; 8] = [
    "--world",
    "t1",
    "--mode",
    "rl-t-f",
    "--seeds",
    "2",
    "--max-episodes",
    "6",
];

/// The `runs` array of a summary, or an error naming what is missing.
fn runs(summary: &Value) -> anyhow::Result<&Vec<Value>> {
    summary["runs"]
        .as_array()
        .context("summary.json has no runs array")
}

#[test]
fn experiment_writes_summary_curves_and_trajectories() -> anyhow::Result<()> {
    let out = tempfile::tempdir()?;
    let run = run_experiment(&SMALL_EXPERIMENT, out.path())?;
    assert!(run.succeeded, "{}", run.transcript());
    assert!(
        run.stdout.contains("Episodes to learn"),
        "{}",
        run.transcript()
    );

    let summary = read_summary(out.path())?;
    let runs = runs(&summary)?;
    assert_eq!(runs.len(), 2, "{summary:#}");
    for (seed, row) in runs.iter().enumerate() {
        for field in RUN_FIELDS {
            assert!(row.get(field).is_some(), "run row lacks {field}: {row:#}");
        }
        assert_eq!(row["world"], "t1");
        assert_eq!(row["mode"], "rl-t-f");
        assert_eq!(row["actions"], "continuous");
        assert_eq!(row["seed"], seed as u64);
        assert!(
            row["steps"].as_u64().is_some_and(|steps| steps > 0),
            "{row:#}"
        );
    }

    let summary_rows = summary["summary"]
        .as_array()
        .context("summary.json has no summary array")?;
    assert_eq!(summary_rows.len(), 1, "{summary:#}");
    for field in SUMMARY_FIELDS {
        assert!(
            summary_rows[0].get(field).is_some(),
            "summary row lacks {field}: {:#}",
            summary_rows[0]
        );
    }
    assert_eq!(summary_rows[0]["world"], "t1");
    assert_eq!(summary_rows[0]["mode"], "rl-t-f");
    let steps_per_second = summary["sim_steps_per_second"]
        .as_f64()
        .context("summary.json has no sim_steps_per_second number")?;
    assert!(steps_per_second > 0.0, "{steps_per_second}");

    for figure in ["curves.png", "trajectories.png"] {
        assert!(
            is_png_file(&out.path().join(figure)),
            "{figure} is missing or not a PNG"
        );
    }
    Ok(())
}

#[test]
fn a_mode_that_did_not_learn_says_how_its_learning_episodes_ended() -> anyhow::Result<()> {
    // Two episodes of 10 s of learning alone are far too few for t2's 18 m
    // (two whole episodes were not: seed 0 learns t2 in two).
    let out = tempfile::tempdir()?;
    let args = [
        "--world",
        "t2",
        "--mode",
        "rl",
        "--seeds",
        "1",
        "--max-episodes",
        "2",
        "--set",
        "max_steps=40",
    ];
    let run = run_experiment(&args, out.path())?;
    assert!(run.succeeded, "{}", run.transcript());
    assert!(
        run.stdout
            .contains("t2 rl continuous: learned for 0% of seeds; "),
        "{}",
        run.transcript()
    );
    let summary = read_summary(out.path())?;
    let row = &runs(&summary)?[0];
    let goals = row["training_goals"].as_u64().context("training_goals")?;
    let collisions = row["training_collisions"]
        .as_u64()
        .context("training_collisions")?;
    assert!(goals + collisions <= 2, "{row:#}");
    let share = summary["summary"][0]["learning_collision_fraction"]
        .as_f64()
        .context("learning_collision_fraction")?;
    assert!(
        (share - collisions as f64 / 2.0).abs() < 1e-9,
        "{summary:#}"
    );
    // The teacher and the learner are named: the defaults, then the paper's
    // learner, whose rows say so.
    assert_eq!(summary["teacher"]["kind"], "human", "{summary:#}");
    assert_eq!(summary["summary"][0]["learner"], "teachbot", "{summary:#}");
    let paper_out = tempfile::tempdir()?;
    let paper_args = [&args[..], &["--profile", "paper", "--teacher", "oracle"]].concat();
    let paper = run_experiment(&paper_args, paper_out.path())?;
    assert!(paper.succeeded, "{}", paper.transcript());
    let paper_summary = read_summary(paper_out.path())?;
    assert_eq!(
        paper_summary["summary"][0]["learner"], "paper",
        "{paper_summary:#}"
    );
    assert_eq!(
        paper_summary["teacher"]["kind"], "oracle",
        "{paper_summary:#}"
    );
    // The paper decides at every control step and creates far more states.
    let states = row["states"].as_u64().context("states")?;
    let paper_states = runs(&paper_summary)?[0]["states"]
        .as_u64()
        .context("states")?;
    assert!(
        states * 3 < paper_states,
        "teachbot {states} states, paper {paper_states}"
    );
    Ok(())
}

#[test]
fn experiment_is_deterministic_for_a_seed() -> anyhow::Result<()> {
    let mut all_runs = Vec::new();
    for _ in 0..2 {
        let out = tempfile::tempdir()?;
        let run = run_experiment(&SMALL_EXPERIMENT, out.path())?;
        assert!(run.succeeded, "{}", run.transcript());
        let summary = read_summary(out.path())?;
        let mut rows = runs(&summary)?.clone();
        // Wall time is the one thing a seed does not fix.
        for row in &mut rows {
            row.as_object_mut()
                .context("a run row is not an object")?
                .remove("wall_seconds");
        }
        all_runs.push(rows);
    }
    assert_eq!(all_runs[0], all_runs[1]);
    Ok(())
}

/// Runs the experiment with `args` and checks that it fails, that its
/// stderr holds every one of `expected`, and that it wrote no summary.
fn assert_refused_with_message(args: &[&str], expected: &[&str]) -> anyhow::Result<()> {
    let out = tempfile::tempdir()?;
    let run = run_experiment(args, out.path())?;
    assert!(!run.succeeded, "{}", run.transcript());
    for expected in expected {
        assert!(run.stderr.contains(expected), "{}", run.transcript());
    }
    assert!(!out.path().join("summary.json").exists());
    Ok(())
}

#[test]
fn unknown_world_is_rejected_with_a_clear_message() -> anyhow::Result<()> {
    // The message names the world, says it is unknown and lists the built-ins.
    assert_refused_with_message(
        &["--world", "t9", "--seeds", "1"],
        &["unknown world", "\"t9\"", "t1, t2, t3, t4"],
    )
}

#[test]
fn unknown_mode_is_rejected_with_a_clear_message() -> anyhow::Result<()> {
    // The message names the mode and lists the valid ones.
    assert_refused_with_message(
        &["--world", "t1", "--mode", "rl-x", "--seeds", "1"],
        &["unknown mode", "\"rl-x\"", "rl, rl-f or rl-t-f"],
    )
}

#[test]
fn world_file_path_is_accepted() -> anyhow::Result<()> {
    let dir = tempfile::tempdir()?;
    // A 6 x 4 m room; the robot starts near the west wall facing east and the
    // goal is near the east wall.
    let world_path = dir.path().join("room.toml");
    std::fs::write(
        &world_path,
        r#"name = "e2e-room"
walls = [
    [0.0, 0.0, 6.0, 0.0],
    [6.0, 0.0, 6.0, 4.0],
    [6.0, 4.0, 0.0, 4.0],
    [0.0, 4.0, 0.0, 0.0],
]

[start]
pose = [0.8, 2.0, 0.0]

[goal]
center = [5.2, 2.0]
radius = 0.6
"#,
    )?;
    let out = dir.path().join("out");
    let world_arg = world_path
        .to_str()
        .context("the temporary path is not UTF-8")?;
    let run = run_experiment(
        &[
            "--world",
            world_arg,
            "--mode",
            "rl-t-f",
            "--seeds",
            "1",
            "--max-episodes",
            "3",
        ],
        &out,
    )?;
    assert!(run.succeeded, "{}", run.transcript());
    let summary = read_summary(&out)?;
    let runs = runs(&summary)?;
    assert_eq!(runs.len(), 1, "{summary:#}");
    assert_eq!(runs[0]["world"], "e2e-room");
    assert_eq!(summary["summary"][0]["world"], "e2e-room");
    Ok(())
}

#[test]
fn the_teacher_speaks_through_the_real_recognizers_in_every_language_and_still_teaches(
) -> anyhow::Result<()> {
    // English and Spanish through PocketSphinx, Korean through Vosk with the
    // cached model: every word the simulated teacher says is synthesized,
    // recognized and interpreted, and the summary says how much was understood.
    for (language, engine) in [
        ("en", "pocketsphinx"),
        ("es", "pocketsphinx"),
        ("ko", "vosk"),
    ] {
        let out = tempfile::tempdir()?;
        let run = run_experiment(
            &[
                "--world",
                "t1",
                "--mode",
                "rl-t-f",
                "--seeds",
                "2",
                // Room for a slow learner: recognition through the real
                // engines differs a little from machine to machine, and so
                // the whole run. Here 12 Korean seeds of 12 learned t1 within
                // 13 episodes; on CI's machine seed 1 had not within 16
                // (docs/speech.md).
                "--max-episodes",
                "30",
                // The oracle's many words (mostly qualifiers) measure the
                // recognizers; the human-paced teacher says a third as many,
                // more of them commands (docs/learning.md), and its runs
                // take three times longer.
                "--teacher",
                "oracle",
                "--teacher-voice",
                language,
            ],
            out.path(),
        )?;
        assert!(run.succeeded, "{}", run.transcript());
        assert!(
            run.stdout.contains(&format!(
                "teacher's voice ({language}, espeak-ng -> {engine})"
            )),
            "{}",
            run.transcript()
        );
        let summary = read_summary(out.path())?;
        let voice = &summary["teacher_voice"];
        assert_eq!(voice["language"], language, "{summary:#}");
        assert_eq!(voice["engine"], engine, "{summary:#}");
        let utterances = voice["utterances"].as_u64().context("utterances")?;
        assert!(utterances >= 20, "{voice}");
        let heard = ["understood", "misheard", "missed"]
            .iter()
            .map(|key| voice[key].as_u64().unwrap_or(u64::MAX))
            .sum::<u64>();
        assert_eq!(heard, utterances, "{voice}");
        // The words said alone are heard as before; part of the time the
        // teacher says them inside a sentence ("okay, now left"), which is
        // counted apart (docs/speech.md has what it comes to).
        let accuracy_alone = voice["accuracy_alone"].as_f64().context("accuracy_alone")?;
        assert!(accuracy_alone >= 0.9, "{language}: {voice}");
        let in_sentences = voice["in_sentences"].as_u64().context("in_sentences")?;
        assert!(
            in_sentences > 0 && in_sentences < utterances,
            "{language}: some words said inside sentences, not all: {voice}"
        );
        assert!(voice["accuracy_in_sentences"].as_f64().is_some(), "{voice}");
        for row in runs(&summary)? {
            assert!(row["recognition"]["utterances"].as_u64() > Some(0), "{row}");
            assert_eq!(row["learned"], true, "{language}: {row}");
        }
    }
    Ok(())
}

#[test]
fn a_teacher_voice_without_a_vocabulary_is_a_clear_error() -> anyhow::Result<()> {
    let out = tempfile::tempdir()?;
    let run = run_experiment(
        &["--world", "t1", "--seeds", "1", "--teacher-voice", "xx"],
        out.path(),
    )?;
    assert!(!run.succeeded, "{}", run.transcript());
    assert!(
        run.stderr.contains("--teacher-voice") && run.stderr.contains("xx"),
        "{}",
        run.transcript()
    );
    Ok(())
}

/// The summary row of one world, mode and action mode.
fn summary_row<'a>(
    summary: &'a Value,
    world: &str,
    mode: &str,
    actions: &str,
) -> anyhow::Result<&'a Value> {
    summary["summary"]
        .as_array()
        .context("summary.json has no summary array")?
        .iter()
        .find(|row| row["world"] == world && row["mode"] == mode && row["actions"] == actions)
        .with_context(|| format!("no summary row for {world} {mode} {actions}"))
}

fn number(value: &Value, key: &str) -> anyhow::Result<f64> {
    value[key]
        .as_f64()
        .with_context(|| format!("{key} is not a number in {value}"))
}

#[test]
fn the_readme_experiment_teaches_at_a_persons_pace_and_teaching_beats_learning_alone(
) -> anyhow::Result<()> {
    // The README's command with its defaults: the human-paced teacher and
    // one learner in every mode. Every row learns for more than half of the
    // seeds; the teacher speaks at a person's pace and late; averaged over
    // the four tasks, as the paper's Table 2 has it, both teaching modes
    // need fewer simulated minutes than learning alone.
    let out = tempfile::tempdir()?;
    let run = run_experiment(&[], out.path())?;
    assert!(run.succeeded, "{}", run.transcript());
    let summary = read_summary(out.path())?;
    assert_eq!(summary["teacher"]["kind"], "human", "{summary:#}");
    let mut minutes = [0.0; 3];
    for world in ["t1", "t2", "t3", "t4"] {
        for (mode_idx, mode) in ["rl", "rl-f", "rl-t-f"].into_iter().enumerate() {
            let row = summary_row(&summary, world, mode, "continuous")?;
            assert_eq!(row["learner"], "teachbot", "{row}");
            assert!(
                number(row, "learned_fraction")? > 0.5,
                "{world} {mode}: {row}"
            );
            let rate = number(row, "utterances_per_minute")?;
            if mode == "rl" {
                assert_eq!(rate, 0.0, "{row}");
                assert!(row["feedback_delay_s_mean"].is_null(), "{row}");
            } else {
                assert!((5.0..=30.0).contains(&rate), "{world} {mode}: {row}");
                let delay = number(row, "feedback_delay_s_mean")?;
                assert!((0.8..=1.2).contains(&delay), "{world} {mode}: {row}");
            }
            minutes[mode_idx] += number(row, "sim_minutes_mean")? / 4.0;
        }
    }
    let [alone, feedback, taught] = minutes;
    assert!(
        feedback < alone && taught < alone,
        "mean minutes over the tasks: rl {alone}, rl-f {feedback}, rl-t-f {taught}"
    );
    Ok(())
}

#[test]
fn continuous_actions_learn_in_fewer_episodes_than_discrete_ones_in_the_papers_setting(
) -> anyhow::Result<()> {
    // Figure 2's setting in the paper: learning alone, continuous against
    // discrete actions. Averaged over the four tasks, the blend learns in
    // fewer episodes (docs/learning.md has the paths too).
    let out = tempfile::tempdir()?;
    let run = run_experiment(
        &[
            "--mode",
            "rl",
            "--actions",
            "continuous,discrete",
            "--seeds",
            "5",
        ],
        out.path(),
    )?;
    assert!(run.succeeded, "{}", run.transcript());
    let summary = read_summary(out.path())?;
    let mut episodes = [0.0; 2];
    for world in ["t1", "t2", "t3", "t4"] {
        for (idx, actions) in ["continuous", "discrete"].into_iter().enumerate() {
            episodes[idx] += number(
                summary_row(&summary, world, "rl", actions)?,
                "episodes_mean",
            )? / 4.0;
        }
        assert!(
            run.stdout
                .contains(&format!("{world} rl: median learned path")),
            "{}",
            run.transcript()
        );
    }
    let [continuous, discrete] = episodes;
    assert!(
        continuous < discrete,
        "mean episodes over the tasks: continuous {continuous}, discrete {discrete}"
    );
    Ok(())
}

#[test]
fn the_teacher_sweep_runs_every_pace_and_delay_and_draws_them() -> anyhow::Result<()> {
    let dir = tempfile::tempdir()?;
    let out = dir.path().join("sweep");
    let run = teachbot_e2e::run_teachbot([
        "teacher-sweep",
        "--world",
        "t1",
        "--mode",
        "rl-f",
        "--seeds",
        "2",
        "--rates",
        "6,40",
        "--delays",
        "0.4,1.5",
        "--set",
        "max_steps=400",
        "--out",
        out.to_str().context("utf-8 path")?,
    ])?;
    anyhow::ensure!(run.succeeded, "{}", run.transcript());
    assert!(is_png_file(&out.join("sweep.png")), "{}", run.transcript());
    let text = std::fs::read_to_string(out.join("sweep.json"))?;
    let sweep: Value = serde_json::from_str(&text)?;
    let cells = sweep["cells"].as_array().context("cells")?;
    assert_eq!(cells.len(), 4, "{text}");
    // Each point ran with the pace and delay it names: the teacher said
    // more at 40 words a minute than at 6, and was later at 1.5 s than at 0.4.
    let cell = |rate: f64, delay: f64| -> anyhow::Result<&Value> {
        cells
            .iter()
            .find(|c| c["utterances_per_minute"] == rate && c["feedback_delay_s"] == delay)
            .with_context(|| format!("no cell {rate}/{delay} in {text}"))
    };
    let measured = |c: &Value, key: &str| c[key].as_f64().context("a number");
    for delay in [0.4, 1.5] {
        assert!(
            measured(cell(40.0, delay)?, "measured_utterances_per_minute")?
                > measured(cell(6.0, delay)?, "measured_utterances_per_minute")?,
            "{text}"
        );
    }
    for rate in [6.0, 40.0] {
        assert!(
            measured(cell(rate, 1.5)?, "measured_delay_s")?
                > measured(cell(rate, 0.4)?, "measured_delay_s")?,
            "{text}"
        );
    }
    // Each point is an experiment of its own, with its summary.
    assert!(out.join("rate6-delay0.4").join("summary.json").is_file());
    assert!(run.stdout.contains("| 40 ("), "{}", run.transcript());
    Ok(())
}

#[test]
fn the_teacher_sweep_refuses_a_pace_out_of_range() -> anyhow::Result<()> {
    let dir = tempfile::tempdir()?;
    let out = dir.path().join("sweep");
    let out = out.to_str().context("utf-8 path")?;
    let run = teachbot_e2e::run_teachbot([
        "teacher-sweep",
        "--world",
        "t1",
        "--rates",
        "1000",
        "--out",
        out,
    ])?;
    assert!(!run.succeeded);
    assert!(
        run.stderr.contains("utterances_per_minute"),
        "{}",
        run.transcript()
    );
    Ok(())
}
