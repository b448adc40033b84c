//! Runs an experiment on every core with a progress bar and writes
//! summary.json, curves.png and trajectories.png. This is the runner's edge:
//! threads, clocks and files live here, the runs themselves are pure.

use std::path::Path;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::Instant;

use anyhow::Context;
use indicatif::{ProgressBar, ProgressStyle};

use super::channel::{PerfectChannel, RecognitionTally, TeacherChannel};
use super::plots::{draw_curves, draw_trajectories, CurveSeries, TrajectoryLine, TrajectoryPanel};
use super::run::{run_one, RunOutcome, RunSpec};
use super::spec::{action_mode_name, ExperimentSpec, TeachingMode};
use super::summary::{run_row, summarize, SummaryFile, TeacherSummary, TeacherVoiceSummary};
use super::table::render_table2;
use super::voice_channel::TeacherVoice;
use crate::teacher::{plan_route, Route};

/// The definition of "learned", written into summary.json and explained in
/// docs/experiments.md ("What \"learned\" means").
pub fn learned_definition(spec: &ExperimentSpec) -> String {
    format!(
        "after a training episode, the greedy policy (no exploration, no learning) reaches the goal \
         without a collision in {} consecutive evaluation episodes of at most {} steps, each from a start \
         jittered by up to {} m and {} degrees with laser noise; episodes counted include traces; \
         a run that has not learned after {} training episodes counts as not learned",
        spec.schedule.evaluations_to_pass,
        spec.schedule.max_steps_per_evaluation,
        spec.schedule.start_jitter_m,
        spec.schedule.start_jitter_deg,
        spec.schedule.max_episodes
    )
}

/// What an experiment produced.
#[derive(Debug)]
pub struct ExperimentOutput {
    /// The summary as written to summary.json.
    pub summary: SummaryFile,
    /// Table 2, ours beside the paper's, as text.
    pub table: String,
    /// Problems that did not stop the experiment (for example a missing font).
    pub warnings: Vec<String>,
    /// Every run's outcome, in job order.
    pub outcomes: Vec<RunOutcome>,
    /// Figure 2's comparison: learned path lengths of continuous and discrete
    /// actions on the seeds where both learned.
    pub path_comparisons: Vec<PathComparison>,
}

/// Learned path lengths with continuous and with discrete actions, paired by
/// world, mode and seed so each pair faced the same teacher and starts.
#[derive(Clone, Debug, PartialEq)]
pub struct PathComparison {
    /// World name.
    pub world: String,
    /// Teaching mode.
    pub mode: TeachingMode,
    /// Seeds where both action modes learned.
    pub n_pairs: usize,
    /// Median learned path with continuous actions, metres.
    pub continuous_median_m: f64,
    /// Median learned path with discrete actions, metres.
    pub discrete_median_m: f64,
}

/// The median of a sample (0 for none); medians, because one policy that
/// dithers on its way to the goal would dominate a mean of five.
pub fn median(values: &mut [f64]) -> f64 {
    if values.is_empty() {
        return 0.0;
    }
    values.sort_by(f64::total_cmp);
    let mid = values.len() / 2;
    if values.len() % 2 == 1 {
        values[mid]
    } else {
        0.5 * (values[mid - 1] + values[mid])
    }
}

/// Pairs the learned path lengths of the two action modes seed by seed.
pub fn compare_paths(outcomes: &[RunOutcome]) -> Vec<PathComparison> {
    use crate::learn::ActionMode;
    let mut groups: Vec<(String, TeachingMode, Vec<f64>, Vec<f64>)> = Vec::new();
    for continuous in outcomes
        .iter()
        .filter(|o| o.action_mode == ActionMode::Continuous)
    {
        let Some(discrete) = outcomes.iter().find(|o| {
            o.action_mode == ActionMode::Discrete
                && o.world == continuous.world
                && o.mode == continuous.mode
                && o.seed == continuous.seed
        }) else {
            continue;
        };
        let (Some(c), Some(d)) = (continuous.path_length_m, discrete.path_length_m) else {
            continue;
        };
        match groups
            .iter_mut()
            .find(|(world, mode, _, _)| *world == continuous.world && *mode == continuous.mode)
        {
            Some(group) => {
                group.2.push(c as f64);
                group.3.push(d as f64);
            }
            None => groups.push((
                continuous.world.clone(),
                continuous.mode,
                vec![c as f64],
                vec![d as f64],
            )),
        }
    }
    groups
        .into_iter()
        .map(
            |(world, mode, mut continuous, mut discrete)| PathComparison {
                world,
                mode,
                n_pairs: continuous.len(),
                continuous_median_m: median(&mut continuous),
                discrete_median_m: median(&mut discrete),
            },
        )
        .collect()
}

/// One job of the cross product.
struct Job {
    world_idx: usize,
    mode: TeachingMode,
    action_mode: crate::learn::ActionMode,
    seed: u64,
}

/// Runs every combination of `spec` and writes the outputs into `out_dir`.
/// With `teacher_voice`, every word the teacher says is spoken and
/// recognized for real; otherwise it arrives as said.
pub fn run_experiment(
    spec: &ExperimentSpec,
    out_dir: &Path,
    show_progress: bool,
    teacher_voice: Option<&TeacherVoice>,
) -> anyhow::Result<ExperimentOutput> {
    std::fs::create_dir_all(out_dir)
        .with_context(|| format!("create output folder {}", out_dir.display()))?;
    let routes: Vec<Route> = spec
        .worlds
        .iter()
        .map(|world| {
            plan_route(world, &spec.sim.robot, &spec.teacher)
                .with_context(|| format!("plan the teacher's route through world {}", world.name))
        })
        .collect::<anyhow::Result<_>>()?;

    let mut jobs = Vec::new();
    for world_idx in 0..spec.worlds.len() {
        for &mode in &spec.modes {
            for &action_mode in &spec.action_modes {
                for seed in 0..spec.n_seeds as u64 {
                    jobs.push(Job {
                        world_idx,
                        mode,
                        action_mode,
                        seed,
                    });
                }
            }
        }
    }

    let progress = if show_progress {
        ProgressBar::new(jobs.len() as u64)
    } else {
        ProgressBar::hidden()
    };
    progress.set_style(
        ProgressStyle::with_template("{elapsed_precise} [{bar:40}] {pos}/{len} runs {msg}")
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> "),
    );

    let n_workers = if spec.jobs == 0 {
        std::thread::available_parallelism().map_or(1, |n| n.get())
    } else {
        spec.jobs
    }
    .min(jobs.len().max(1));
    let next_job = AtomicUsize::new(0);
    let results: Mutex<Vec<Option<(RunOutcome, f64)>>> = Mutex::new(vec![None; jobs.len()]);
    let failures: Mutex<Vec<String>> = Mutex::new(Vec::new());
    let started = Instant::now();
    std::thread::scope(|scope| {
        for _ in 0..n_workers {
            scope.spawn(|| loop {
                let job_idx = next_job.fetch_add(1, Ordering::Relaxed);
                let Some(job) = jobs.get(job_idx) else {
                    break;
                };
                let run_started = Instant::now();
                let mut voice_channel = match teacher_voice.map(TeacherVoice::channel).transpose() {
                    Ok(channel) => channel,
                    Err(error) => {
                        if let Ok(mut failures) = failures.lock() {
                            failures.push(format!("{error:#}"));
                        }
                        break;
                    }
                };
                let channel: &mut dyn TeacherChannel = match voice_channel.as_mut() {
                    Some(channel) => channel,
                    None => &mut PerfectChannel,
                };
                let schedule = spec.schedule;
                let outcome = run_one(
                    &RunSpec {
                        world: &spec.worlds[job.world_idx],
                        route: &routes[job.world_idx],
                        mode: job.mode,
                        action_mode: job.action_mode,
                        seed: job.seed,
                        sim: &spec.sim,
                        learner: &spec.learner,
                        teacher: &spec.teacher,
                        teacher_kind: &spec.teacher_kind,
                        schedule: &schedule,
                    },
                    channel,
                );
                let wall_seconds = run_started.elapsed().as_secs_f64();
                progress.set_message(format!(
                    "{} {} seed {}: {} episodes",
                    outcome.world,
                    outcome.mode.name(),
                    outcome.seed,
                    outcome.episodes
                ));
                progress.inc(1);
                if let Ok(mut results) = results.lock() {
                    results[job_idx] = Some((outcome, wall_seconds));
                }
            });
        }
    });
    progress.finish_and_clear();
    if let Some(failure) = failures
        .into_inner()
        .ok()
        .and_then(|f| f.into_iter().next())
    {
        anyhow::bail!("the teacher's voice failed: {failure}");
    }
    let elapsed_s = started.elapsed().as_secs_f64();
    let results: Vec<(RunOutcome, f64)> = results
        .into_inner()
        .map_err(|_| anyhow::anyhow!("a run panicked"))?
        .into_iter()
        .collect::<Option<Vec<_>>>()
        .context("a run did not finish")?;

    let total_steps: u64 = results.iter().map(|(o, _)| o.steps).sum();
    let mut summary_rows = Vec::new();
    for world in &spec.worlds {
        for &mode in &spec.modes {
            for &action_mode in &spec.action_modes {
                let group: Vec<&RunOutcome> = results
                    .iter()
                    .map(|(o, _)| o)
                    .filter(|o| {
                        o.world == world.name && o.mode == mode && o.action_mode == action_mode
                    })
                    .collect();
                summary_rows.push(summarize(
                    &world.name,
                    mode,
                    action_mode,
                    spec.learner_name(),
                    &group,
                ));
            }
        }
    }
    let summary = SummaryFile {
        runs: results.iter().map(|(o, wall)| run_row(o, *wall)).collect(),
        summary: summary_rows,
        sim_steps_per_second: total_steps as f64 / elapsed_s.max(1e-9),
        learned_definition: learned_definition(spec),
        teacher: TeacherSummary::new(&spec.teacher_kind, &spec.teacher),
        teacher_voice: teacher_voice.map(|voice| {
            let mut tally = RecognitionTally::default();
            for (outcome, _) in &results {
                if let Some(run_tally) = &outcome.recognition {
                    tally.add(run_tally);
                }
            }
            TeacherVoiceSummary::new(voice.language(), voice.engine_name(), tally)
        }),
    };
    let summary_path = out_dir.join("summary.json");
    let json = serde_json::to_string_pretty(&summary).context("serialise the summary")?;
    std::fs::write(&summary_path, json)
        .with_context(|| format!("write {}", summary_path.display()))?;

    let outcomes: Vec<RunOutcome> = results.into_iter().map(|(o, _)| o).collect();
    let mut warnings = Vec::new();
    warnings.extend(draw_curves(
        &out_dir.join("curves.png"),
        "Duration of each training episode (mean over seeds), as in Figure 3",
        "minutes",
        &curve_panels(spec, &outcomes),
    )?);
    warnings.extend(draw_trajectories(
        &out_dir.join("trajectories.png"),
        &trajectory_panels(spec, &outcomes),
    )?);
    let table = render_table2(&summary.summary, &spec.modes);
    let path_comparisons = compare_paths(&outcomes);
    Ok(ExperimentOutput {
        summary,
        table,
        warnings,
        outcomes,
        path_comparisons,
    })
}

/// Figure 3: per world, the mean simulated minutes of the n-th training
/// episode over the seeds that ran it, one line per mode (and action mode).
fn curve_panels(spec: &ExperimentSpec, outcomes: &[RunOutcome]) -> Vec<(String, Vec<CurveSeries>)> {
    spec.worlds
        .iter()
        .map(|world| {
            let mut series = Vec::new();
            for &mode in &spec.modes {
                for &action_mode in &spec.action_modes {
                    let runs: Vec<&RunOutcome> = outcomes
                        .iter()
                        .filter(|o| {
                            o.world == world.name && o.mode == mode && o.action_mode == action_mode
                        })
                        .collect();
                    let longest = runs
                        .iter()
                        .map(|o| o.episode_figures.len())
                        .max()
                        .unwrap_or(0);
                    let values = (0..longest)
                        .map(|episode_idx| {
                            let minutes: Vec<f64> = runs
                                .iter()
                                .filter_map(|o| o.episode_figures.get(episode_idx))
                                .map(|f| f.sim_seconds / 60.0)
                                .collect();
                            minutes.iter().sum::<f64>() / minutes.len().max(1) as f64
                        })
                        .collect();
                    let label = if spec.action_modes.len() > 1 {
                        format!("{} {}", mode.heading(), action_mode_name(action_mode))
                    } else {
                        mode.heading().to_string()
                    };
                    series.push(CurveSeries { label, values });
                }
            }
            (world.name.clone(), series)
        })
        .collect()
}

/// Figure 2: per world, the learned greedy path of each action mode, taken
/// from the first mode and seed where every action mode learned (else any).
fn trajectory_panels(spec: &ExperimentSpec, outcomes: &[RunOutcome]) -> Vec<TrajectoryPanel> {
    spec.worlds
        .iter()
        .map(|world| {
            let learned = |mode: TeachingMode, seed: u64, action_mode| {
                outcomes.iter().find(|o| {
                    o.world == world.name
                        && o.mode == mode
                        && o.seed == seed
                        && o.action_mode == action_mode
                        && o.learned
                })
            };
            let mut chosen: Vec<&RunOutcome> = Vec::new();
            'search: for &mode in &spec.modes {
                for seed in 0..spec.n_seeds as u64 {
                    let all: Option<Vec<&RunOutcome>> = spec
                        .action_modes
                        .iter()
                        .map(|&a| learned(mode, seed, a))
                        .collect();
                    if let Some(all) = all {
                        chosen = all;
                        break 'search;
                    }
                }
            }
            if chosen.is_empty() {
                chosen = spec
                    .action_modes
                    .iter()
                    .filter_map(|&a| {
                        outcomes
                            .iter()
                            .find(|o| o.world == world.name && o.action_mode == a && o.learned)
                    })
                    .collect();
            }
            TrajectoryPanel {
                title: world.name.clone(),
                walls: world
                    .walls
                    .iter()
                    .map(|s| [s.a.x, s.a.y, s.b.x, s.b.y])
                    .collect(),
                start: (world.start.x_m, world.start.y_m),
                goal: (
                    world.goal.center.x,
                    world.goal.center.y,
                    world.goal.radius_m,
                ),
                lines: chosen
                    .iter()
                    .map(|o| TrajectoryLine {
                        label: format!(
                            "{} actions, {} seed {} ({:.1} m)",
                            action_mode_name(o.action_mode),
                            o.mode.heading(),
                            o.seed,
                            o.path_length_m.unwrap_or(0.0)
                        ),
                        points: o.greedy_path.clone(),
                    })
                    .collect(),
            }
        })
        .collect()
}
