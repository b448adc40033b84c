//! teachbot: teach a simulated robot a navigation task by voice.
//!
//! Implements "Teaching a Robot to Perform Tasks with Voice Commands":
//! continuous states built incrementally from laser scans, continuous actions
//! blended from the two best discrete actions, a modified SARSA(lambda), and a
//! teacher whose words become initial traces, action commands and rewards.
//!
//! Layout, in the order a newcomer should read it:
//! - [`sim`]: walls, the Pioneer robot, its laser and sonar, one control step.
//! - [`learn`]: states, Q-values, the blended action (Eq. 5) and the SARSA(lambda) update (Eqs. 6-9).
//! - [`teacher`]: a simulated teacher that plans a route and speaks commands and qualifiers.
//! - [`episode`]: one episode of trace, learning or evaluation, tying sim, learner and teacher.
//! - [`worlds`]: world files (TOML plus an optional Player/Stage bitmap) and the built-in tasks t1-t4.
//! - [`experiment`]: the headless runner that reproduces Table 2 and Figures 2 and 3.
//! - [`interpret`]: the teacher's words (Table 1, per-language vocabulary files) into teaching events.
//! - [`speech`]: streaming speech recognizers (Vosk, PocketSphinx; each a cargo feature, on by default) behind one trait.
//! - [`store`]: SQLite persistence of sessions, states, Q-values, episodes, steps and utterances.
//! - [`service`]: the axum server: sessions, REST, live WebSocket.
//! - [`fuzz_entry`]: the fuzz targets' entry points, one per kind of untrusted input.
//!
//! Invariant: `sim`, `learn`, `interpret`, `teacher` and `episode` are pure and
//! deterministic for a given seed; files, threads and the terminal live in
//! `worlds` and `experiment`; sockets and SQL in `service` and `store`.

pub mod episode;
pub mod experiment;
pub mod fuzz_entry;
pub mod interpret;
pub mod learn;
pub mod service;
pub mod sim;
pub mod speech;
pub mod store;
pub mod teacher;
pub mod worlds;
