//! Table 2 of the paper beside ours: episodes and simulated minutes to learn,
//! per world and teaching mode.

use std::fmt::Write;

use super::spec::TeachingMode;
use super::summary::SummaryRow;

/// The paper's Table 2: (episodes, minutes) per task and mode (RL, RL+F, RL+T+F).
pub fn paper_table2(world: &str, mode: TeachingMode) -> Option<(f64, f64)> {
    let column = match mode {
        TeachingMode::Rl => 0,
        TeachingMode::RlF => 1,
        TeachingMode::RlTF => 2,
    };
    let (episodes, minutes): ([f64; 3], [f64; 3]) = match world {
        "t1" => ([13.0, 9.0, 6.0], [103.93, 19.59, 12.85]),
        "t2" => ([6.0, 7.0, 7.0], [66.4, 15.1, 13.0]),
        "t3" => ([12.0, 12.0, 7.0], [100.65, 38.2, 18.09]),
        "t4" => ([7.0, 12.0, 11.0], [99.1, 23.43, 24.61]),
        _ => return None,
    };
    Some((episodes[column], minutes[column]))
}

/// Renders the comparison as text: one block for episodes, one for minutes,
/// one row per world and action mode, "ours (paper)" in each cell.
pub fn render_table2(rows: &[SummaryRow], modes: &[TeachingMode]) -> String {
    let mut keys: Vec<(String, String)> = Vec::new();
    for row in rows {
        let key = (row.world.clone(), row.actions.clone());
        if !keys.contains(&key) {
            keys.push(key);
        }
    }
    let find = |world: &str, actions: &str, mode: TeachingMode| {
        rows.iter()
            .find(|r| r.world == world && r.actions == actions && r.mode == mode.name())
    };
    let mut text = String::new();
    for (title, pick) in [
        ("Episodes to learn: ours (paper)", 0usize),
        ("Simulated minutes to learn: ours (paper)", 1usize),
    ] {
        let _ = writeln!(text, "{title}");
        let _ = write!(text, "{:<18}", "world");
        for mode in modes {
            let _ = write!(text, "{:>22}", mode.heading());
        }
        let _ = writeln!(text);
        for (world, actions) in &keys {
            let _ = write!(text, "{:<18}", format!("{world} {actions}"));
            for &mode in modes {
                let cell = match find(world, actions, mode) {
                    Some(row) => {
                        let ours = if pick == 0 {
                            row.episodes_mean
                        } else {
                            row.sim_minutes_mean
                        };
                        let learned = if row.learned_fraction < 1.0 {
                            format!(" {:.0}%", 100.0 * row.learned_fraction)
                        } else {
                            String::new()
                        };
                        let paper = paper_table2(world, mode)
                            .map(|(e, m)| format!(" ({:.1})", if pick == 0 { e } else { m }))
                            .unwrap_or_default();
                        format!("{ours:.1}{paper}{learned}")
                    }
                    None => "-".to_string(),
                };
                let _ = write!(text, "{cell:>22}");
            }
            let _ = writeln!(text);
        }
        let _ = writeln!(text);
    }
    text
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_figures_are_table2() {
        assert_eq!(paper_table2("t1", TeachingMode::Rl), Some((13.0, 103.93)));
        assert_eq!(paper_table2("t4", TeachingMode::RlTF), Some((11.0, 24.61)));
        assert_eq!(paper_table2("mine", TeachingMode::Rl), None);
    }

    #[test]
    fn table_shows_ours_beside_the_papers() {
        let row = SummaryRow {
            world: "t1".into(),
            mode: "rl".into(),
            actions: "continuous".into(),
            episodes_mean: 4.5,
            episodes_std: 1.0,
            episodes_quartiles: [4.0, 4.5, 5.0],
            sim_minutes_mean: 20.25,
            sim_minutes_quartiles: [18.0, 20.0, 22.0],
            learned_fraction: 0.8,
            path_length_m_mean: Some(7.0),
            states_mean: 30.0,
            learning_goal_fraction: 0.25,
            learning_collision_fraction: 0.5,
            learner: "teachbot".into(),
            utterances_per_minute: 12.0,
            feedback_delay_s_mean: Some(0.9),
        };
        let text = render_table2(&[row], &[TeachingMode::Rl]);
        assert!(text.contains("4.5 (13.0) 80%"), "{text}");
        assert!(
            text.contains("20.2 (103.9) 80%") || text.contains("20.3 (103.9) 80%"),
            "{text}"
        );
    }
}
