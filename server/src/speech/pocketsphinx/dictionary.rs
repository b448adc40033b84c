//! The pronunciation dictionary (CMUdict format), read once by the engine:
//! which words PocketSphinx can recognize, how a phrase's word is spelled
//! there, and the small per-stream dictionary each decoder loads.
//!
//! Why a small dictionary per stream: loading the 134,723 words of Debian's
//! `cmudict-en-us.dict` takes about 0.2 s and 7 MB per decoder; a file with
//! only the grammar's words loads in about 15 ms. It also lets the grammar use
//! words of its own (the pause and noise words of [`super::grammar`]).

use std::collections::HashMap;
use std::fs::File;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

/// A pronunciation dictionary: each word with its pronunciations.
#[derive(Clone, Debug)]
pub(super) struct Dictionary {
    /// Base word (no `(2)` suffix) to its pronunciations (phones separated by
    /// spaces), in file order.
    pronunciations: HashMap<String, Vec<String>>,
}

/// The base word of a dictionary entry: `don't(2)` is an alternative
/// pronunciation of `don't`.
pub(super) fn base_word(entry: &str) -> &str {
    let alternative = entry
        .strip_suffix(')')
        .and_then(|stripped| stripped.rsplit_once('('))
        .filter(|(base, number)| {
            !base.is_empty() && !number.is_empty() && number.bytes().all(|b| b.is_ascii_digit())
        });
    match alternative {
        Some((base, _)) => base,
        None => entry,
    }
}

/// The words of a phrase as the grammar compares them: lower case, curly
/// apostrophes made straight, split at anything that is neither a letter, a
/// digit nor an apostrophe ("Well-done!" is `well`, `done`).
pub(super) fn phrase_words(phrase: &str) -> Vec<String> {
    phrase
        .to_lowercase()
        .replace(['\u{2019}', '\u{2018}'], "'")
        .split(|c: char| !(c.is_alphanumeric() || c == '\''))
        .map(|word| word.trim_matches('\''))
        .filter(|word| !word.is_empty())
        .map(str::to_owned)
        .collect()
}

impl Dictionary {
    /// Parses the text of a CMUdict-format file: one `word PH ON ES` a line,
    /// alternatives as `word(2) ...`; blank lines and `;;;` comments skipped.
    pub(super) fn parse(text: &str) -> Dictionary {
        let mut pronunciations: HashMap<String, Vec<String>> = HashMap::new();
        for line in text.lines() {
            let line = line.trim();
            if line.is_empty() || line.starts_with(";;;") {
                continue;
            }
            let mut fields = line.split_whitespace();
            let Some(entry) = fields.next() else { continue };
            let phones: Vec<&str> = fields.collect();
            if phones.is_empty() {
                continue;
            }
            pronunciations
                .entry(base_word(entry).to_owned())
                .or_default()
                .push(phones.join(" "));
        }
        Dictionary { pronunciations }
    }

    /// Reads and parses the dictionary at `path`.
    pub(super) fn load(path: &Path) -> std::io::Result<Dictionary> {
        let text = std::fs::read_to_string(path)?;
        Ok(Dictionary::parse(&text))
    }

    /// Whether the dictionary has no word at all.
    pub(super) fn is_empty(&self) -> bool {
        self.pronunciations.is_empty()
    }

    /// A plain word of the dictionary (letters only), the same one every
    /// time: the phrase of the grammar that checks a model loads.
    pub(super) fn probe_word(&self) -> Option<String> {
        self.pronunciations
            .keys()
            .filter(|word| word.bytes().all(|byte| byte.is_ascii_lowercase()))
            .min()
            .cloned()
    }

    /// Whether `word` is an entry, exactly as spelled.
    pub(super) fn contains(&self, word: &str) -> bool {
        self.pronunciations.contains_key(word)
    }

    /// How the dictionary spells `word` (one of [`phrase_words`]), if it knows
    /// it. Vocabulary files are compared without apostrophes ("dont",
    /// "thats"), so a word missing as written is tried with an apostrophe
    /// before its last one, two or three letters (`don't`, `that's`, `you're`,
    /// `they've`): the first spelling found wins.
    pub(super) fn spelling(&self, word: &str) -> Option<String> {
        if self.contains(word) {
            return Some(word.to_owned());
        }
        if word.contains('\'') {
            return None;
        }
        let n_chars = word.chars().count();
        (1..=3usize.min(n_chars.saturating_sub(1))).find_map(|n_suffix_chars| {
            let split_at = word
                .char_indices()
                .nth(n_chars - n_suffix_chars)
                .map(|(byte_idx, _)| byte_idx)?;
            let candidate = format!("{}'{}", &word[..split_at], &word[split_at..]);
            self.contains(&candidate).then_some(candidate)
        })
    }

    /// The dictionary lines of `words` (dictionary spellings), alternatives
    /// included, in the format PocketSphinx reads.
    pub(super) fn entries_of<'a>(&self, words: impl IntoIterator<Item = &'a str>) -> String {
        let mut text = String::new();
        for word in words {
            if let Some(pronunciations) = self.pronunciations.get(word) {
                push_entry_lines(&mut text, word, pronunciations);
            }
        }
        text
    }
}

/// Appends the dictionary lines of `word`, one a pronunciation (phones
/// separated by spaces): `word PH ON ES`, then `word(2) ...` and so on.
pub(super) fn push_entry_lines(text: &mut String, word: &str, pronunciations: &[String]) {
    for (pronunciation_idx, phones) in pronunciations.iter().enumerate() {
        if pronunciation_idx == 0 {
            text.push_str(&format!("{word} {phones}\n"));
        } else {
            text.push_str(&format!("{word}({}) {phones}\n", pronunciation_idx + 1));
        }
    }
}

/// A file the decoder reads (a dictionary, a language model) in the
/// temporary folder, deleted when dropped.
#[derive(Debug)]
pub(super) struct TemporaryModelFile {
    path: PathBuf,
}

impl TemporaryModelFile {
    /// Writes `text` to a new file of a unique name ending in `.{extension}`
    /// in the temporary folder (PocketSphinx tells a language model's format
    /// by its extension).
    pub(super) fn write(text: &str, extension: &str) -> std::io::Result<TemporaryModelFile> {
        static NEXT_FILE_IDX: AtomicU64 = AtomicU64::new(0);
        let dir = std::env::temp_dir();
        let mut attempt = 0;
        loop {
            let file_idx = NEXT_FILE_IDX.fetch_add(1, Ordering::Relaxed);
            let path = dir.join(format!(
                "teachbot-pocketsphinx-{}-{file_idx}.{extension}",
                std::process::id()
            ));
            // `create_new` never reuses a file another process left behind.
            match File::create_new(&path) {
                Ok(mut file) => {
                    // From here on the guard deletes the file, even if writing fails.
                    let guard = TemporaryModelFile { path };
                    file.write_all(text.as_bytes())?;
                    file.flush()?;
                    return Ok(guard);
                }
                Err(error) if error.kind() == std::io::ErrorKind::AlreadyExists && attempt < 8 => {
                    attempt += 1;
                }
                Err(error) => return Err(error),
            }
        }
    }

    /// Where the file is.
    pub(super) fn path(&self) -> &Path {
        &self.path
    }
}

impl Drop for TemporaryModelFile {
    fn drop(&mut self) {
        // Best effort: a file left behind is a few hundred bytes in /tmp.
        let _ = std::fs::remove_file(&self.path);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn alternative_pronunciations_belong_to_their_base_word() {
        assert_eq!(base_word("don't(2)"), "don't");
        assert_eq!(base_word("a(12)"), "a");
        assert_eq!(base_word("left"), "left");
        // Not an alternative: nothing before the parenthesis, or no number in it.
        assert_eq!(base_word("(2)"), "(2)");
        assert_eq!(base_word("x()"), "x()");
        assert_eq!(base_word("x(a)"), "x(a)");
    }

    #[test]
    fn parses_words_alternatives_and_skips_comments_and_blank_lines() {
        let dictionary = Dictionary::parse(
            ";;; a comment\n\nleft L EH F T\ndon't D OW N T\ndon't(2) D OW N\nbroken\n",
        );
        assert_eq!(dictionary.probe_word().as_deref(), Some("left"));
        assert!(dictionary.contains("don't"));
        assert!(!dictionary.contains("don't(2)"));
        assert!(!dictionary.contains("broken"));
        assert_eq!(
            dictionary.entries_of(["don't", "missing", "left"]),
            "don't D OW N T\ndon't(2) D OW N\nleft L EH F T\n"
        );
    }

    #[test]
    fn phrase_words_are_lower_case_and_split_at_punctuation_but_keep_apostrophes() {
        assert_eq!(
            phrase_words("Well-done, that's IT!"),
            ["well", "done", "that's", "it"]
        );
        assert_eq!(phrase_words("  'quoted'  "), ["quoted"]);
        assert!(phrase_words("¡!").is_empty());
    }

    #[test]
    fn a_word_without_its_apostrophe_finds_the_spelling_with_it() {
        let dictionary = Dictionary::parse(
            "don't D OW N T\nthat's DH AE T S\nyou're Y UH R\nthey've DH EY V\nwell W EH L\nwe'll W IY L\n",
        );
        assert_eq!(dictionary.spelling("dont").as_deref(), Some("don't"));
        assert_eq!(dictionary.spelling("thats").as_deref(), Some("that's"));
        assert_eq!(dictionary.spelling("youre").as_deref(), Some("you're"));
        assert_eq!(dictionary.spelling("theyve").as_deref(), Some("they've"));
        // A word spelled as written wins over an apostrophe spelling.
        assert_eq!(dictionary.spelling("well").as_deref(), Some("well"));
        assert_eq!(dictionary.spelling("flibbertigibbet"), None);
        assert_eq!(dictionary.spelling("d"), None);
    }

    #[test]
    fn a_temporary_model_file_holds_the_text_and_is_deleted_when_dropped() {
        let file = TemporaryModelFile::write("left L EH F T\n", "dict").expect("write to temp dir");
        let path = file.path().to_owned();
        assert_eq!(path.extension().and_then(|e| e.to_str()), Some("dict"));
        assert_eq!(
            std::fs::read_to_string(&path).expect("read back"),
            "left L EH F T\n"
        );
        drop(file);
        assert!(!path.exists());
    }
}
