//! A human-paced simulated teacher: what a person watching the robot says
//! while it learns, and when the words reach it.
//!
//! The oracle teacher of [`super::simulated`] judges half of all 0.25 s steps,
//! two words a second, against centimetres of progress, and its words land
//! on the step they are about. A person does not: they say a word every few
//! seconds, judge what they can see over the last second or so (the robot
//! turning toward the way to go or away from it, nearing a wall, getting on
//! along the way, passing a doorway, a collision, the goal), miss some
//! moments, and their word reaches the robot 0.5 to 1.6 s after what it is
//! about (seeing, deciding, speaking, recognition).
//!
//! Invariant: pure and deterministic for the caller's generator; times are
//! seconds on the episode's clock.

use std::collections::VecDeque;

use rand::Rng;
use rand_distr::{Distribution, Exp, StandardNormal};

use super::controller::{heading_error_rad, lookahead_point};
use super::memory::TeacherMemory;
use super::mistakes::{heard_command, heard_qualifier};
use super::params::TeacherParams;
use super::route::Route;
use super::simulated::{qualify, rescue_command, TeacherObservation};
use crate::learn::credit::DelayDistribution;
use crate::learn::{Action, Qualifier, TeachingEvent};

/// How fast a person speaks, how late their words arrive and what they
/// notice.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HumanParams {
    /// Utterances a minute while there is something worth saying. Default 20
    /// (one every 3 s): the middle of the one-every-2-to-4-s pace of a person
    /// commenting on a robot; the moments with nothing to say and the ones
    /// missed make the pace a little slower than that.
    pub utterances_per_minute: f64,
    /// Fewest seconds between two words reaching the robot. Default 1 s: a
    /// person cannot say, and be heard saying, two words in less.
    pub min_gap_s: f64,
    /// The delay from the moment judged to the word's arrival: median 0.9 s,
    /// 5 to 95% within 0.5 and 1.6 s ([`DelayDistribution`]'s defaults).
    pub delay: DelayDistribution,
    /// Shortest delay drawn, seconds. Default 0.3 s: nobody reacts, speaks
    /// and is decoded faster.
    pub min_delay_s: f64,
    /// Probability that a moment worth a word passes unremarked (the person
    /// looked away, or was talking to someone). Default 0.2.
    pub miss_rate: f64,
    /// How much of the robot's recent motion the person judges, seconds.
    /// Default 1 s: four control steps, long enough to see a turn or a run
    /// ahead, where one 0.25 s step of 4 cm is not visible.
    pub watch_window_s: f64,
    /// Change of heading error toward or away from the way to go over the
    /// window that a person notices, radians. Default 20 degrees: about a
    /// turn of a step and a half, clearly visible.
    pub noticeable_turn_rad: f32,
    /// Progress along the way over the window that a person sees as getting
    /// on, metres. Default 0.25 m: half of full speed kept for a second.
    pub noticeable_progress_m: f32,
    /// Progress lost over the window that a person sees as going back,
    /// metres. Default 0.1 m: clearly backing away, more than turning jitter.
    pub noticeable_regress_m: f32,
    /// Fewest seconds between two commands of a trace. Default 1 s, the
    /// pace of speech (the oracle's 0.5 s is two commands a second).
    pub trace_command_gap_s: f64,
    /// Heading error from the way beyond which a person, seeing the robot
    /// not turning back, tells it which way to turn ("left!") rather than
    /// only "bad", radians. Default 45 degrees: plainly going the wrong way.
    /// The paper's teacher gives "qualifiers and commands of actions" at
    /// any moment of learning (Section 5).
    pub steer_heading_rad: f32,
}

impl Default for HumanParams {
    fn default() -> Self {
        HumanParams {
            utterances_per_minute: 20.0,
            min_gap_s: 1.0,
            delay: DelayDistribution::default(),
            min_delay_s: 0.3,
            miss_rate: 0.2,
            watch_window_s: 1.0,
            noticeable_turn_rad: 20f32.to_radians(),
            noticeable_progress_m: 0.25,
            noticeable_regress_m: 0.1,
            trace_command_gap_s: 1.0,
            steer_heading_rad: 45f32.to_radians(),
        }
    }
}

impl HumanParams {
    /// The teacher's parameters for traces at this person's pace: commands
    /// no closer than `trace_command_gap_s`. A turn then lasts at least the
    /// gap, `turn_rad_s` times it (45 degrees at 0.75 s), so a person starts
    /// a turn only when the heading is off by more than 60% of that: a turn
    /// started at the tolerance ends within it on the other side, and the
    /// teacher does not swing the robot from "left" to "right".
    pub fn pace_traces(
        &self,
        teacher: &TeacherParams,
        control_step_s: f64,
        turn_rad_s: f32,
    ) -> TeacherParams {
        let gap_steps = (self.trace_command_gap_s / control_step_s).ceil() as u32;
        let shortest_turn_rad = turn_rad_s * (gap_steps as f64 * control_step_s) as f32;
        TeacherParams {
            min_steps_between_commands: teacher.min_steps_between_commands.max(gap_steps),
            heading_tolerance_rad: teacher.heading_tolerance_rad.max(0.6 * shortest_turn_rad),
            ..*teacher
        }
    }
}

/// A word on its way: said about `moment_s`, reaching the robot at `arrives_at_s`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WordInFlight {
    /// What was said (before the recognizer hears it).
    pub event: TeachingEvent,
    /// The moment judged, seconds.
    pub moment_s: f64,
    /// When it reaches the learner, seconds.
    pub arrives_at_s: f64,
}

/// What a person makes of what they saw.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Judgement {
    /// A word of praise or blame.
    Qualify(Qualifier),
    /// The way to turn, said as a command.
    Steer(Action),
}

/// What the person saw at one moment.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Sight {
    at_s: f64,
    arc_m: f32,
    lateral_m: f32,
    clearance_m: f32,
    heading_error_rad: f32,
}

/// One episode of a human-paced teacher: what it has seen, when it can
/// speak again, and its words on their way. Start each episode with a fresh one.
#[derive(Clone, Debug)]
pub struct HumanTeacher {
    params: HumanParams,
    sights: VecDeque<Sight>,
    ready_at_s: f64,
    last_arrival_s: f64,
    in_flight: VecDeque<WordInFlight>,
    /// Words said so far.
    pub utterances: u32,
    /// Sum of the delays of the words said, seconds.
    pub delay_sum_s: f64,
}

impl HumanTeacher {
    /// A teacher at the start of an episode, ready to speak.
    pub fn new(params: HumanParams) -> HumanTeacher {
        HumanTeacher {
            params,
            sights: VecDeque::new(),
            ready_at_s: 0.0,
            last_arrival_s: f64::NEG_INFINITY,
            in_flight: VecDeque::new(),
            utterances: 0,
            delay_sum_s: 0.0,
        }
    }

    /// Watches one learning step that ended at `now_s` and decides whether
    /// to say something about it; a word said is put on its way.
    ///
    /// In order: a collision is always "terrible" and the goal always
    /// "goal" (said as soon as the pace allows); otherwise the person speaks
    /// only when ready (a gap after the last word, `min_gap_s` plus an
    /// exponential wait for a mean of `utterances_per_minute`): a robot
    /// stuck for `stuck_steps` gets the command a trace would give, and
    /// otherwise the last `watch_window_s` are judged ([`judge_window`]);
    /// a moment worth a word is missed with probability `miss_rate`.
    /// Commands may be misheard and qualifiers flipped at the teacher's rates.
    pub fn watch(
        &mut self,
        teacher: &TeacherParams,
        route: &Route,
        memory: &mut TeacherMemory,
        observation: &TeacherObservation,
        now_s: f64,
        rng: &mut impl Rng,
    ) {
        let before = memory.locate(teacher, route, observation.pose_before.position());
        memory.tracked_arc_m = before.arc_m;
        let after = memory.track(teacher, route, observation.pose_after.position());
        let target = lookahead_point(teacher, route, observation.pose_after.position(), &after);
        self.sights.push_back(Sight {
            at_s: now_s,
            arc_m: after.arc_m,
            lateral_m: after.lateral_m,
            clearance_m: observation.report.clearance_m,
            heading_error_rad: heading_error_rad(&observation.pose_after, target),
        });
        while self
            .sights
            .front()
            .is_some_and(|sight| sight.at_s < now_s - self.params.watch_window_s - 1e-9)
        {
            self.sights.pop_front();
        }

        if observation.report.collided {
            let said = heard_qualifier(Qualifier::Terrible, teacher.wrong_qualifier_rate, rng);
            self.say(qualify(said), now_s, rng);
            return;
        }
        if observation.report.reached_goal {
            self.say(qualify(Qualifier::Goal), now_s, rng);
            return;
        }
        if now_s < self.ready_at_s {
            return;
        }
        if memory.steps_since_progress >= teacher.stuck_steps {
            let command = rescue_command(teacher, route, memory, observation, rng);
            self.say(command, now_s, rng);
            return;
        }
        let Some(judged) = judge_window(&self.params, teacher, route, &self.sights) else {
            return;
        };
        if rng.random::<f64>() < self.params.miss_rate {
            // Looked away: the next chance comes after a gap, as after a word.
            self.ready_at_s = now_s + self.gap_s(rng);
            return;
        }
        let judged = match judged {
            Judgement::Steer(wanted) => {
                let heard = heard_command(wanted, teacher.wrong_command_rate, rng);
                memory.remember_command(heard, observation.step_idx);
                let command = TeachingEvent::Command {
                    action: heard,
                    qualifier: None,
                };
                self.say(command, now_s, rng);
                return;
            }
            Judgement::Qualify(qualifier) => qualifier,
        };
        let said =
            if judged == Qualifier::Excellent && rng.random::<f64>() >= teacher.excellent_share {
                Qualifier::Good
            } else {
                judged
            };
        let heard = heard_qualifier(said, teacher.wrong_qualifier_rate, rng);
        self.say(qualify(heard), now_s, rng);
    }

    /// The words that have reached the robot by `now_s`, oldest first.
    pub fn arrived(&mut self, now_s: f64) -> Vec<WordInFlight> {
        let mut arrived = Vec::new();
        while self
            .in_flight
            .front()
            .is_some_and(|word| word.arrives_at_s <= now_s + 1e-9)
        {
            arrived.extend(self.in_flight.pop_front());
        }
        arrived
    }

    /// Every word still on its way, once the episode has ended: the learner
    /// waits for the words about its last moments before its last update.
    pub fn still_in_flight(&mut self) -> Vec<WordInFlight> {
        self.in_flight.drain(..).collect()
    }

    /// Seconds to the next chance to speak: at least `min_gap_s`, on average
    /// a minute over `utterances_per_minute`.
    fn gap_s(&self, rng: &mut impl Rng) -> f64 {
        let mean_s = 60.0 / self.params.utterances_per_minute.max(1e-6);
        let extra_mean_s = (mean_s - self.params.min_gap_s).max(1e-6);
        let extra = Exp::new(1.0 / extra_mean_s).map_or(0.0, |exp| exp.sample(rng));
        self.params.min_gap_s + extra
    }

    /// A delay from the teacher's distribution, within `[min_delay_s, max_s]`.
    fn delay_s(&self, rng: &mut impl Rng) -> f64 {
        let distribution = &self.params.delay;
        let z: f64 = StandardNormal.sample(rng);
        (distribution.median_s * (distribution.log_sigma * z).exp())
            .clamp(self.params.min_delay_s, distribution.max_s)
    }

    /// Says `event` about the moment `now_s`: it arrives after a delay, and
    /// never sooner than `min_gap_s` after the word before.
    fn say(&mut self, event: TeachingEvent, now_s: f64, rng: &mut impl Rng) {
        let arrives_at_s =
            (now_s + self.delay_s(rng)).max(self.last_arrival_s + self.params.min_gap_s);
        self.last_arrival_s = arrives_at_s;
        self.ready_at_s = now_s + self.gap_s(rng);
        self.utterances += 1;
        self.delay_sum_s += arrives_at_s - now_s;
        self.in_flight.push_back(WordInFlight {
            event,
            moment_s: now_s,
            arrives_at_s,
        });
    }
}

/// What a person makes of the robot's last `watch_window_s` (the `sights`,
/// oldest first), or `None` when nothing caught the eye.
///
/// In order: nearly touching a wall (`very_near_wall_m`) is terrible, getting
/// nearer a wall within `near_wall_m` bad; a robot more than `off_route_m`
/// off the way and getting further is bad; losing `noticeable_regress_m` of
/// the way is bad; getting on by `noticeable_progress_m` while heading
/// within `heading_tolerance_rad` of the way is good, and excellent-grade
/// through a narrow passage (a doorway) or at more than 80% of full speed
/// with the heading within `heading_release_rad`; otherwise turning toward
/// the way by `noticeable_turn_rad` is good and away from it bad. Before
/// all but the walls: heading more than `steer_heading_rad` off the way and
/// not turning back, the robot is told which way to turn.
fn judge_window(
    params: &HumanParams,
    teacher: &TeacherParams,
    route: &Route,
    sights: &VecDeque<Sight>,
) -> Option<Judgement> {
    use Judgement::{Qualify, Steer};
    let (first, last) = (sights.front()?, sights.back()?);
    if last.clearance_m < teacher.very_near_wall_m {
        return Some(Qualify(Qualifier::Terrible));
    }
    if last.clearance_m < teacher.near_wall_m && last.clearance_m < first.clearance_m {
        return Some(Qualify(Qualifier::Bad));
    }
    let heading_error = last.heading_error_rad.abs();
    let turned_toward_rad = first.heading_error_rad.abs() - heading_error;
    if heading_error > params.steer_heading_rad && turned_toward_rad < params.noticeable_turn_rad {
        let way = if last.heading_error_rad > 0.0 {
            Action::Left
        } else {
            Action::Right
        };
        return Some(Steer(way));
    }
    if last.lateral_m > teacher.off_route_m && last.lateral_m > first.lateral_m + 0.05 {
        return Some(Qualify(Qualifier::Bad));
    }
    let progress_m = last.arc_m - first.arc_m;
    if progress_m <= -params.noticeable_regress_m {
        return Some(Qualify(Qualifier::Bad));
    }
    let elapsed_s = (last.at_s - first.at_s).max(1e-6) as f32;
    if progress_m >= params.noticeable_progress_m * elapsed_s / params.watch_window_s as f32
        && heading_error <= teacher.heading_tolerance_rad
    {
        let through_doorway = route.is_narrow_within(first.arc_m, last.arc_m);
        let fast_and_straight = progress_m >= teacher.excellent_progress_m * 4.0 * elapsed_s
            && heading_error <= teacher.heading_release_rad;
        return Some(Qualify(if through_doorway || fast_and_straight {
            Qualifier::Excellent
        } else {
            Qualifier::Good
        }));
    }
    if turned_toward_rad >= params.noticeable_turn_rad {
        Some(Qualify(Qualifier::Good))
    } else if turned_toward_rad <= -params.noticeable_turn_rad {
        Some(Qualify(Qualifier::Bad))
    } else {
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::{Pose, StepReport};
    use nalgebra::Point2;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    const STEP_S: f64 = 0.25;

    /// A 200 m route due east from the origin.
    fn straight_route() -> Route {
        Route::new(vec![Point2::new(0.0, 0.0), Point2::new(200.0, 0.0)], 0.5).expect("route")
    }

    fn observation(before: Pose, after: Pose, step_idx: u32, collided: bool) -> TeacherObservation {
        TeacherObservation {
            pose_before: before,
            pose_after: after,
            report: StepReport {
                collided,
                reached_goal: false,
                clearance_m: 0.8,
                travelled_m: (after.position() - before.position()).norm(),
            },
            step_idx,
        }
    }

    /// A teacher that never errs.
    fn faithful() -> TeacherParams {
        TeacherParams {
            wrong_command_rate: 0.0,
            wrong_qualifier_rate: 0.0,
            ..TeacherParams::default()
        }
    }

    /// Every word a human teacher says about a robot driving due east at
    /// full speed for `steps` steps.
    fn words_about_a_straight_run(steps: u32, seed: u64) -> (Vec<WordInFlight>, HumanTeacher) {
        let route = straight_route();
        let teacher = faithful();
        let start = Pose::new(0.0, 0.0, 0.0);
        let mut memory = TeacherMemory::starting_at(&route, &start);
        let mut human = HumanTeacher::new(HumanParams::default());
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut words = Vec::new();
        for step in 0..steps {
            let before = Pose::new(0.125 * step as f32, 0.0, 0.0);
            let after = Pose::new(0.125 * (step + 1) as f32, 0.0, 0.0);
            let now_s = f64::from(step + 1) * STEP_S;
            human.watch(
                &teacher,
                &route,
                &mut memory,
                &observation(before, after, step, false),
                now_s,
                &mut rng,
            );
            words.extend(human.arrived(now_s));
        }
        words.extend(human.still_in_flight());
        (words, human)
    }

    #[test]
    fn a_person_speaks_every_few_seconds_never_twice_in_a_second_and_late() {
        // 300 s of a robot doing well: always something to praise.
        let (words, human) = words_about_a_straight_run(1200, 3);
        assert_eq!(words.len() as u32, human.utterances);
        let gaps: Vec<f64> = words
            .windows(2)
            .map(|pair| pair[1].arrives_at_s - pair[0].arrives_at_s)
            .collect();
        assert!(gaps.iter().all(|&gap| gap >= 1.0 - 1e-9), "{gaps:?}");
        let mean_gap = gaps.iter().sum::<f64>() / gaps.len() as f64;
        // 20 a minute while there is something to say, one in five missed.
        assert!((2.0..=4.5).contains(&mean_gap), "mean gap {mean_gap} s");
        let mut delays: Vec<f64> = words.iter().map(|w| w.arrives_at_s - w.moment_s).collect();
        delays.sort_by(f64::total_cmp);
        let quantile = |q: f64| delays[((delays.len() - 1) as f64 * q).round() as usize];
        assert!(
            (0.75..=1.05).contains(&quantile(0.5)),
            "median {}",
            quantile(0.5)
        );
        assert!(
            (0.35..=0.65).contains(&quantile(0.05)),
            "5% {}",
            quantile(0.05)
        );
        assert!(
            (1.3..=1.9).contains(&quantile(0.95)),
            "95% {}",
            quantile(0.95)
        );
        assert!((human.delay_sum_s / f64::from(human.utterances) - 0.95).abs() < 0.15);
        // Driving straight along the way is praised, never blamed.
        assert!(words.iter().all(|w| matches!(
            w.event,
            TeachingEvent::Qualify {
                qualifier: Qualifier::Good | Qualifier::Excellent,
                ..
            }
        )));
    }

    #[test]
    fn turning_away_is_bad_turning_back_is_good_and_a_collision_is_terrible() {
        let route = straight_route();
        let teacher = faithful();
        let params = HumanParams {
            miss_rate: 0.0,
            ..HumanParams::default()
        };
        let said = |headings_deg: &[f32], collide_at_end: bool| {
            let start = Pose::new(5.0, 0.0, headings_deg[0].to_radians());
            let mut memory = TeacherMemory::starting_at(&route, &start);
            let mut human = HumanTeacher::new(params);
            let mut rng = ChaCha8Rng::seed_from_u64(1);
            for (step, pair) in headings_deg.windows(2).enumerate() {
                let before = Pose::new(5.0, 0.0, pair[0].to_radians());
                let after = Pose::new(5.0, 0.0, pair[1].to_radians());
                let collided = collide_at_end && step + 2 == headings_deg.len();
                let now_s = (step + 1) as f64 * STEP_S;
                human.watch(
                    &teacher,
                    &route,
                    &mut memory,
                    &observation(before, after, step as u32, collided),
                    now_s,
                    &mut rng,
                );
            }
            human
                .still_in_flight()
                .into_iter()
                .map(|word| word.event)
                .collect::<Vec<_>>()
        };
        let qualifier = |events: &[TeachingEvent]| match events.last() {
            Some(TeachingEvent::Qualify { qualifier, .. }) => Some(*qualifier),
            _ => None,
        };
        // Turning on the spot from the way to 60 degrees off it, in 15 degree steps.
        assert_eq!(
            qualifier(&said(&[0.0, 15.0, 30.0, 45.0, 60.0], false)),
            Some(Qualifier::Bad)
        );
        assert_eq!(
            qualifier(&said(&[60.0, 45.0, 30.0, 15.0, 0.0], false)),
            Some(Qualifier::Good)
        );
        // Standing still: nothing to say.
        assert_eq!(said(&[0.0, 0.0, 0.0, 0.0, 0.0], false), vec![]);
        assert_eq!(
            qualifier(&said(&[0.0, 0.0], true)),
            Some(Qualifier::Terrible)
        );
    }
}

#[cfg(test)]
mod trace_tests {
    use super::*;
    use crate::teacher::fixtures::{run_trace, TraceEnd};
    use crate::teacher::planner::plan_route;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn traces_at_a_persons_pace_reach_the_goal_of_every_builtin_world() {
        let oracle = TeacherParams {
            wrong_command_rate: 0.0,
            ..TeacherParams::default()
        };
        let paced = HumanParams::default().pace_traces(&oracle, 0.25, 60f32.to_radians());
        assert_eq!(paced.min_steps_between_commands, 4);
        let robot = crate::sim::RobotParams::default();
        for name in crate::worlds::BUILTIN_WORLD_NAMES {
            let world = crate::worlds::builtin_world(name).expect("built-in world");
            let route = plan_route(&world, &robot, &paced).expect("route exists");
            for seed in 0..3 {
                let mut rng = ChaCha8Rng::seed_from_u64(seed);
                let end = run_trace(&paced, &world, &route, 1500, &mut rng);
                assert!(
                    matches!(end, TraceEnd::Stopped { .. }),
                    "{name} seed {seed}: {end:?}"
                );
            }
        }
    }
}
