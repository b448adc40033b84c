//! Spanish on PocketSphinx's English acoustic model: pronunciations made by
//! rule from the spelling, written in the model's phones, and the background
//! model of free Spanish that the command grammar is compared with.
//!
//! Why rules rather than a dictionary: no Spanish pronunciation dictionary or
//! Spanish PocketSphinx model is in the package registries, and Spanish
//! spelling says how a word sounds almost letter by letter. So every word of
//! any vocabulary file gets a pronunciation, with nothing to install. Each
//! Spanish sound is written as the nearest English phone: the five vowels as
//! AA EH IY OW UW, the tapped and trilled r as R, j and soft g as HH. A `c`
//! before e or i and a `z` are `TH` in Spain and `S` in the Americas; such a
//! word gets both pronunciations.
//!
//! The background model is a unigram language model over the 5000 most
//! frequent Spanish words (`server/lexicon/es-words.txt`, from wordfreq),
//! pronounced by the same rules.

use super::dictionary::push_entry_lines;

/// The most frequent Spanish words with their frequencies per billion words
/// (made by `server/lexicon/make-es-words.py`).
const SPANISH_WORDS: &str = include_str!("../../../lexicon/es-words.txt");

/// One letter of a word as the rules see it: a vowel (with whether it carries
/// a written accent) or a consonant letter.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Letter {
    Vowel { vowel: char, accented: bool },
    Consonant(char),
}

/// The letters of `word` (lower case), or `None` if it has a character that
/// is not a Spanish letter.
fn letters_of(word: &str) -> Option<Vec<Letter>> {
    word.chars()
        .map(|c| match c {
            'a' | 'e' | 'i' | 'o' | 'u' => Some(Letter::Vowel {
                vowel: c,
                accented: false,
            }),
            'á' => Some(Letter::Vowel {
                vowel: 'a',
                accented: true,
            }),
            'é' => Some(Letter::Vowel {
                vowel: 'e',
                accented: true,
            }),
            'í' => Some(Letter::Vowel {
                vowel: 'i',
                accented: true,
            }),
            'ó' => Some(Letter::Vowel {
                vowel: 'o',
                accented: true,
            }),
            'ú' => Some(Letter::Vowel {
                vowel: 'u',
                accented: true,
            }),
            // The diaeresis says the u is sounded after a g ("pingüino"):
            // kept apart from u, which is silent there.
            'ü' => Some(Letter::Vowel {
                vowel: 'ü',
                accented: false,
            }),
            'b' | 'c' | 'd' | 'f' | 'g' | 'h' | 'j' | 'k' | 'l' | 'm' | 'n' | 'ñ' | 'p' | 'q'
            | 'r' | 's' | 't' | 'v' | 'w' | 'x' | 'y' | 'z' => Some(Letter::Consonant(c)),
            _ => None,
        })
        .collect()
}

/// A sound of the word before vowels are joined into diphthongs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Sound {
    /// A vowel: a e i o u (or ü), and whether it is stressed in writing
    /// (which keeps an i or u from gliding).
    Vowel { vowel: char, accented: bool },
    /// A consonant phone of the acoustic model.
    Phone(&'static str),
}

/// How a `c` before e or i and a `z` sound.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Accent {
    /// Spain: `TH`.
    Castilian,
    /// The Americas: `S`.
    American,
}

/// Whether letter `idx` is a vowel e or i (which softens c and g).
fn is_front_vowel(letters: &[Letter], idx: usize) -> bool {
    matches!(
        letters.get(idx),
        Some(Letter::Vowel {
            vowel: 'e' | 'i',
            ..
        })
    )
}

/// Whether letter `idx` is a vowel.
fn is_vowel(letters: &[Letter], idx: usize) -> bool {
    matches!(letters.get(idx), Some(Letter::Vowel { .. }))
}

/// The word's sounds: consonant letters to phones, vowels kept as vowels.
fn sounds_of(letters: &[Letter], accent: Accent) -> Vec<Sound> {
    let soft_c = match accent {
        Accent::Castilian => "TH",
        Accent::American => "S",
    };
    let mut sounds = Vec::new();
    let mut idx = 0;
    while idx < letters.len() {
        let letter = letters[idx];
        let next = letters.get(idx + 1).copied();
        idx += 1;
        let consonant = match letter {
            Letter::Vowel { vowel, accented } => {
                sounds.push(Sound::Vowel { vowel, accented });
                continue;
            }
            Letter::Consonant(consonant) => consonant,
        };
        match consonant {
            'c' if next == Some(Letter::Consonant('h')) => {
                sounds.push(Sound::Phone("CH"));
                idx += 1;
            }
            'c' if is_front_vowel(letters, idx) => sounds.push(Sound::Phone(soft_c)),
            'c' | 'k' => sounds.push(Sound::Phone("K")),
            // "qu" and "gu" before e or i: the u is silent.
            'q' => {
                sounds.push(Sound::Phone("K"));
                if matches!(next, Some(Letter::Vowel { vowel: 'u', .. })) {
                    idx += 1;
                }
            }
            'g' if is_front_vowel(letters, idx) => sounds.push(Sound::Phone("HH")),
            'g' => {
                sounds.push(Sound::Phone("G"));
                if word_has_silent_u(letters, idx) {
                    idx += 1;
                }
            }
            'j' => sounds.push(Sound::Phone("HH")),
            // h is silent.
            'h' => {}
            'l' if next == Some(Letter::Consonant('l')) => {
                sounds.push(Sound::Phone("Y"));
                idx += 1;
            }
            'l' => sounds.push(Sound::Phone("L")),
            'ñ' => {
                sounds.push(Sound::Phone("N"));
                sounds.push(Sound::Phone("Y"));
            }
            'r' if next == Some(Letter::Consonant('r')) => {
                sounds.push(Sound::Phone("R"));
                idx += 1;
            }
            'r' => sounds.push(Sound::Phone("R")),
            'b' | 'v' => sounds.push(Sound::Phone("B")),
            'd' => sounds.push(Sound::Phone("D")),
            'f' => sounds.push(Sound::Phone("F")),
            'm' => sounds.push(Sound::Phone("M")),
            // n before a velar sounds as in "sing".
            'n' if matches!(
                next,
                Some(Letter::Consonant('g' | 'k' | 'q' | 'j')) | Some(Letter::Consonant('c'))
            ) && !is_front_vowel(letters, idx + 1) =>
            {
                sounds.push(Sound::Phone("NG"))
            }
            'n' => sounds.push(Sound::Phone("N")),
            'p' => sounds.push(Sound::Phone("P")),
            's' => sounds.push(Sound::Phone("S")),
            't' => sounds.push(Sound::Phone("T")),
            'w' => sounds.push(Sound::Phone("W")),
            'x' => {
                sounds.push(Sound::Phone("K"));
                sounds.push(Sound::Phone("S"));
            }
            'z' => sounds.push(Sound::Phone(soft_c)),
            // y is a vowel i at the end of a word or alone ("hoy", "y"),
            // a consonant before a vowel ("yo", "ayer").
            'y' if is_vowel(letters, idx) => sounds.push(Sound::Phone("Y")),
            'y' => sounds.push(Sound::Vowel {
                vowel: 'i',
                accented: false,
            }),
            _ => {}
        }
    }
    sounds
}

/// Whether the u after a g (at `u_idx`) is silent: "gue", "gui" (a "güe"
/// keeps its u, a different letter here).
fn word_has_silent_u(letters: &[Letter], u_idx: usize) -> bool {
    matches!(letters.get(u_idx), Some(Letter::Vowel { vowel: 'u', .. }))
        && is_front_vowel(letters, u_idx + 1)
}

/// The phone of a vowel said as the nucleus of a syllable.
fn vowel_phone(vowel: char) -> &'static str {
    match vowel {
        'a' => "AA",
        'e' => "EH",
        'i' => "IY",
        'o' => "OW",
        _ => "UW",
    }
}

/// Phones from sounds, joining vowels: an unstressed i or u before another
/// vowel glides (Y, W: "bien", "bueno"); an unstressed i or u after a, e or o
/// closes a diphthong (AY EY OY, AW: "hay", "seis", "hoy", "auto").
fn phones_of(sounds: &[Sound]) -> Vec<&'static str> {
    let mut phones: Vec<&'static str> = Vec::new();
    for (idx, sound) in sounds.iter().enumerate() {
        let (vowel, accented) = match *sound {
            Sound::Phone(phone) => {
                phones.push(phone);
                continue;
            }
            Sound::Vowel { vowel, accented } => (vowel, accented),
        };
        let next_is_vowel = matches!(sounds.get(idx + 1), Some(Sound::Vowel { .. }));
        let previous_vowel = match idx.checked_sub(1).map(|previous| sounds[previous]) {
            Some(Sound::Vowel { vowel, .. }) => Some(vowel),
            _ => None,
        };
        let weak = matches!(vowel, 'i' | 'u' | 'ü') && !accented;
        if weak && next_is_vowel {
            phones.push(if vowel == 'i' { "Y" } else { "W" });
            continue;
        }
        if weak {
            let diphthong = match (previous_vowel, vowel) {
                (Some('a'), 'i') => Some("AY"),
                (Some('e'), 'i') => Some("EY"),
                (Some('o'), 'i') => Some("OY"),
                (Some('a'), 'u') => Some("AW"),
                _ => None,
            };
            if let Some(diphthong) = diphthong {
                phones.pop();
                phones.push(diphthong);
                continue;
            }
        }
        phones.push(vowel_phone(vowel));
    }
    phones
}

/// The pronunciations of a Spanish `word` (lower case) in the phones of the
/// English acoustic model: one, or two when Spain and the Americas say it
/// differently. `None` when the word has a character that is not a Spanish
/// letter, or no sound at all ("h").
pub(super) fn spanish_pronunciations(word: &str) -> Option<Vec<String>> {
    let letters = letters_of(word)?;
    let mut pronunciations: Vec<String> = Vec::new();
    for accent in [Accent::American, Accent::Castilian] {
        let phones = phones_of(&sounds_of(&letters, accent));
        if phones.is_empty() {
            return None;
        }
        let pronunciation = phones.join(" ");
        if !pronunciations.contains(&pronunciation) {
            pronunciations.push(pronunciation);
        }
    }
    Some(pronunciations)
}

/// The dictionary lines (CMUdict format) of `words`, each with its
/// pronunciations; words without one are left out.
pub(super) fn spanish_dictionary_text<'a>(words: impl IntoIterator<Item = &'a str>) -> String {
    let mut text = String::new();
    for word in words {
        if let Some(pronunciations) = spanish_pronunciations(word) {
            push_entry_lines(&mut text, word, &pronunciations);
        }
    }
    text
}

/// The background words with their frequencies per billion, in file order.
pub(super) fn background_words() -> impl Iterator<Item = (&'static str, u64)> {
    SPANISH_WORDS
        .lines()
        .filter(|line| !line.starts_with('#') && !line.trim().is_empty())
        .filter_map(|line| {
            let (word, frequency) = line.split_once(' ')?;
            Some((word, frequency.trim().parse().ok()?))
        })
}

/// A unigram language model in ARPA format over `words` and their
/// frequencies: each word's probability is its share of the total. The
/// sentence end gets the probability of an average word of the first
/// hundred, so that utterances end where the audio does.
pub(super) fn unigram_language_model(words: &[(&str, u64)]) -> String {
    let total: u64 = words.iter().map(|(_, frequency)| frequency).sum();
    let total = total.max(1) as f64;
    let sentence_end_log10 = (0.01f64).log10();
    let mut text = String::new();
    text.push_str("\\data\\\n");
    text.push_str(&format!("ngram 1={}\n\n\\1-grams:\n", words.len() + 2));
    text.push_str("-99.0000 <s>\n");
    text.push_str(&format!("{sentence_end_log10:.4} </s>\n"));
    for (word, frequency) in words {
        let log10_probability = ((*frequency).max(1) as f64 / total).log10();
        text.push_str(&format!("{log10_probability:.4} {word}\n"));
    }
    text.push_str("\n\\end\\\n");
    text
}

#[cfg(test)]
mod tests {
    use super::*;

    fn first(word: &str) -> String {
        spanish_pronunciations(word).expect("a Spanish word")[0].clone()
    }

    #[test]
    fn vowels_and_plain_consonants() {
        assert_eq!(first("meta"), "M EH T AA");
        assert_eq!(first("mal"), "M AA L");
        assert_eq!(first("fin"), "F IY N");
        assert_eq!(first("bravo"), "B R AA B OW");
    }

    #[test]
    fn c_and_z_sound_two_ways_and_both_are_given() {
        assert_eq!(
            spanish_pronunciations("izquierda").expect("word"),
            ["IY S K Y EH R D AA", "IY TH K Y EH R D AA"]
        );
        assert_eq!(
            spanish_pronunciations("hacia").expect("word"),
            ["AA S Y AA", "AA TH Y AA"]
        );
        // No c before e or i, no z: one pronunciation.
        assert_eq!(spanish_pronunciations("derecha").expect("word").len(), 1);
    }

    #[test]
    fn digraphs_and_silent_letters() {
        assert_eq!(first("derecha"), "D EH R EH CH AA");
        assert_eq!(first("llegaste"), "Y EH G AA S T EH");
        assert_eq!(first("quieto"), "K Y EH T OW");
        assert_eq!(first("sigue"), "S IY G EH");
        assert_eq!(first("hasta"), "AA S T AA");
        assert_eq!(first("atrás"), "AA T R AA S");
        assert_eq!(first("muévete"), "M W EH B EH T EH");
        assert_eq!(first("gira"), "HH IY R AA");
        assert_eq!(first("objetivo"), "OW B HH EH T IY B OW");
        assert_eq!(first("pésimo"), "P EH S IY M OW");
        assert_eq!(first("señal"), "S EH N Y AA L");
        assert_eq!(first("tengo"), "T EH NG G OW");
        assert_eq!(first("pingüino"), "P IY NG G W IY N OW");
    }

    #[test]
    fn glides_and_diphthongs() {
        assert_eq!(first("bien"), "B Y EH N");
        assert_eq!(first("bueno"), "B W EH N OW");
        assert_eq!(first("hay"), "AY");
        assert_eq!(first("hoy"), "OY");
        assert_eq!(first("seis"), "S EY S");
        assert_eq!(first("auto"), "AW T OW");
        // A written accent keeps the vowels apart.
        assert_eq!(first("día"), "D IY AA");
        assert_eq!(first("ahí"), "AA IY");
        assert_eq!(first("y"), "IY");
        assert_eq!(first("yo"), "Y OW");
    }

    #[test]
    fn the_words_of_olvida_eso_and_deshaz_eso_are_pronounced_by_the_rules() {
        // The vocabulary stores "olvídalo" without its accent; the rules
        // do not mark stress, so both spell the same sounds.
        assert_eq!(first("olvida"), "OW L B IY D AA");
        assert_eq!(first("olvidalo"), "OW L B IY D AA L OW");
        assert_eq!(first("olvídalo"), "OW L B IY D AA L OW");
        assert_eq!(first("eso"), "EH S OW");
        // The h of "deshaz" is silent, not an English "sh"; z is TH or S.
        assert_eq!(
            spanish_pronunciations("deshaz").expect("word"),
            ["D EH S AA S", "D EH S AA TH"]
        );
    }

    #[test]
    fn words_with_other_characters_have_no_pronunciation() {
        assert_eq!(spanish_pronunciations("r2d2"), None);
        assert_eq!(spanish_pronunciations("façade"), None);
        assert_eq!(spanish_pronunciations("h"), None);
        assert_eq!(spanish_pronunciations(""), None);
    }

    #[test]
    fn the_background_words_are_read_and_pronounceable() {
        let words: Vec<(&str, u64)> = background_words().collect();
        assert_eq!(words.len(), 5000);
        assert_eq!(words[0].0, "de");
        let unpronounceable: Vec<&str> = words
            .iter()
            .map(|(word, _)| *word)
            .filter(|word| spanish_pronunciations(word).is_none())
            .collect();
        assert!(unpronounceable.is_empty(), "{unpronounceable:?}");
    }

    #[test]
    fn the_unigram_model_lists_every_word_with_its_share() {
        let model = unigram_language_model(&[("de", 3), ("la", 1)]);
        assert!(model.starts_with("\\data\\\nngram 1=4\n"));
        assert!(model.contains("\n-0.1249 de\n"), "{model}");
        assert!(model.contains("\n-0.6021 la\n"), "{model}");
        assert!(model.ends_with("\\end\\\n"));
    }
}
