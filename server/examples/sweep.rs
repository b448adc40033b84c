use teachbot::experiment::spec::*;
use teachbot::experiment::*;
use teachbot::learn::ActionMode;
fn env<T: std::str::FromStr>(k: &str) -> Option<T> {
    std::env::var(k).ok().and_then(|v| v.parse().ok())
}
fn main() {
    let args: Vec<String> = std::env::args().collect();
    let worlds = args[1]
        .split(',')
        .map(|w| teachbot::worlds::resolve_world(w).unwrap())
        .collect();
    let modes = args[2]
        .split(',')
        .map(|m| TeachingMode::from_name(m).unwrap())
        .collect();
    let actions = args
        .get(4)
        .map(|a| {
            a.split(',')
                .map(|x| action_mode_from_name(x).unwrap())
                .collect()
        })
        .unwrap_or(vec![ActionMode::Continuous]);
    let mut spec = ExperimentSpec::new(worlds, modes, actions, args[3].parse().unwrap());
    if let Some(t) = env("THR") {
        spec.learner.representation = teachbot::learn::states::StateRepresentation::Pearson {
            threshold: t,
            nearest_reading_tolerance: env::<f32>("NTOL").filter(|v| *v > 0.0),
        };
    }
    if let Some(t) = env("EPS") {
        spec.learner.exploration_rate = t;
    }
    if let Some(t) = env("ALPHA") {
        spec.learner.sarsa.alpha = t;
    }
    if let Some(t) = env("GAMMA") {
        spec.learner.sarsa.gamma = t;
    }
    if let Some(t) = env("LAMBDA") {
        spec.learner.sarsa.lambda = t;
    }
    if let Some(t) = env("CMDR") {
        spec.learner.rewards.commanded_step = t;
    }
    if let Some(t) = env("SIMTOL") {
        spec.learner.blend.similar_q_tolerance = t;
    }
    if let Some(t) = env("NEAR") {
        spec.learner.rewards.near_wall_clearance_m = t;
    }
    if let Some(t) = env("TURN") {
        spec.learner.velocities.turn_rad_s = f32::to_radians(t);
    }
    if let Some(t) = env("BACK") {
        spec.learner.velocities.backward_m_s = t;
    }
    if let Some(t) = env("REPL") {
        spec.learner.sarsa.replacing_traces = t;
    }
    if let Some(t) = env("DT") {
        spec.sim.control_step_s = t;
        spec.sim.motion_substeps = (t / 0.0625) as usize;
    }
    if let Some(t) = env("MAXSTEPS") {
        spec.schedule.max_steps_per_episode = t;
    }
    if let Some(t) = env("EVALSTEPS") {
        spec.schedule.max_steps_per_evaluation = t;
    }
    if let Some(t) = env("INHERIT") {
        spec.learner.inherit_q_from_nearest = t;
    }
    if let Ok(t) = std::env::var("XF") {
        spec.learner.scan_transform = match t.as_str() {
            "log" => teachbot::learn::learner::ScanTransform::Log,
            "inv" => teachbot::learn::learner::ScanTransform::Inverse,
            _ => teachbot::learn::learner::ScanTransform::Raw,
        };
    }
    if let Some(t) = env("K") {
        spec.schedule.evaluations_to_pass = t;
    }
    if let Some(t) = env("JIT") {
        spec.schedule.start_jitter_m = t;
        spec.schedule.start_jitter_deg = t * 60.0;
    }
    if let Some(t) = env("CUT") {
        spec.learner.sarsa.cut_traces_after_random_actions = t;
    }
    if let Some(t) = env("HOLD") {
        spec.schedule.max_hold_steps = t;
    }
    if let Some(t) = env("MAXEP") {
        spec.schedule.max_episodes = t;
    }
    if let Some(t) = env("TRACES") {
        spec.schedule.n_traces = t;
    }
    if let Some(t) = env("FB") {
        spec.teacher.feedback_fraction = t;
    }
    let t0 = std::time::Instant::now();
    let out = run_experiment(&spec, std::path::Path::new("/tmp/sweep"), false).unwrap();
    print!("{}", out.table);
    for r in &out.summary.summary {
        println!(
            "{} {} {} states {:.0} path {:?}",
            r.world, r.mode, r.actions, r.states_mean, r.path_length_m_mean
        );
    }
    println!(
        "wall {:.1}s steps/s {:.0}",
        t0.elapsed().as_secs_f64(),
        out.summary.sim_steps_per_second
    );
}
