//! How long learning takes against the human-paced teacher's pace and
//! delay: the experiment run again for every utterances-per-minute and
//! median delay of a grid, with everything else as given
//! (`teachbot teacher-sweep`, docs/learning.md).
//!
//! The averaging over tasks is pure ([`mode_averages`]); running the grid
//! and writing sweep.json and sweep.png is the edge ([`run_teacher_sweep`]).

use std::path::Path;

use anyhow::Context;
use serde::Serialize;

use super::overrides::apply_overrides;
use super::plots::{draw_xy_lines, XySeries};
use super::runner::run_experiment;
use super::spec::{ExperimentSpec, TeacherKind};
use super::summary::SummaryRow;

/// One teaching mode at one pace and delay, averaged over the worlds as the
/// paper's Table 2 averages over its tasks.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SweepCell {
    /// The teacher's pace set (`utterances_per_minute`).
    pub utterances_per_minute: f64,
    /// The teacher's median delay set (`feedback_delay_s`), seconds.
    pub feedback_delay_s: f64,
    /// Teaching mode name.
    pub mode: String,
    /// Mean over the worlds of the mean episodes to learn (a seed that did
    /// not learn counts its whole budget).
    pub episodes_mean: f64,
    /// Mean over the worlds of the mean simulated minutes to learn.
    pub sim_minutes_mean: f64,
    /// Share of all the mode's runs that learned.
    pub learned_fraction: f64,
    /// The pace measured: utterances per simulated minute of learning.
    pub measured_utterances_per_minute: f64,
    /// The delay measured from the moment judged to the word's arrival, s.
    pub measured_delay_s: Option<f64>,
}

/// The mode averages of one experiment's summary rows, in the rows' order
/// of first appearance: every world weighs the same.
pub fn mode_averages(
    rows: &[SummaryRow],
    utterances_per_minute: f64,
    feedback_delay_s: f64,
) -> Vec<SweepCell> {
    first_appearances(rows.iter().map(|row| row.mode.as_str()))
        .into_iter()
        .map(|mode| {
            let of_mode: Vec<&SummaryRow> = rows.iter().filter(|row| row.mode == mode).collect();
            let n = of_mode.len() as f64;
            let mean =
                |value: fn(&SummaryRow) -> f64| of_mode.iter().map(|r| value(r)).sum::<f64>() / n;
            let delays: Vec<f64> = of_mode
                .iter()
                .filter_map(|row| row.feedback_delay_s_mean)
                .collect();
            SweepCell {
                utterances_per_minute,
                feedback_delay_s,
                mode: mode.to_string(),
                episodes_mean: mean(|row| row.episodes_mean),
                sim_minutes_mean: mean(|row| row.sim_minutes_mean),
                learned_fraction: mean(|row| row.learned_fraction),
                measured_utterances_per_minute: mean(|row| row.utterances_per_minute),
                measured_delay_s: (!delays.is_empty())
                    .then(|| delays.iter().sum::<f64>() / delays.len() as f64),
            }
        })
        .collect()
}

/// Each distinct value once, in the order first seen (a handful of modes
/// and grid points: a linear search is plenty).
fn first_appearances<T: PartialEq>(values: impl Iterator<Item = T>) -> Vec<T> {
    let mut distinct = Vec::new();
    for value in values {
        if !distinct.contains(&value) {
            distinct.push(value);
        }
    }
    distinct
}

/// The modes of the cells, in the order first seen.
fn modes_of(cells: &[SweepCell]) -> Vec<&str> {
    first_appearances(cells.iter().map(|cell| cell.mode.as_str()))
}

/// The figure's panels: one per mode, episodes against the pace, one line
/// per delay.
pub fn sweep_panels(cells: &[SweepCell]) -> Vec<(String, Vec<XySeries>)> {
    let delays = first_appearances(cells.iter().map(|cell| cell.feedback_delay_s));
    modes_of(cells)
        .into_iter()
        .map(|mode| {
            let series = delays
                .iter()
                .map(|&delay| {
                    let mut points: Vec<(f64, f64)> = cells
                        .iter()
                        .filter(|cell| cell.mode == mode && cell.feedback_delay_s == delay)
                        .map(|cell| (cell.utterances_per_minute, cell.episodes_mean))
                        .collect();
                    points.sort_by(|a, b| a.0.total_cmp(&b.0));
                    XySeries {
                        label: format!("median delay {delay} s"),
                        points,
                    }
                })
                .collect();
            (mode.to_string(), series)
        })
        .collect()
}

/// The sweep as a Markdown table: a row per pace and delay, for each mode
/// episodes / minutes / share learned.
pub fn sweep_table(cells: &[SweepCell]) -> String {
    let modes = modes_of(cells);
    let mut table = String::from("| words/min set (measured) | median delay s (mean measured) |");
    for mode in &modes {
        table.push_str(&format!(" {mode}: episodes / minutes / learned |"));
    }
    table.push_str("\n|---|---|");
    table.push_str(&"---|".repeat(modes.len()));
    table.push('\n');
    let grid = first_appearances(
        cells
            .iter()
            .map(|cell| (cell.utterances_per_minute, cell.feedback_delay_s)),
    );
    for (rate, delay) in grid {
        let of_point: Vec<&SweepCell> = cells
            .iter()
            .filter(|c| c.utterances_per_minute == rate && c.feedback_delay_s == delay)
            .collect();
        let measured_rate = of_point
            .iter()
            .map(|c| c.measured_utterances_per_minute)
            .fold(0.0, f64::max);
        let measured_delay = of_point.iter().find_map(|c| c.measured_delay_s);
        table.push_str(&format!(
            "| {rate} ({measured_rate:.1}) | {delay} ({}) |",
            measured_delay.map_or("-".to_string(), |d| format!("{d:.2}"))
        ));
        for mode in &modes {
            match of_point.iter().find(|c| c.mode == *mode) {
                Some(c) => table.push_str(&format!(
                    " {:.1} / {:.1} / {:.0}% |",
                    c.episodes_mean,
                    c.sim_minutes_mean,
                    100.0 * c.learned_fraction
                )),
                None => table.push_str(" - |"),
            }
        }
        table.push('\n');
    }
    table
}

/// What a sweep produced.
#[derive(Debug, Serialize)]
pub struct SweepOutput {
    /// Every mode at every point of the grid.
    pub cells: Vec<SweepCell>,
    /// Problems that did not stop the sweep (a missing font, for example).
    #[serde(skip)]
    pub warnings: Vec<String>,
}

/// Runs `base` once for every pace in `rates` and median delay in `delays`
/// with the human-paced teacher, each into its own folder under `out_dir`,
/// and writes sweep.json and sweep.png there.
pub fn run_teacher_sweep(
    base: &ExperimentSpec,
    rates: &[f64],
    delays: &[f64],
    out_dir: &Path,
    show_progress: bool,
) -> anyhow::Result<SweepOutput> {
    if !matches!(base.teacher_kind, TeacherKind::Human(_)) {
        anyhow::bail!("the sweep varies the human-paced teacher; use --teacher human");
    }
    if rates.is_empty() || delays.is_empty() {
        anyhow::bail!("give at least one pace and one delay");
    }
    let mut cells = Vec::new();
    let mut warnings = Vec::new();
    for &rate in rates {
        for &delay in delays {
            let mut spec = base.clone();
            // The same parsing and limits as `--set`, so a sweep point means
            // what the same flags mean on `teachbot experiment`.
            apply_overrides(
                &mut spec,
                &[
                    format!("utterances_per_minute={rate}"),
                    format!("feedback_delay_s={delay}"),
                ],
            )?;
            let point_dir = out_dir.join(format!("rate{rate}-delay{delay}"));
            let output = run_experiment(&spec, &point_dir, show_progress, None)
                .with_context(|| format!("{rate} words a minute, {delay} s delay"))?;
            warnings.extend(output.warnings);
            cells.extend(mode_averages(&output.summary.summary, rate, delay));
        }
    }
    std::fs::create_dir_all(out_dir)
        .with_context(|| format!("create output folder {}", out_dir.display()))?;
    warnings.extend(draw_xy_lines(
        &out_dir.join("sweep.png"),
        "Episodes to learn (mean over tasks) against the teacher's pace and delay",
        "words a minute while there is something to say",
        "episodes",
        &sweep_panels(&cells),
    )?);
    let output = SweepOutput { cells, warnings };
    let json_path = out_dir.join("sweep.json");
    let json = serde_json::to_string_pretty(&output).context("serialise the sweep")?;
    std::fs::write(&json_path, json).with_context(|| format!("write {}", json_path.display()))?;
    Ok(output)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(world: &str, mode: &str, episodes: f64, learned: f64, delay: Option<f64>) -> SummaryRow {
        SummaryRow {
            world: world.to_string(),
            mode: mode.to_string(),
            actions: "continuous".to_string(),
            episodes_mean: episodes,
            episodes_std: 0.0,
            episodes_quartiles: [episodes; 3],
            sim_minutes_mean: 2.0 * episodes,
            sim_minutes_quartiles: [2.0 * episodes; 3],
            learned_fraction: learned,
            path_length_m_mean: None,
            states_mean: 10.0,
            learning_goal_fraction: 0.5,
            learning_collision_fraction: 0.1,
            learner: "teachbot".to_string(),
            utterances_per_minute: if delay.is_some() { 16.0 } else { 0.0 },
            feedback_delay_s_mean: delay,
        }
    }

    #[test]
    fn every_world_weighs_the_same_in_a_modes_average() {
        let rows = vec![
            row("t1", "rl", 4.0, 1.0, None),
            row("t1", "rl-f", 2.0, 1.0, Some(0.9)),
            row("t2", "rl", 8.0, 0.5, None),
            row("t2", "rl-f", 6.0, 1.0, Some(1.1)),
        ];
        let cells = mode_averages(&rows, 20.0, 0.9);
        assert_eq!(cells.len(), 2);
        assert_eq!(cells[0].mode, "rl");
        assert_eq!(cells[0].episodes_mean, 6.0);
        assert_eq!(cells[0].sim_minutes_mean, 12.0);
        assert_eq!(cells[0].learned_fraction, 0.75);
        assert_eq!(cells[0].measured_delay_s, None);
        assert_eq!(cells[1].episodes_mean, 4.0);
        assert!((cells[1].measured_delay_s.unwrap() - 1.0).abs() < 1e-12);
        assert_eq!(cells[1].measured_utterances_per_minute, 16.0);
    }

    #[test]
    fn the_figure_has_a_panel_per_mode_and_a_line_per_delay_sorted_by_pace() {
        let mut cells = Vec::new();
        for (rate, episodes) in [(40.0, 3.0), (10.0, 9.0)] {
            for delay in [0.5, 1.5] {
                cells.extend(mode_averages(
                    &[row("t1", "rl-f", episodes + delay, 1.0, Some(delay))],
                    rate,
                    delay,
                ));
            }
        }
        let panels = sweep_panels(&cells);
        assert_eq!(panels.len(), 1);
        assert_eq!(panels[0].0, "rl-f");
        let lines = &panels[0].1;
        assert_eq!(lines.len(), 2);
        assert_eq!(lines[0].label, "median delay 0.5 s");
        assert_eq!(lines[0].points, vec![(10.0, 9.5), (40.0, 3.5)]);
        assert_eq!(lines[1].points, vec![(10.0, 10.5), (40.0, 4.5)]);
        let table = sweep_table(&cells);
        assert!(
            table.contains("| 40 (16.0) | 0.5 (0.50) | 3.5 / 7.0 / 100% |"),
            "{table}"
        );
        assert_eq!(table.lines().count(), 2 + 4);
    }

    #[test]
    fn the_oracle_cannot_be_swept() {
        let mut spec = ExperimentSpec::new(vec![], vec![], vec![], 1);
        spec.teacher_kind = TeacherKind::Oracle;
        let dir = tempfile::tempdir().expect("dir");
        let error =
            run_teacher_sweep(&spec, &[10.0], &[0.9], dir.path(), false).expect_err("oracle");
        assert!(error.to_string().contains("human"), "{error}");
    }
}
