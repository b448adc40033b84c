//! The incrementally built set of states: each a prototype laser scan. A scan
//! similar enough to a stored state is that state; otherwise it becomes a new one.

use super::similarity::{dot, gaussian_similarity, unit_centred};

/// Which state representation and similarity the store uses (Section 4.2).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum StateRepresentation {
    /// The raw readings, compared by Pearson's correlation (Eq. 4). The paper's choice.
    Pearson {
        /// A scan whose best correlation reaches this is that state.
        threshold: f64,
        /// Pearson's r ignores scale: a wall seen at 0.4 m and the same wall at
        /// 3 m are scaled copies (range = d / cos(angle)) and correlate at 1.
        /// A scan therefore only matches a state whose nearest reading is
        /// within this ratio of its own (0.3: within 30%), so the robot can tell
        /// "about to touch" from "far away". `None` is the paper's plain Eq. 4.
        nearest_reading_tolerance: Option<f32>,
    },
    /// Per-beam mean and standard deviation, compared by a Gaussian (Eq. 3).
    Gaussian {
        /// A scan whose best similarity reaches this is that state.
        threshold: f64,
        /// Floor on each beam's standard deviation, metres, so a fresh state
        /// (one scan, zero spread) still accepts nearby scans.
        min_sigma_m: f32,
    },
}

impl Default for StateRepresentation {
    fn default() -> Self {
        StateRepresentation::Pearson {
            threshold: 0.7,
            nearest_reading_tolerance: Some(0.3),
        }
    }
}

/// Index of a stored state.
pub type StateId = usize;

/// The outcome of matching a scan against the store.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StateMatch {
    /// The state the scan belongs to, or `None` when it matched nothing and
    /// the store was not allowed to grow (evaluation).
    pub state: Option<StateId>,
    /// The scan created this state just now.
    pub is_new: bool,
    /// Similarity to the best stored state (before any insertion); 0 for an empty store.
    pub similarity: f64,
    /// The most similar state stored before this scan (for a new state: the
    /// one it was nearest to; `None` for an empty store).
    pub nearest: Option<StateId>,
}

/// One state as saved to disk: its prototype and, for Gaussian states, the
/// running statistics (for Pearson states `mean` is the prototype and
/// `sq_dev` zeros).
#[derive(Clone, Debug, PartialEq)]
pub struct StoredState {
    /// The first scan of the state.
    pub prototype: Vec<f32>,
    /// Per-beam running mean.
    pub mean: Vec<f32>,
    /// Per-beam running sum of squared deviations.
    pub sq_dev: Vec<f32>,
    /// Scans merged into the state.
    pub count: u32,
}

/// A saved state whose readings do not fit the store.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
#[error("a stored state has {got} readings where {expected} were expected")]
pub struct WrongBeamCount {
    /// Readings per scan of the store.
    pub expected: usize,
    /// Readings in the saved state.
    pub got: usize,
}

/// Every stored state. Storage is flat (one row of `n_beams` per state) so the
/// match loop runs over contiguous memory.
#[derive(Clone, Debug)]
pub struct StateStore {
    representation: StateRepresentation,
    n_beams: usize,
    /// The first scan of each state, as the teacher and the page see it.
    prototypes: Vec<f32>,
    /// Pearson: each prototype centred and scaled to unit length.
    unit_prototypes: Vec<f32>,
    /// Gaussian: running per-beam mean.
    means: Vec<f32>,
    /// Gaussian: running per-beam sum of squared deviations (Welford's M2).
    sq_devs: Vec<f32>,
    /// Gaussian: scans merged into each state.
    counts: Vec<u32>,
    /// The smallest reading of each prototype.
    nearest_readings: Vec<f32>,
    scratch: Vec<f32>,
}

/// Two stores are equal when they hold the same states; the scratch buffer
/// is working memory, not content.
impl PartialEq for StateStore {
    fn eq(&self, other: &StateStore) -> bool {
        self.representation == other.representation
            && self.n_beams == other.n_beams
            && self.prototypes == other.prototypes
            && self.unit_prototypes == other.unit_prototypes
            && self.means == other.means
            && self.sq_devs == other.sq_devs
            && self.counts == other.counts
            && self.nearest_readings == other.nearest_readings
    }
}

impl StateStore {
    /// An empty store for scans of `n_beams` readings.
    pub fn new(representation: StateRepresentation, n_beams: usize) -> StateStore {
        StateStore {
            representation,
            n_beams,
            prototypes: Vec::new(),
            unit_prototypes: Vec::new(),
            means: Vec::new(),
            sq_devs: Vec::new(),
            counts: Vec::new(),
            nearest_readings: Vec::new(),
            scratch: vec![0.0; n_beams],
        }
    }

    /// How many states are stored.
    pub fn len(&self) -> usize {
        self.prototypes.len() / self.n_beams.max(1)
    }

    /// Whether no state is stored yet.
    pub fn is_empty(&self) -> bool {
        self.prototypes.is_empty()
    }

    /// Readings per scan.
    pub fn n_beams(&self) -> usize {
        self.n_beams
    }

    /// The representation in use.
    pub fn representation(&self) -> StateRepresentation {
        self.representation
    }

    /// How many scans `state` has merged. A Gaussian state's statistics
    /// change exactly when it grows (`absorb`); a Pearson state's prototype
    /// never changes, so this and the Q-values tell whether a stored state is
    /// out of date.
    pub fn count(&self, state: StateId) -> u32 {
        self.counts[state]
    }

    /// The prototype scan of `state`.
    pub fn prototype(&self, state: StateId) -> &[f32] {
        &self.prototypes[state * self.n_beams..(state + 1) * self.n_beams]
    }

    /// Everything stored about `state`, so it can be saved and restored exactly.
    pub fn export_state(&self, state: StateId) -> StoredState {
        let range = state * self.n_beams..(state + 1) * self.n_beams;
        StoredState {
            prototype: self.prototypes[range.clone()].to_vec(),
            mean: self.means[range.clone()].to_vec(),
            sq_dev: self.sq_devs[range].to_vec(),
            count: self.counts[state],
        }
    }

    /// Appends a state saved by [`StateStore::export_state`], Gaussian
    /// statistics included; returns its id. Refuses readings of the wrong length.
    pub fn restore_state(&mut self, stored: &StoredState) -> Result<StateId, WrongBeamCount> {
        let n = self.n_beams;
        for len in [
            stored.prototype.len(),
            stored.mean.len(),
            stored.sq_dev.len(),
        ] {
            if len != n {
                return Err(WrongBeamCount {
                    expected: n,
                    got: len,
                });
            }
        }
        let state = self.insert(&stored.prototype);
        self.means[state * n..(state + 1) * n].copy_from_slice(&stored.mean);
        self.sq_devs[state * n..(state + 1) * n].copy_from_slice(&stored.sq_dev);
        self.counts[state] = stored.count.max(1);
        Ok(state)
    }

    /// The best-matching state and its similarity, without changing the store.
    pub fn best_match(&mut self, readings: &[f32]) -> Option<(StateId, f64)> {
        self.best_match_gated(readings, true)
    }

    /// `best_match`, with the nearest-reading gate of Pearson states applied
    /// or not (`use_gate`).
    fn best_match_gated(&mut self, readings: &[f32], use_gate: bool) -> Option<(StateId, f64)> {
        debug_assert_eq!(readings.len(), self.n_beams);
        let n = self.n_beams;
        let mut best: Option<(StateId, f64)> = None;
        match self.representation {
            StateRepresentation::Pearson {
                nearest_reading_tolerance,
                ..
            } => {
                unit_centred(readings, &mut self.scratch);
                let nearest = nearest_reading(readings);
                for (state, row) in self.unit_prototypes.chunks_exact(n).enumerate() {
                    if let (true, Some(tolerance)) = (use_gate, nearest_reading_tolerance) {
                        let ratio = nearest.max(1e-3) / self.nearest_readings[state].max(1e-3);
                        if ratio > 1.0 + tolerance || ratio < 1.0 / (1.0 + tolerance) {
                            continue;
                        }
                    }
                    let r = dot(row, &self.scratch);
                    if best.is_none_or(|(_, b)| r > b) {
                        best = Some((state, r));
                    }
                }
            }
            StateRepresentation::Gaussian { min_sigma_m, .. } => {
                for state in 0..self.len() {
                    let mean = &self.means[state * n..(state + 1) * n];
                    let count = self.counts[state].max(1) as f32;
                    for (beam, sigma) in self.scratch.iter_mut().enumerate() {
                        let variance = self.sq_devs[state * n + beam] / count;
                        *sigma = variance.sqrt().max(min_sigma_m);
                    }
                    let s = gaussian_similarity(readings, mean, &self.scratch);
                    if best.is_none_or(|(_, b)| s > b) {
                        best = Some((state, s));
                    }
                }
            }
        }
        best
    }

    fn threshold(&self) -> f64 {
        match self.representation {
            StateRepresentation::Pearson { threshold, .. } => threshold,
            StateRepresentation::Gaussian { threshold, .. } => threshold,
        }
    }

    fn insert(&mut self, readings: &[f32]) -> StateId {
        let state = self.len();
        self.prototypes.extend_from_slice(readings);
        let start = self.unit_prototypes.len();
        self.unit_prototypes.resize(start + self.n_beams, 0.0);
        unit_centred(readings, &mut self.unit_prototypes[start..]);
        self.means.extend_from_slice(readings);
        self.sq_devs.resize(self.sq_devs.len() + self.n_beams, 0.0);
        self.counts.push(1);
        self.nearest_readings.push(nearest_reading(readings));
        state
    }

    /// Gaussian states learn their mean and spread from the scans they accept
    /// (Welford's update); Pearson prototypes stay as first seen, so a state
    /// never drifts away from what its Q-values were learned for.
    fn absorb(&mut self, state: StateId, readings: &[f32]) {
        if let StateRepresentation::Gaussian { .. } = self.representation {
            let n = self.n_beams;
            self.counts[state] += 1;
            let count = self.counts[state] as f32;
            for (beam, &x) in readings.iter().enumerate() {
                let idx = state * n + beam;
                let delta = x - self.means[idx];
                self.means[idx] += delta / count;
                self.sq_devs[idx] += delta * (x - self.means[idx]);
            }
        }
    }

    /// Matches a scan, storing it as a new state when nothing is similar enough.
    pub fn match_or_insert(&mut self, readings: &[f32]) -> StateMatch {
        let best = self.best_match(readings);
        let similarity = best.map_or(0.0, |(_, s)| s);
        match best {
            Some((state, s)) if s >= self.threshold() => {
                self.absorb(state, readings);
                StateMatch {
                    state: Some(state),
                    is_new: false,
                    similarity: s,
                    nearest: Some(state),
                }
            }
            _ => StateMatch {
                state: Some(self.insert(readings)),
                is_new: true,
                similarity,
                nearest: best.map(|(id, _)| id),
            },
        }
    }

    /// Matches a scan to its most similar state without growing or changing
    /// the store (evaluation): a policy that may not learn acts in a new place
    /// as it would in the most alike place it knows, rather than at random.
    /// `state` is `None` only for an empty store.
    pub fn lookup(&mut self, readings: &[f32]) -> StateMatch {
        // When nothing passes the nearest-reading gate, take the best by shape alone.
        let best = self
            .best_match_gated(readings, true)
            .or_else(|| self.best_match_gated(readings, false));
        let similarity = best.map_or(0.0, |(_, s)| s);
        StateMatch {
            state: best.map(|(id, _)| id),
            is_new: false,
            similarity,
            nearest: best.map(|(id, _)| id),
        }
    }
}

/// The smallest reading of a scan: how near the nearest obstacle is.
fn nearest_reading(readings: &[f32]) -> f32 {
    readings.iter().copied().fold(f32::INFINITY, f32::min)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn similar_scans_share_a_state_and_different_ones_do_not() {
        let mut store = StateStore::new(
            StateRepresentation::Pearson {
                threshold: 0.9,
                nearest_reading_tolerance: None,
            },
            4,
        );
        let first = store.match_or_insert(&[1.0, 2.0, 3.0, 4.0]);
        assert_eq!((first.state, first.is_new), (Some(0), true));
        // A scaled copy correlates perfectly: the same state.
        let again = store.match_or_insert(&[2.0, 4.0, 6.0, 8.0]);
        assert_eq!((again.state, again.is_new), (Some(0), false));
        assert!((again.similarity - 1.0).abs() < 1e-6);
        // A reversed scan correlates at -1: a new state.
        let other = store.match_or_insert(&[4.0, 3.0, 2.0, 1.0]);
        assert_eq!((other.state, other.is_new), (Some(1), true));
        assert_eq!(store.len(), 2);
        assert_eq!(store.prototype(1), &[4.0, 3.0, 2.0, 1.0]);
    }

    #[test]
    fn lookup_never_grows_the_store() {
        let mut store = StateStore::new(
            StateRepresentation::Pearson {
                threshold: 0.9,
                nearest_reading_tolerance: None,
            },
            4,
        );
        store.match_or_insert(&[1.0, 2.0, 3.0, 4.0]);
        store.match_or_insert(&[1.0, 3.0, 2.0, 4.0]);
        // Correlations with the reversed scan: -1 with state 0, -4/5 = -0.8 with state 1
        // (deviations -1.5 0.5 -0.5 1.5 against 1.5 0.5 -0.5 -1.5).
        let unknown = store.lookup(&[4.0, 3.0, 2.0, 1.0]);
        assert_eq!(unknown.state, Some(1));
        assert!(
            (unknown.similarity + 0.8).abs() < 1e-6,
            "{}",
            unknown.similarity
        );
        assert_eq!(store.len(), 2);
        assert_eq!(
            StateStore::new(StateRepresentation::default(), 4)
                .lookup(&[1.0; 4])
                .state,
            None
        );
    }

    #[test]
    fn gaussian_states_widen_with_the_scans_they_accept() {
        let repr = StateRepresentation::Gaussian {
            threshold: 0.6,
            min_sigma_m: 0.5,
        };
        let mut store = StateStore::new(repr, 2);
        store.match_or_insert(&[1.0, 1.0]);
        // 0.5 m off on one beam: (exp(-0.5) + 1) / 2 = 0.80 >= 0.6, same state.
        let near = store.match_or_insert(&[1.5, 1.0]);
        assert_eq!(near.state, Some(0));
        assert!((near.similarity - 0.803265).abs() < 1e-5);
        // 3 m off on both beams: a new state.
        assert!(store.match_or_insert(&[4.0, 4.0]).is_new);
    }

    #[test]
    fn an_exported_state_restores_to_an_identical_store() {
        let representation = StateRepresentation::Gaussian {
            threshold: 0.5,
            min_sigma_m: 0.05,
        };
        let mut store = StateStore::new(representation, 4);
        store.match_or_insert(&[1.0, 2.0, 3.0, 4.0]);
        store.match_or_insert(&[1.02, 2.01, 2.98, 4.0]);
        store.match_or_insert(&[5.0, 0.5, 0.5, 5.0]);
        let mut restored = StateStore::new(representation, 4);
        for state in 0..store.len() {
            restored
                .restore_state(&store.export_state(state))
                .expect("same beam count");
        }
        assert_eq!(restored, store);
        let short = StoredState {
            prototype: vec![1.0],
            mean: vec![1.0],
            sq_dev: vec![0.0],
            count: 1,
        };
        assert_eq!(
            restored.restore_state(&short),
            Err(WrongBeamCount {
                expected: 4,
                got: 1
            })
        );
    }
}
