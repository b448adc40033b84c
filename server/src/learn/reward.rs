//! The reward of a step: the task's own (R_RL) plus the teacher's (R_U), Eq. 10.

use crate::sim::StepReport;

/// The task's rewards, with the paper's values (Section 5).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RewardParams {
    /// On reaching the goal.
    pub goal: f64,
    /// On touching a wall (the episode ends).
    pub collision: f64,
    /// On a step that ends closer to a wall than `near_wall_clearance_m`.
    pub near_wall: f64,
    /// On every other step.
    pub step: f64,
    /// Footprint clearance under which a step counts as close to a wall, metres.
    pub near_wall_clearance_m: f32,
    /// R_U of a step whose action the teacher specified: the paper gives a user
    /// reward "when the user specifies an action or qualifies the behavior of
    /// the robot" (Section 4.2). It is what makes a demonstrated action worth
    /// more than an untried one (Q = 0) after a trace of -1 steps.
    pub commanded_step: f64,
    /// Reward for a decision that led the robot into a state it had never
    /// seen (novelty-driven exploration); 0, the paper's, gives none.
    pub new_state_bonus: f64,
}

impl Default for RewardParams {
    fn default() -> Self {
        RewardParams {
            goal: 100.0,
            collision: -100.0,
            near_wall: -100.0,
            step: -1.0,
            near_wall_clearance_m: 0.08,
            commanded_step: 5.0,
            new_state_bonus: 0.0,
        }
    }
}

/// R_RL: the task's reward for one step of the simulator.
pub fn task_reward(params: &RewardParams, report: &StepReport) -> f64 {
    if report.collided {
        params.collision
    } else if report.reached_goal {
        params.goal
    } else if report.clearance_m < params.near_wall_clearance_m {
        params.near_wall
    } else {
        params.step
    }
}

/// Eq. 10 of the paper: R = R_RL + R_U, the task's reward plus the user's.
pub fn total_reward_eq10(task_reward: f64, user_reward: f64) -> f64 {
    task_reward + user_reward
}

#[cfg(test)]
mod tests {
    use super::*;

    fn report(collided: bool, reached_goal: bool, clearance_m: f32) -> StepReport {
        StepReport {
            collided,
            reached_goal,
            clearance_m,
            travelled_m: 0.1,
        }
    }

    #[test]
    fn task_rewards_follow_the_paper() {
        let params = RewardParams::default();
        assert_eq!(task_reward(&params, &report(false, true, 0.5)), 100.0);
        assert_eq!(task_reward(&params, &report(true, false, 0.0)), -100.0);
        assert_eq!(task_reward(&params, &report(false, false, 0.05)), -100.0);
        assert_eq!(task_reward(&params, &report(false, false, 0.5)), -1.0);
    }

    #[test]
    fn user_reward_adds_to_the_task_reward() {
        assert_eq!(total_reward_eq10(-1.0, 10.0), 9.0);
        assert_eq!(total_reward_eq10(-100.0, -50.0), -150.0);
    }
}
