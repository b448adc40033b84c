#!/usr/bin/env python3
"""Checks the speech-recognition test corpora of this folder against the
vocabularies in server/vocab/.

For each language LANG (en, es, ko) the folder holds:

  LANG-non-command.txt  one everyday sentence a line, with no word of interest:
                        every line must yield no phrase of vocab/LANG.toml.
  LANG-embedded.txt     lines "MEANING | sentence": the sentence holds exactly
                        one phrase of the vocabulary, in carrier words, and the
                        interpreter must understand MEANING from it.

Lines that are empty or start with "#" are comments.

The phrase finder below mirrors the interpreter (server/src/interpret/):
normalize.rs (lower case, Latin accents folded, apostrophes removed, clause
punctuation splitting clauses, other punctuation separating words) and
matching.rs (whole words, left to right, the longest phrase at each word wins
and consumes its words, "alone" phrases only as a whole clause, a negation at
most 3 words before a positive qualifier in the same clause turns good or
excellent into bad and drops a goal; the interpreter keeps the last command and
the last qualifier). Korean is matched the same way, by whole words (the
vocabulary spells each phrase as separate words, "잘 했어"; no particles are
stripped).

On top of the interpreter's rules the corpus is held to stricter ones, so that
a recognizer that hears only the vocabulary's words cannot turn a sentence's
words into an unintended phrase:
  - phrases marked "alone" ("para", "alto") are looked for everywhere, not only
    as a whole clause;
  - in Korean, a word that begins with a phrase's (last) word ("좋아해",
    "도착했어", "왼쪽으로") counts as that phrase;
  - in an embedded line, no negation word may stand outside the phrase.
It also checks counts (at least 220 and 120 lines), at least 8 embedded lines
per meaning, 3 to 12 words per non-command sentence, and that no two lines are
the same or nearly the same.

Prints every problem and a summary; exits 1 if there is any problem.
Usage: python3 check.py [LANG ...]
"""

import difflib
import sys
import tomllib
import unicodedata
from pathlib import Path

HERE = Path(__file__).resolve().parent
VOCAB_DIR = HERE.parent / "vocab"
LANGUAGES = ["en", "es", "ko"]

MEANINGS = [
    "forward", "backward", "left", "right", "stop",
    "good", "bad", "excellent", "terrible", "goal",
]
COMMANDS = {"forward", "backward", "left", "right", "stop"}
# Meanings a vocabulary may hold beyond those the corpora measure: "forget"
# ("forget that") has no embedded lines, and a non-command line must not hold
# it any more than another phrase.
VOCABULARY_MEANINGS = MEANINGS + ["forget"]

MIN_NON_COMMAND = 220
MIN_EMBEDDED = 120
MIN_PER_MEANING = 8
MIN_WORDS, MAX_WORDS = 3, 12
NEAR_DUPLICATE_RATIO = 0.85
# matching.rs: NEGATION_MAX_GAP_WORDS
NEGATION_MAX_GAP_WORDS = 3

# ---------------------------------------------------------------- normalize.rs

APOSTROPHES = set("'\u2019\u2018\u02bc`\u00b4")

CLAUSE_BREAKS = set(",.;:!?¡¿\u037e\u060c\u061f\u06d4\u0964\u0965\u2026"
                    "\u203c\u203d\u2047\u2048\u2049\u3001\u3002\uff01\uff0c"
                    "\uff0e\uff1a\uff1b\uff1f\uff61\uff64")

ASCII_PUNCTUATION = set('!"#$%&\'()*+,-./:;<=>?@[\\]^_`{|}~')
OTHER_SEPARATORS = set("«»·¦§¶¨\u200b\u2060\ufeff\u3003")
SEPARATOR_RANGES = [
    (0x2010, 0x2027), (0x2030, 0x205E), (0x3008, 0x3011), (0x3014, 0x301F),
    (0xFF02, 0xFF0F), (0xFF1C, 0xFF20), (0xFF3B, 0xFF40), (0xFF5B, 0xFF65),
]

# Letters of Latin-1 and Latin Extended-A that normalize.rs folds but that
# have no canonical decomposition.
NON_DECOMPOSING_FOLDS = {"ø": "o", "ł": "l", "đ": "d", "ħ": "h", "ŧ": "t", "ŀ": "l"}


def is_word_separator(c):
    if c in ASCII_PUNCTUATION or c in OTHER_SEPARATORS:
        return True
    code = ord(c)
    return any(lo <= code <= hi for lo, hi in SEPARATOR_RANGES)


def is_combining_accent(c):
    return 0x0300 <= ord(c) <= 0x036F


def fold_latin_diacritic(c):
    """The base letter of an accented letter of Latin-1 Supplement or Latin
    Extended-A; any other character (Hangul included) as it is."""
    if c in NON_DECOMPOSING_FOLDS:
        return NON_DECOMPOSING_FOLDS[c]
    if 0x00C0 <= ord(c) <= 0x017F:
        base = "".join(
            d for d in unicodedata.normalize("NFD", c) if not unicodedata.combining(d)
        )
        if len(base) == 1 and base.isascii() and base.isalpha():
            return base
    return c


def split_clauses(text):
    """`text` normalized into clauses, each a list of words."""
    clauses, clause, word = [], [], []

    def end_word():
        if word:
            clause.append("".join(word))
            word.clear()

    def end_clause():
        if clause:
            clauses.append(list(clause))
            clause.clear()

    for c in text.lower():
        if c in APOSTROPHES:
            continue
        if c in CLAUSE_BREAKS:
            end_word()
            end_clause()
        elif c.isspace() or is_word_separator(c):
            end_word()
        elif is_combining_accent(c) and word and word[-1].isascii() and word[-1].isalpha():
            pass  # a decomposed accent on a Latin letter
        else:
            word.append(fold_latin_diacritic(c))
    end_word()
    end_clause()
    return clauses


def normalize(text):
    return " ".join(w for clause in split_clauses(text) for w in clause)


# ------------------------------------------------------------- vocabulary.rs


class Vocabulary:
    def __init__(self, path):
        with open(path, "rb") as f:
            data = tomllib.load(f)
        self.language = data["language"]
        self.negations = {normalize(n) for n in data.get("negations", [])}
        # tuple of words -> (meaning, alone, phrase as written)
        self.phrases = {}
        for entry in data["entry"]:
            meaning = entry["meaning"].strip()
            if meaning not in VOCABULARY_MEANINGS:
                raise ValueError(f"{path}: unknown meaning {meaning!r}")
            for phrase in entry["phrases"]:
                words = tuple(normalize(phrase).split())
                earlier = self.phrases.get(words)
                if earlier and earlier[0] != meaning:
                    raise ValueError(f"{path}: {phrase!r} under two meanings")
                self.phrases[words] = (meaning, bool(entry.get("alone", False)), phrase)
        self.max_words = max(len(w) for w in self.phrases)

    def longest_phrase_at(self, clause, start, strict):
        """(number of words, words, meaning) of the longest phrase starting at
        word `start` of `clause`; `strict` ignores the "alone" restriction."""
        remaining = len(clause) - start
        for n in range(min(self.max_words, remaining), 0, -1):
            words = tuple(clause[start:start + n])
            found = self.phrases.get(words)
            if found is None:
                continue
            meaning, alone, _ = found
            whole_clause = start == 0 and n == len(clause)
            if alone and not whole_clause and not strict:
                continue
            return n, words, meaning
        return None


# --------------------------------------------------------------- matching.rs


class Found:
    def __init__(self, words, meaning, start, end, clause_idx, negated=False):
        self.words = words          # normalized words matched, joined by spaces
        self.meaning = meaning
        self.start, self.end = start, end
        self.clause_idx = clause_idx
        self.negated = negated

    def __repr__(self):
        neg = " (negated)" if self.negated else ""
        return f'"{self.words}" = {self.meaning}{neg}'


def negation_effect(meaning):
    if meaning in ("excellent", "good"):
        return "bad"
    if meaning == "goal":
        return "dropped"
    return None  # commands, bad, terrible, forget: never negated


def negation_before(vocab, clause, qualifier_start, previous):
    earliest = max(0, qualifier_start - (NEGATION_MAX_GAP_WORDS + 1))
    for idx in range(qualifier_start - 1, earliest - 1, -1):
        is_negation = clause[idx] in vocab.negations
        if previous is not None and idx < previous.end:
            ends_in_negation = is_negation and idx + 1 == previous.end
            is_qualifier = previous.meaning not in COMMANDS and previous.meaning != "forget"
            if ends_in_negation and is_qualifier:
                return previous.start, True
            return None
        if is_negation:
            return idx, False
    return None


def find_phrases(vocab, text, strict=False):
    """Every phrase found in `text`, in the order spoken, as matching.rs finds
    them (`strict`: "alone" phrases count anywhere)."""
    result = []
    for clause_idx, clause in enumerate(split_clauses(text)):
        placed = []
        i = 0
        while i < len(clause):
            hit = vocab.longest_phrase_at(clause, i, strict)
            if hit is None:
                i += 1
                continue
            n, words, meaning = hit
            start, end = i, i + n
            i = end
            found = Found(" ".join(words), meaning, start, end, clause_idx)
            effect = negation_effect(meaning)
            negation = None
            if effect is not None:
                negation = negation_before(vocab, clause, start, placed[-1] if placed else None)
            if negation is None:
                placed.append(found)
                continue
            neg_start, absorbs_previous = negation
            if absorbs_previous:
                placed.pop()
            if effect == "bad":
                placed.append(Found(" ".join(clause[neg_start:end]), "bad",
                                    neg_start, end, clause_idx, negated=True))
        result.extend(placed)
    return result


def understood(found):
    """The last command and the last qualifier, as interpretation.rs keeps them."""
    command = next((f.meaning for f in reversed(found) if f.meaning in COMMANDS), None)
    qualifier = next((f.meaning for f in reversed(found) if f.meaning not in COMMANDS), None)
    return command, qualifier


def korean_prefix_hits(vocab, text, skip=()):
    """Korean words that begin with a phrase's last word, the phrase's other
    words (if any) matching exactly before it: "좋아해", "도착했어". `skip` holds
    (clause, word index) pairs to leave out (the embedded phrase's own words)."""
    hits = []
    for clause_idx, clause in enumerate(split_clauses(text)):
        for start in range(len(clause)):
            best = None  # the longest phrase whose words begin there
            for words in vocab.phrases:
                n = len(words)
                span = [(clause_idx, k) for k in range(start, start + n)]
                if start + n > len(clause) or any(s in skip for s in span):
                    continue
                if list(clause[start:start + n - 1]) == list(words[:-1]) and \
                        clause[start + n - 1].startswith(words[-1]):
                    if best is None or (n, len(words[-1])) > (len(best), len(best[-1])):
                        best = words
            if best is not None:
                n = len(best)
                hits.append(" ".join(clause[start:start + n]) + f' (begins with "{" ".join(best)}")')
    return hits


# ------------------------------------------------------------------ checking


def read_lines(path):
    """(line number, text) of every non-comment line."""
    lines = []
    for number, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
        stripped = line.strip()
        if not stripped or stripped.startswith("#"):
            continue
        lines.append((number, stripped))
    return lines


def check_header(path, problems):
    first = path.read_text(encoding="utf-8").splitlines()[:1]
    if not first or not first[0].startswith("#") or "check.py" not in first[0]:
        problems.append(f"{path.name}:1: the file must start with a comment naming check.py")


def check_near_duplicates(name, items, problems, near):
    """`items`: (line number, normalized text)."""
    seen = {}
    for number, norm in items:
        if norm in seen:
            problems.append(f"{name}:{number}: same as line {seen[norm]}: {norm!r}")
        else:
            seen[norm] = number
    if not near:
        return
    uniq = [(seen[n], n) for n in seen]
    for a in range(len(uniq)):
        matcher = difflib.SequenceMatcher(None)
        matcher.set_seq2(uniq[a][1])  # the sequence SequenceMatcher caches
        for b in range(a + 1, len(uniq)):
            matcher.set_seq1(uniq[b][1])
            if matcher.real_quick_ratio() < NEAR_DUPLICATE_RATIO or \
                    matcher.quick_ratio() < NEAR_DUPLICATE_RATIO:
                continue
            if matcher.ratio() >= NEAR_DUPLICATE_RATIO:
                problems.append(f"{name}:{uniq[b][0]}: nearly the same as line "
                                f"{uniq[a][0]}: {uniq[b][1]!r} / {uniq[a][1]!r}")


def check_non_command(vocab, path, problems):
    name = path.name
    check_header(path, problems)
    lines = read_lines(path)
    items = []
    for number, text in lines:
        norm = normalize(text)
        items.append((number, norm))
        n_words = len(norm.split())
        if not MIN_WORDS <= n_words <= MAX_WORDS:
            problems.append(f"{name}:{number}: {n_words} words, not {MIN_WORDS} to {MAX_WORDS}: {text}")
        if "|" in text:
            problems.append(f"{name}:{number}: a '|' in a non-command line: {text}")
        found = find_phrases(vocab, text)
        strict = find_phrases(vocab, text, strict=True)
        if found:
            problems.append(f"{name}:{number}: phrases found: {found}: {text}")
        elif strict:
            problems.append(f"{name}:{number}: 'alone' phrases found inside the sentence: {strict}: {text}")
        if vocab.language == "ko":
            spans = {(f.clause_idx, k) for f in strict for k in range(f.start, f.end)}
            for hit in korean_prefix_hits(vocab, text, skip=spans):
                problems.append(f"{name}:{number}: a word begins with a phrase: {hit}: {text}")
    if len(lines) < MIN_NON_COMMAND:
        problems.append(f"{name}: {len(lines)} sentences, fewer than {MIN_NON_COMMAND}")
    check_near_duplicates(name, items, problems, near=True)
    return len(lines)


def check_embedded(vocab, path, problems):
    name = path.name
    check_header(path, problems)
    lines = read_lines(path)
    per_meaning = {m: 0 for m in MEANINGS}
    phrases_used = {m: set() for m in MEANINGS}
    items = []
    for number, line in lines:
        if line.count("|") != 1:
            problems.append(f"{name}:{number}: not 'MEANING | sentence': {line}")
            continue
        meaning, text = (part.strip() for part in line.split("|"))
        if meaning not in MEANINGS:
            problems.append(f"{name}:{number}: unknown meaning {meaning!r}")
            continue
        per_meaning[meaning] += 1
        norm = normalize(text)
        items.append((number, norm))
        n_words = len(norm.split())
        if not 1 <= n_words <= 14:
            problems.append(f"{name}:{number}: {n_words} words, not 1 to 14: {text}")

        found = find_phrases(vocab, text)
        strict = find_phrases(vocab, text, strict=True)
        where = f"{name}:{number}: {line}"
        if not found:
            problems.append(f"{where}: no phrase found")
            continue
        command, qualifier = understood(found)
        last = found[-1].meaning
        if last != meaning:
            problems.append(f"{where}: the last phrase found means {last}, not {meaning}: {found}")
        wanted = command if meaning in COMMANDS else qualifier
        if wanted != meaning:
            problems.append(f"{where}: understood {wanted}, not {meaning}: {found}")
        others = [f for f in found if f.meaning != meaning]
        if others:
            problems.append(f"{where}: phrases of another meaning found: {others}")
        if len(found) != 1:
            problems.append(f"{where}: {len(found)} phrases found, not exactly one: {found}")
        negated = [f for f in found if f.negated]
        if negated:
            problems.append(f"{where}: negated: {negated}")
        if [(f.words, f.meaning) for f in strict] != [(f.words, f.meaning) for f in found]:
            problems.append(f"{where}: with 'alone' phrases looked for everywhere: {strict}")
        phrases_used[meaning].update(f.words for f in found if f.meaning == meaning)

        # No negation word outside the phrase, even where it changes nothing.
        spans = {(f.clause_idx, k) for f in found for k in range(f.start, f.end)}
        for clause_idx, clause in enumerate(split_clauses(text)):
            for k, word in enumerate(clause):
                if word in vocab.negations and (clause_idx, k) not in spans:
                    problems.append(f"{where}: negation {word!r} outside the phrase")
        if vocab.language == "ko":
            for hit in korean_prefix_hits(vocab, text, skip=spans):
                problems.append(f"{where}: a carrier word begins with a phrase: {hit}")

    if len(lines) < MIN_EMBEDDED:
        problems.append(f"{name}: {len(lines)} lines, fewer than {MIN_EMBEDDED}")
    for meaning, count in per_meaning.items():
        if count < MIN_PER_MEANING:
            problems.append(f"{name}: meaning {meaning} has {count} lines, fewer than {MIN_PER_MEANING}")
    check_near_duplicates(name, items, problems, near=False)
    return len(lines), per_meaning, phrases_used


def main(argv):
    languages = argv[1:] or LANGUAGES
    all_problems = 0
    for lang in languages:
        problems = []
        vocab = Vocabulary(VOCAB_DIR / f"{lang}.toml")
        non_command_path = HERE / f"{lang}-non-command.txt"
        embedded_path = HERE / f"{lang}-embedded.txt"
        n_non = n_emb = 0
        per_meaning, used = {}, {}
        if non_command_path.exists():
            n_non = check_non_command(vocab, non_command_path, problems)
        else:
            problems.append(f"{non_command_path.name}: missing")
        if embedded_path.exists():
            n_emb, per_meaning, used = check_embedded(vocab, embedded_path, problems)
        else:
            problems.append(f"{embedded_path.name}: missing")
        for problem in problems:
            print(f"PROBLEM {problem}")
        coverage = " ".join(f"{m}={per_meaning.get(m, 0)}/{len(used.get(m, ()))}" for m in MEANINGS)
        status = "ok" if not problems else f"{len(problems)} problem(s)"
        print(f"{lang}: {n_non} non-command, {n_emb} embedded "
              f"(lines/distinct phrases per meaning: {coverage}): {status}")
        all_problems += len(problems)
    return 1 if all_problems else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
