//! The teacher's words, buttons and qualifiers: interpreted in the session's
//! phase, applied to the running episode, stored, and told to the watchers.

use crate::episode::apply_teaching;
use crate::interpret::{
    interpret, interpret_heard, CommandWord, Interpretation, InterpretationKind, Phase,
};
use crate::learn::{Action, FeedbackTiming, TeachingEvent};
use crate::service::error::ApiError;
use crate::service::wire::{GuessWire, InterpretationWire};
use crate::store::UtteranceRow;

use super::super::effect::{Broadcast, Effects, Outcome, Outside, Write};
use super::super::{HeardUtterance, UtteranceSource};
use super::{refuse_while_storage_fails, rfc3339_at, SessionCore};

/// Seconds from the onset of a short spoken word to its arrival, in the
/// frame of the learner's delay distribution (median 0.9 s from the moment
/// judged to the word's arrival): about 0.3 s to say "bad" or "left". A
/// spoken word is placed by its onset plus this, so the recognizer's own
/// latency (endpointing, decoding) does not make it later.
const SPOKEN_WORD_S: f64 = 0.3;

impl SessionCore {
    /// A transcript of the teacher's words; for speech, `heard` carries the
    /// words as recognized and how sure they must be to be applied.
    pub(crate) fn utterance(
        &mut self,
        text: String,
        source: UtteranceSource,
        heard: Option<HeardUtterance>,
        outside: &Outside,
    ) -> Outcome<InterpretationWire> {
        let interpretation = match &heard {
            Some(heard) => interpret_heard(
                &self.vocabulary,
                &text,
                &heard.words,
                self.phase(),
                heard.min_confidence,
            ),
            None => interpret(&self.vocabulary, &text, self.phase()),
        };
        let onset_ago_s = heard.as_ref().and_then(|heard| heard.onset_ago_s);
        self.apply_interpretation(text, interpretation, source, onset_ago_s, outside)
    }

    /// An action command given directly (a button, not words); `None` is stop.
    pub(crate) fn command(
        &mut self,
        action: Option<Action>,
        source: UtteranceSource,
        outside: &Outside,
    ) -> Outcome<InterpretationWire> {
        let phase = self.phase();
        let word = action.map_or("stop", Action::name).to_string();
        let event = match action {
            Some(action) => TeachingEvent::Command {
                action,
                qualifier: None,
            },
            None => TeachingEvent::Stop,
        };
        let interpretation = Interpretation {
            kind: InterpretationKind::Command,
            words: vec![word.clone()],
            action: Some(action.map_or(CommandWord::Stop, CommandWord::Action)),
            qualifier: None,
            reward: None,
            events: if matches!(phase, Phase::Idle) {
                Vec::new()
            } else {
                vec![event]
            },
            guess: None,
        };
        self.apply_interpretation(word, interpretation, source, None, outside)
    }

    /// A qualifier word given directly; a word that is not one is refused.
    pub(crate) fn qualifier(
        &mut self,
        word: String,
        source: UtteranceSource,
        outside: &Outside,
    ) -> Outcome<InterpretationWire> {
        let interpretation = interpret(&self.vocabulary, &word, self.phase());
        if interpretation.kind != InterpretationKind::Qualifier {
            let refused = ApiError::bad_request(
                "not_a_qualifier",
                format!(
                    "{word:?} is not a qualifier in language {:?}",
                    self.vocabulary.language()
                ),
            );
            return Effects::default().reply(Err(refused));
        }
        self.apply_interpretation(word, interpretation, source, None, outside)
    }

    /// Applies an interpretation's events to the running episode, stores the
    /// utterance and tells the watchers; a "stop" among them ends the episode.
    fn apply_interpretation(
        &mut self,
        text: String,
        interpretation: Interpretation,
        source: UtteranceSource,
        onset_ago_s: Option<f64>,
        outside: &Outside,
    ) -> Outcome<InterpretationWire> {
        let mut effects = Effects::default();
        // Nothing is applied that could not be stored with it.
        if let Err(refused) = refuse_while_storage_fails(outside) {
            return effects.reply(Err(refused));
        }
        self.metrics.count_utterance(source);
        let mut applied = false;
        let mut ends_episode = false;
        let episode_number = self.running.as_ref().map(|r| r.number);
        let step_idx = self.running.as_ref().map(|r| i64::from(r.episode.step_idx));
        if let Some(running) = self.running.as_mut() {
            for event in &interpretation.events {
                // The credit rule places the moment a word is about from when
                // it was heard: a typed word or a button now, a spoken word
                // at its onset in the audio, mapped onto the episode's clock.
                let timing = FeedbackTiming::Heard {
                    heard_at_s: heard_at_on_episode_clock(
                        running.episode.clock_s(),
                        running.speed,
                        onset_ago_s,
                    ),
                };
                let outcome =
                    apply_teaching(&mut self.learner, &mut running.episode, event, timing);
                if let Some(row) = running.pending_row.as_mut() {
                    row.user_reward += outcome.reward_applied;
                }
                if outcome.action_applied.is_some() {
                    running.waiting_for_first_command = false;
                    // A command takes effect at once, not at the next tick.
                    running.next_step_at = running.next_step_at.min(outside.now);
                }
                applied |= outcome.reward_applied != 0.0
                    || outcome.action_applied.is_some()
                    || outcome.ended_episode
                    || outcome.forgot;
                ends_episode |= outcome.ended_episode;
            }
        }
        let wire = InterpretationWire {
            text: text.clone(),
            kind: kind_name(&interpretation.kind).to_string(),
            words: interpretation.words.clone(),
            reward: interpretation.reward,
            action: interpretation.action.map(|word| word.name().to_string()),
            qualifier: interpretation.qualifier.map(|q| q.name().to_string()),
            applied,
            episode: episode_number,
            guess: interpretation.guess.as_ref().map(|guess| GuessWire {
                kind: kind_name(&guess.kind).to_string(),
                action: guess.action.map(|word| word.name().to_string()),
                qualifier: guess.qualifier.map(|q| q.name().to_string()),
                confidence: guess.confidence,
            }),
        };
        effects.write(Write::Utterance(UtteranceRow {
            session_id: self.row.id.clone(),
            episode_number,
            step_idx,
            text,
            source: source.name().to_string(),
            kind: wire.kind.clone(),
            words_json: serde_json::to_string(&wire.words).unwrap_or_else(|_| "[]".into()),
            action: wire.action.clone(),
            reward: wire.reward,
            created_at: rfc3339_at(outside),
        }));
        effects.broadcast(Broadcast::Interpretation(wire.clone()));
        if ends_episode {
            if let Err(error) = self.end_episode(None, outside, &mut effects) {
                return effects.reply(Err(error));
            }
        }
        effects.reply(Ok(wire))
    }
}

/// When a word was heard, seconds on the episode's clock `now_s`: now, or for
/// a spoken word its onset `onset_ago_s` wall seconds ago (the episode's clock
/// runs `speed` times the wall's; 0 is as fast as it can, where the word is
/// placed now) plus [`SPOKEN_WORD_S`], never later than now.
pub(super) fn heard_at_on_episode_clock(now_s: f64, speed: f64, onset_ago_s: Option<f64>) -> f64 {
    match onset_ago_s {
        Some(ago_s) if speed > 0.0 => (now_s - ago_s * speed + SPOKEN_WORD_S * speed).min(now_s),
        _ => now_s,
    }
}

fn kind_name(kind: &InterpretationKind) -> &'static str {
    match kind {
        InterpretationKind::Command => "command",
        InterpretationKind::Qualifier => "qualifier",
        InterpretationKind::Forget => "forget",
        InterpretationKind::Unknown => "unknown",
        InterpretationKind::Uncertain => "uncertain",
    }
}
