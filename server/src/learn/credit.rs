//! Credit for late feedback: which of the robot's recent decisions a
//! teacher's word is about.
//!
//! A person sees the robot do something, decides, speaks, and the recognizer
//! decodes: the word reaches the learner 0.5 to 1.6 s after the moment it
//! judges, when the robot may be two decisions further on. The paper adds
//! the word's reward to the step it arrives on (Eq. 10). TAMER's credit
//! assignment (Knox and Stone, "Interactively shaping agents via human
//! reinforcement", K-CAP 2009) instead spreads it over the decisions of a
//! window before its arrival, each weighted by the probability that the
//! teacher's delay put the judged moment inside that decision:
//!
//!   c_i = P(t_heard - end_i <= D < t_heard - start_i)
//!
//! for a delay D drawn from the teacher's delay distribution, the weights
//! normalised to sum to 1 over the window.
//!
//! Invariant: pure functions of times in seconds on the episode's clock.

/// How long a teacher's word takes to reach the learner after the moment it
/// is about: log-normal, truncated to `[0, max_s]`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DelayDistribution {
    /// The median delay, seconds. Default 0.9 s: a person's reaction and
    /// decision (about 0.6 s to the onset of speech) plus saying a short word
    /// and decoding it (about 0.3 s); TAMER's users' reaction times to a key
    /// press peak between 0.2 and 0.8 s, and speaking takes longer.
    pub median_s: f64,
    /// The standard deviation of the delay's logarithm. Default 0.35: 5 to
    /// 95% of delays fall within 0.50 and 1.60 s around the 0.9 s median.
    pub log_sigma: f64,
    /// The longest delay credited, seconds. Default 2.5 s: past the 99.9th
    /// percentile (2.7 sigma above a 0.9 s median is 2.3 s); a word later than
    /// that is about something the learner no longer keeps.
    pub max_s: f64,
}

impl Default for DelayDistribution {
    fn default() -> Self {
        DelayDistribution {
            median_s: 0.9,
            log_sigma: 0.35,
            max_s: 2.5,
        }
    }
}

/// How the learner credits a teacher's reward.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum CreditRule {
    /// To the decision running when the word arrives, as the paper's Eq. 10
    /// does.
    OnArrival,
    /// Over the recent decisions, weighted by the teacher's delay
    /// distribution (TAMER).
    DelayWindow(DelayDistribution),
}

impl Default for CreditRule {
    fn default() -> Self {
        CreditRule::DelayWindow(DelayDistribution::default())
    }
}

/// When a teaching event happened, as far as its source knows.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum FeedbackTiming {
    /// The source knows the moment the word is about (an ideal simulated
    /// teacher that judges and speaks in the same instant): all of its credit
    /// goes to the decision running then.
    About {
        /// The moment judged, seconds on the episode's clock.
        moment_s: f64,
    },
    /// The word was heard at this time; the moment it is about is uncertain
    /// and lies earlier by the teacher's delay.
    Heard {
        /// Seconds on the episode's clock, in the frame of the delay
        /// distribution: when the word reached the learner.
        heard_at_s: f64,
    },
}

/// The error function, by Abramowitz and Stegun's formula 7.1.26 (absolute
/// error under 1.5e-7, plenty for credit weights).
fn erf(x: f64) -> f64 {
    let sign = if x < 0.0 { -1.0 } else { 1.0 };
    let x = x.abs();
    let t = 1.0 / (1.0 + 0.327_591_1 * x);
    let poly = t
        * (0.254_829_592
            + t * (-0.284_496_736
                + t * (1.421_413_741 + t * (-1.453_152_027 + t * 1.061_405_429))));
    sign * (1.0 - poly * (-x * x).exp())
}

/// P(D <= delay_s) for the delay distribution before its truncation.
pub fn delay_cdf(distribution: &DelayDistribution, delay_s: f64) -> f64 {
    if delay_s <= 0.0 {
        return 0.0;
    }
    let z = (delay_s / distribution.median_s).ln() / distribution.log_sigma;
    0.5 * (1.0 + erf(z / std::f64::consts::SQRT_2))
}

/// TAMER's credit of one decision, before normalisation: the probability
/// that a word heard at `heard_at_s` is about a moment within
/// `[start_s, end_s)`, i.e. that its delay lies within
/// `(heard_at_s - end_s, heard_at_s - start_s]`, the delays clipped to
/// `[0, max_s]`.
pub fn decision_credit_tamer(
    distribution: &DelayDistribution,
    heard_at_s: f64,
    start_s: f64,
    end_s: f64,
) -> f64 {
    let longest = (heard_at_s - start_s).clamp(0.0, distribution.max_s);
    let shortest = (heard_at_s - end_s).clamp(0.0, distribution.max_s);
    (delay_cdf(distribution, longest) - delay_cdf(distribution, shortest)).max(0.0)
}

/// The share of a reward each decision gets. `decisions` are the recent
/// decisions' `(start_s, end_s)` in order, the last one still running; the
/// shares sum to 1. When no decision lies within reach of the rule, the
/// whole reward goes to the running one.
pub fn credit_shares(
    rule: &CreditRule,
    timing: FeedbackTiming,
    decisions: &[(f64, f64)],
) -> Vec<f64> {
    let mut shares = vec![0.0; decisions.len()];
    let Some(last) = decisions.len().checked_sub(1) else {
        return shares;
    };
    match (rule, timing) {
        (CreditRule::OnArrival, _) => shares[last] = 1.0,
        (_, FeedbackTiming::About { moment_s }) => {
            // The decision running at the moment: the last one started by then.
            let idx = decisions
                .iter()
                .rposition(|&(start_s, _)| start_s <= moment_s)
                .unwrap_or(0);
            shares[idx] = 1.0;
        }
        (CreditRule::DelayWindow(distribution), FeedbackTiming::Heard { heard_at_s }) => {
            for (share, &(start_s, end_s)) in shares.iter_mut().zip(decisions) {
                *share = decision_credit_tamer(distribution, heard_at_s, start_s, end_s);
            }
            let total: f64 = shares.iter().sum();
            if total > 1e-9 {
                shares.iter_mut().for_each(|share| *share /= total);
            } else {
                // Nothing within reach: the running decision, whose end is
                // the word's arrival, is the nearest to its moment.
                shares.iter_mut().for_each(|share| *share = 0.0);
                shares[last] = 1.0;
            }
        }
    }
    shares
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_default_delay_has_its_median_and_its_5_to_95_percent_range() {
        let distribution = DelayDistribution::default();
        assert!((delay_cdf(&distribution, 0.9) - 0.5).abs() < 1e-6);
        assert!((delay_cdf(&distribution, 0.5) - 0.05).abs() < 0.01);
        assert!((delay_cdf(&distribution, 1.6) - 0.95).abs() < 0.01);
        assert_eq!(delay_cdf(&distribution, 0.0), 0.0);
    }

    #[test]
    fn erf_matches_known_values() {
        // erf(0.5) = 0.5204999, erf(1) = 0.8427008, erf(-1) = -0.8427008.
        assert!((erf(0.5) - 0.520_499_9).abs() < 1e-6);
        assert!((erf(1.0) - 0.842_700_8).abs() < 1e-6);
        assert!((erf(-1.0) + 0.842_700_8).abs() < 1e-6);
    }

    #[test]
    fn a_word_heard_late_is_credited_to_the_decision_of_its_moment() {
        // Decisions: [0, 1), [1, 1.5), [1.5, 2.5) (still running). A word
        // heard at 2.0 s is about 0.5-1.6 s earlier: 0.4 to 1.5 s, mostly in
        // the second decision, barely in the running one.
        let decisions = [(0.0, 1.0), (1.0, 1.5), (1.5, 2.0)];
        let rule = CreditRule::default();
        let shares = credit_shares(&rule, FeedbackTiming::Heard { heard_at_s: 2.0 }, &decisions);
        assert!((shares.iter().sum::<f64>() - 1.0).abs() < 1e-9);
        // P(D in (0.5, 1.0]) = cdf(1.0) - cdf(0.5) and so on, by hand:
        let d = DelayDistribution::default();
        let raw = [
            delay_cdf(&d, 2.0) - delay_cdf(&d, 1.0),
            delay_cdf(&d, 1.0) - delay_cdf(&d, 0.5),
            delay_cdf(&d, 0.5),
        ];
        let total: f64 = raw.iter().sum();
        for (share, raw) in shares.iter().zip(raw) {
            assert!((share - raw / total).abs() < 1e-9, "{shares:?}");
        }
        assert!(shares[1] > shares[0] && shares[0] > shares[2], "{shares:?}");
        // On arrival, the paper's rule: all to the running decision.
        let arrival = credit_shares(
            &CreditRule::OnArrival,
            FeedbackTiming::Heard { heard_at_s: 2.0 },
            &decisions,
        );
        assert_eq!(arrival, vec![0.0, 0.0, 1.0]);
        // A known moment: the decision running then.
        let known = credit_shares(&rule, FeedbackTiming::About { moment_s: 1.2 }, &decisions);
        assert_eq!(known, vec![0.0, 1.0, 0.0]);
    }

    #[test]
    fn a_word_with_no_decision_in_reach_goes_to_the_running_one() {
        let decisions = [(10.0, 11.0), (11.0, 12.0)];
        let shares = credit_shares(
            &CreditRule::default(),
            FeedbackTiming::Heard { heard_at_s: 20.0 },
            &decisions,
        );
        assert_eq!(shares, vec![0.0, 1.0]);
        let none = credit_shares(
            &CreditRule::default(),
            FeedbackTiming::Heard { heard_at_s: 1.0 },
            &[],
        );
        assert!(none.is_empty());
    }
}
