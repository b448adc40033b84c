// Words for what the server did with what the teacher said, and the
// vocabulary's phrase for a meaning. Pure: no page, no DOM.

/** The first phrase of `meaning` in `vocabulary`, or null. */
export function phraseFor(vocabulary, meaning) {
  if (!vocabulary) return null;
  const entry = vocabulary.entries.find((e) => e.meaning === meaning);
  return entry ? entry.phrases[0] : null;
}

/** One line for the heard list from an `interpretation` message. */
export function describeInterpretation(i) {
  // Words of interest heard too faintly are not applied: say what was
  // guessed and ask again, rather than act on a mishearing.
  if (i.kind === 'uncertain') {
    const guess = i.guess || {};
    const meant = guess.action || guess.qualifier || (guess.kind === 'forget' ? 'forget' : (i.words || []).join(' '));
    return `heard “${meant}”? not applied, say it again`;
  }
  // "forget that" undoes the last word; with nothing to undo (and no
  // command after it) nothing happens, and the list says so.
  if (i.kind === 'forget') {
    const did = i.action ? `forget, then ${i.action}` : 'forget the last word';
    const nothing = i.action ? ' (not applied)' : ' (nothing to forget)';
    return `“${i.text}” → ${did}${i.applied ? '' : nothing}`;
  }
  const what = [];
  if (i.qualifier) what.push(`${i.qualifier}${i.reward != null ? ` ${i.reward > 0 ? '+' : ''}${i.reward}` : ''}`);
  if (i.action) what.push(i.action);
  const did = what.length ? what.join(', ') : 'not understood';
  return `“${i.text}” → ${did}${i.applied ? '' : ' (not applied)'}`;
}

/** Words for how an episode ended, for people and screen readers. */
export function describeEpisodeEnd(summary) {
  const reasons = {
    reached_goal: 'reached the goal',
    collided: 'hit a wall',
    step_limit: 'ran out of steps',
    stopped: 'was stopped',
    teacher_lost: 'ended: the teacher went quiet',
    interrupted: 'was interrupted',
  };
  const reason = reasons[summary.end_reason] || summary.end_reason || summary.status;
  return `Episode ${summary.number} (${summary.mode}) ${reason} after ${summary.steps} steps.`;
}
