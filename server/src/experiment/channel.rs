//! How the simulated teacher's words reach the robot. The teacher decides
//! what to say ([`crate::teacher`]); a channel turns that into what the robot
//! hears: the same (the default, whose mistakes come from the teacher's own
//! dice), or what a real recognizer made of the words spoken aloud
//! ([`super::voice_channel`]). This is also the seam where late or wrong
//! human feedback (TAMER, COACH) can be modelled without touching the runs.
//!
//! Invariant: a channel is owned by one run; its tally covers that run only.

use rand::RngCore;
use serde::Serialize;

use crate::interpret::{CommandWord, Meaning, Phase};
use crate::learn::TeachingEvent;

/// What the robot heard of one utterance, compared with what was meant.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct RecognitionTally {
    /// Utterances spoken.
    pub utterances: u32,
    /// Heard with exactly the meaning said.
    pub understood: u32,
    /// Heard as something else.
    pub misheard: u32,
    /// Heard as nothing of interest.
    pub missed: u32,
    /// Of the utterances, those whose words were said inside a carrier
    /// sentence ("okay, now left") rather than alone.
    pub in_sentences: u32,
    /// Of those, understood.
    pub in_sentences_understood: u32,
}

impl RecognitionTally {
    /// Counts one utterance; `in_sentence` when its words were said inside
    /// a carrier sentence.
    pub fn record(&mut self, said: &[Meaning], heard: &[Meaning], in_sentence: bool) {
        self.utterances += 1;
        if heard == said {
            self.understood += 1;
        } else if heard.is_empty() {
            self.missed += 1;
        } else {
            self.misheard += 1;
        }
        if in_sentence {
            self.in_sentences += 1;
            if heard == said {
                self.in_sentences_understood += 1;
            }
        }
    }

    /// Adds another tally.
    pub fn add(&mut self, other: &RecognitionTally) {
        self.utterances += other.utterances;
        self.understood += other.understood;
        self.misheard += other.misheard;
        self.missed += other.missed;
        self.in_sentences += other.in_sentences;
        self.in_sentences_understood += other.in_sentences_understood;
    }

    /// Share understood, or `None` before any utterance.
    pub fn accuracy(&self) -> Option<f64> {
        (self.utterances > 0).then(|| f64::from(self.understood) / f64::from(self.utterances))
    }

    /// Share understood of the utterances said alone, or `None` if none was.
    pub fn accuracy_alone(&self) -> Option<f64> {
        let alone = self.utterances - self.in_sentences;
        (alone > 0)
            .then(|| f64::from(self.understood - self.in_sentences_understood) / f64::from(alone))
    }

    /// Share understood of the utterances said inside a carrier sentence, or
    /// `None` if none was.
    pub fn accuracy_in_sentences(&self) -> Option<f64> {
        (self.in_sentences > 0)
            .then(|| f64::from(self.in_sentences_understood) / f64::from(self.in_sentences))
    }
}

/// The way from the teacher's mouth to the robot's episode.
pub trait TeacherChannel {
    /// What the robot hears when the teacher says `said` during `phase`
    /// (trace or learning): nothing, the same, or something else.
    fn hear(
        &mut self,
        said: &TeachingEvent,
        phase: Phase,
        rng: &mut dyn RngCore,
    ) -> Vec<TeachingEvent>;

    /// What was heard so far, for channels that can be wrong on their own.
    fn tally(&self) -> Option<RecognitionTally>;
}

/// Every word arrives as said; the teacher's own mistake rates are the only
/// errors.
#[derive(Clone, Copy, Debug, Default)]
pub struct PerfectChannel;

impl TeacherChannel for PerfectChannel {
    fn hear(
        &mut self,
        said: &TeachingEvent,
        _phase: Phase,
        _rng: &mut dyn RngCore,
    ) -> Vec<TeachingEvent> {
        vec![*said]
    }

    fn tally(&self) -> Option<RecognitionTally> {
        None
    }
}

/// The meanings an event carries, in speaking order (a qualifier before its
/// command: "bien, izquierda").
pub fn event_meanings(event: &TeachingEvent) -> Vec<Meaning> {
    match *event {
        TeachingEvent::Command { action, qualifier } => qualifier
            .map(Meaning::Qualifier)
            .into_iter()
            .chain([Meaning::Command(CommandWord::Action(action))])
            .collect(),
        TeachingEvent::Qualify { qualifier, .. } => vec![Meaning::Qualifier(qualifier)],
        TeachingEvent::Stop => vec![Meaning::Command(CommandWord::Stop)],
        // The simulated teacher never takes its words back.
        TeachingEvent::Forget => vec![Meaning::Forget],
    }
}

#[cfg(test)]
mod tests {
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    use super::*;
    use crate::learn::{Action, Qualifier};

    #[test]
    fn the_perfect_channel_passes_every_event_and_keeps_no_tally() {
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        let event = TeachingEvent::Stop;
        assert_eq!(
            PerfectChannel.hear(&event, Phase::Trace, &mut rng),
            vec![event]
        );
        assert_eq!(PerfectChannel.tally(), None);
    }

    #[test]
    fn meanings_put_the_qualifier_first() {
        let event = TeachingEvent::Command {
            action: Action::Left,
            qualifier: Some(Qualifier::Good),
        };
        assert_eq!(
            event_meanings(&event),
            vec![
                Meaning::Qualifier(Qualifier::Good),
                Meaning::Command(CommandWord::Action(Action::Left))
            ]
        );
        assert_eq!(
            event_meanings(&TeachingEvent::Qualify {
                qualifier: Qualifier::Bad,
                reward: -10.0
            }),
            vec![Meaning::Qualifier(Qualifier::Bad)]
        );
    }

    #[test]
    fn the_tally_counts_understood_misheard_and_missed() {
        let left = Meaning::Command(CommandWord::Action(Action::Left));
        let right = Meaning::Command(CommandWord::Action(Action::Right));
        let mut tally = RecognitionTally::default();
        tally.record(&[left], &[left], false);
        tally.record(&[left], &[right], true);
        tally.record(&[left], &[], false);
        tally.record(&[left], &[left], true);
        assert_eq!(
            tally,
            RecognitionTally {
                utterances: 4,
                understood: 2,
                misheard: 1,
                missed: 1,
                in_sentences: 2,
                in_sentences_understood: 1,
            }
        );
        assert_eq!(tally.accuracy(), Some(0.5));
        assert_eq!(tally.accuracy_alone(), Some(0.5));
        assert_eq!(tally.accuracy_in_sentences(), Some(0.5));
        tally.record(&[left], &[left], false);
        assert_eq!(tally.accuracy_alone(), Some(2.0 / 3.0));
        assert_eq!(RecognitionTally::default().accuracy(), None);
        assert_eq!(RecognitionTally::default().accuracy_alone(), None);
        assert_eq!(RecognitionTally::default().accuracy_in_sentences(), None);
        let mut sum = RecognitionTally::default();
        sum.add(&tally);
        sum.add(&tally);
        assert_eq!(sum.utterances, 10);
        assert_eq!(sum.in_sentences, 4);
    }
}
