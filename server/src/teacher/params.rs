//! Every tunable of the simulated teacher, with the reasons for its defaults.

/// How the simulated teacher plans, steers, judges and errs.
///
/// The defaults model an attentive but imperfect human watching a Pioneer that
/// drives at most 0.125 m and turns 15 degrees per 0.25 s control step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TeacherParams {
    /// Side of a planning grid cell, metres. Default 0.1 m: a quarter of the
    /// robot's width, fine enough to centre the route in a 1 m doorway to
    /// within a cell, coarse enough that a 30 x 20 m world is 60,000 cells.
    pub planning_cell_m: f32,
    /// Clearance from walls below which the planner charges a penalty, metres.
    /// Default 0.6 m: a little more than half of a 1 m doorway, so every cell
    /// of a doorway is penalised and the cheapest crossing is its middle; in a
    /// 2.2 m corridor the route keeps to the middle band.
    pub preferred_clearance_m: f32,
    /// Extra planning cost per metre for a cell at zero clearance, growing
    /// linearly from 0 at `preferred_clearance_m`. Default 4: a path 0.1 m off
    /// a doorway's middle costs about 40% more per metre, while a detour of a
    /// few metres to avoid a wall is not worth it.
    pub clearance_penalty_per_m: f32,
    /// How far ahead along the route the teacher looks to decide where the
    /// robot should head, metres. Default 0.8 m: about two robot lengths, long
    /// enough that small wobbles on a straight leg need no correction (bends
    /// are handled by `max_corner_cut_m`, doorways by `narrow_lookahead_m`).
    pub lookahead_m: f32,
    /// The lookahead where the route is narrow (closer to walls than
    /// `preferred_clearance_m`, such as a doorway) or about to be, metres.
    /// Default 0.4 m. The teacher can only call turns of 30 degrees (two steps
    /// of 15 between commands), so it lets the heading wander by up to about
    /// 20 degrees, and the robot drifts sideways by up to the lookahead times
    /// tan(20 degrees): 0.29 m at 0.8 m, too much for a 1 m doorway, 0.15 m at
    /// 0.4 m. Elsewhere the longer lookahead saves commands.
    pub narrow_lookahead_m: f32,
    /// How far the straight line to the lookahead point may pass from a bend
    /// of the route before the bend itself becomes the target, metres.
    /// Default 0.1 m: the planner keeps 0.45 m or more from a doorway's jambs
    /// at its middle, and the robot's corners reach 0.29 m from its centre, so
    /// cutting a bend at a doorway by more would brush the jamb.
    pub max_corner_cut_m: f32,
    /// Half-width, in arc length, of the part of the route searched when
    /// tracking the robot from one step to the next, metres. Default 1.0 m:
    /// eight steps of full speed, so tracking never falls behind, while a leg
    /// of the route that doubles back further along stays out of reach.
    pub tracking_window_m: f32,
    /// Heading error to the lookahead point above which the teacher says to
    /// turn, radians. Default 20 degrees: a human tolerates a robot that is
    /// roughly on course rather than correcting every wobble.
    pub heading_tolerance_rad: f32,
    /// Heading error under which a turn is stopped, radians (the hysteresis
    /// that keeps the teacher from alternating "left"/"forward"). Default 7
    /// degrees, about a third of the tolerance and a bit under half of the 15
    /// degrees the robot turns in one step, so a turn stops within one step of
    /// the best heading.
    pub heading_release_rad: f32,
    /// Fewest control steps between two commands. Default 2 (0.5 s): a human
    /// cannot speak, and a recogniser cannot decode, four commands a second.
    pub min_steps_between_commands: u32,
    /// Fraction of learning steps on which the teacher judges the robot aloud.
    /// Default 0.5: two short words a second of robot time ("bien", "mal"),
    /// an eager teacher. What the rate does to learning is measured in
    /// docs/learning.md ("Earlier results", the teacher's feedback rate).
    pub feedback_fraction: f64,
    /// Share of excellent-grade steps (fast, well aligned progress) that are
    /// called "excellent" rather than "good". Default 0.3: praise is kept
    /// special, and +50 on every straight step would swamp the other rewards.
    pub excellent_share: f64,
    /// Probability that a spoken command is heard as a random other action.
    /// Default 0.05: a small-vocabulary recogniser such as the paper's Sphinx3
    /// setup gets roughly one command in twenty wrong.
    pub wrong_command_rate: f64,
    /// Probability that a spoken qualifier comes out as its opposite
    /// (good/bad, excellent/terrible), by misrecognition or a slip of the
    /// tongue. Default 0.05, as for commands.
    pub wrong_qualifier_rate: f64,
    /// Learning steps without new progress along the route after which the
    /// teacher steps in with a command. Default 12 (3 s): long enough to let
    /// the robot try a turn of 180 degrees on its own, short enough that a
    /// human would not have lost patience.
    pub stuck_steps: u32,
    /// Route progress in one step that counts as good, metres. Default 0.04 m,
    /// a third of a full-speed step: the robot is clearly getting somewhere.
    pub good_progress_m: f32,
    /// Route progress in one step that counts as excellent when the robot is
    /// also well aligned, metres. Default 0.1 m, 80% of a full-speed step.
    pub excellent_progress_m: f32,
    /// Route progress lost in one step that counts as bad, metres. Default
    /// 0.02 m: more than the jitter of a robot turning near the route, less
    /// than one backward step (0.0625 m).
    pub bad_regress_m: f32,
    /// Distance from the route beyond which moving further away is bad,
    /// metres. Default 1.0 m: inside a room a robot may wander a little, but
    /// a metre off the route it is heading somewhere else.
    pub off_route_m: f32,
    /// Footprint clearance under which the robot is too near a wall: bad,
    /// metres. Default 0.15 m.
    pub near_wall_m: f32,
    /// Footprint clearance under which the robot is about to hit a wall:
    /// terrible, metres. Default 0.05 m.
    pub very_near_wall_m: f32,
    /// Change of heading error, in one step of turning with little progress,
    /// that the teacher notices as turning toward or away from the route,
    /// radians. Default 5 degrees, a third of a full turning step.
    pub noticeable_turn_rad: f32,
}

impl Default for TeacherParams {
    fn default() -> Self {
        TeacherParams {
            planning_cell_m: 0.1,
            preferred_clearance_m: 0.6,
            clearance_penalty_per_m: 4.0,
            lookahead_m: 0.8,
            narrow_lookahead_m: 0.4,
            max_corner_cut_m: 0.1,
            tracking_window_m: 1.0,
            heading_tolerance_rad: 20f32.to_radians(),
            heading_release_rad: 7f32.to_radians(),
            min_steps_between_commands: 2,
            feedback_fraction: 0.5,
            excellent_share: 0.3,
            wrong_command_rate: 0.05,
            wrong_qualifier_rate: 0.05,
            stuck_steps: 12,
            good_progress_m: 0.04,
            excellent_progress_m: 0.1,
            bad_regress_m: 0.02,
            off_route_m: 1.0,
            near_wall_m: 0.15,
            very_near_wall_m: 0.05,
            noticeable_turn_rad: 5f32.to_radians(),
        }
    }
}
