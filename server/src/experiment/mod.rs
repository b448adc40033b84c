//! The headless experiment runner: trains the learner on each world in each
//! teaching mode for several seeds, as the paper's Section 5 does, and writes
//! Table 2, Figure 2 and Figure 3.
//!
//! Read in this order: [`spec`] (what to run), [`channel`] (how the teacher's
//! words reach the robot), [`run`] (one seeded run, pure),
//! [`summary`] (aggregates and summary.json), [`table`] (the printed Table 2),
//! [`plots`] (the figures), [`runner`] (threads, progress bar and files),
//! [`voice_channel`] (the teacher's words spoken and recognized for real),
//! [`teacher_sweep`] (the experiment over a grid of the teacher's pace and delay).

pub mod channel;
pub mod overrides;
pub mod plots;
pub mod run;
pub mod runner;
pub mod spec;
pub mod speech_report;
pub mod summary;
pub mod table;
pub mod teacher_sweep;
pub mod voice_channel;

pub use runner::{run_experiment, ExperimentOutput};
pub use spec::{ExperimentSpec, TeachingMode};
