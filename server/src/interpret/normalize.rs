//! How the interpreter reads text: the teacher's transcript and the phrases of a
//! vocabulary go through the same normalization, so they compare word by word.
//!
//! - Lower case, by Unicode's rules (`"GIRA"` is `"gira"`, `"İ"` is `"i"`).
//! - Latin diacritics removed: the accented letters of Latin-1 and Latin
//!   Extended-A fold to their base letter (`á` is `a`, `ü` is `u`), and so does a
//!   Latin letter followed by combining accents (decomposed text). `ñ` folds to
//!   `n` too: speech recognizers and keyboards both drop accents and tildes, and
//!   no two words of interest differ only by the tilde (a vocabulary whose
//!   phrases did would fail its duplicate check, so it cannot go unnoticed).
//!   Letters of other scripts are kept as they are, combining marks included.
//! - Apostrophes removed, joining the word (`"don't"` is `"dont"`).
//! - Clause punctuation (`, . ; : ! ? ¡ ¿ …`, their CJK and full-width forms,
//!   the Arabic comma and question mark, the Devanagari danda) ends a clause;
//!   other punctuation (quotes, brackets, dashes, slashes) separates words.
//! - Words are what whitespace separates; runs of whitespace count as one.
//!
//! Clauses matter to the matcher only: a phrase never spans two clauses, and a
//! negation never reaches across one ("no, bien" is not "no está bien").

/// `text` normalized into one line of words separated by single spaces, the
/// clause breaks dropped: `"¡Gira a la IZQUIERDA, por favor!"` is
/// `"gira a la izquierda por favor"`.
pub fn normalize(text: &str) -> String {
    split_clauses(text)
        .into_iter()
        .flatten()
        .collect::<Vec<String>>()
        .join(" ")
}

/// `text` normalized into clauses, each a list of words. Clauses without words
/// (two marks in a row, a leading mark) are left out.
pub(super) fn split_clauses(text: &str) -> Vec<Vec<String>> {
    let mut clauses: Vec<Vec<String>> = Vec::new();
    let mut clause: Vec<String> = Vec::new();
    let mut word = String::new();

    for c in text.to_lowercase().chars() {
        if is_apostrophe(c) {
            continue;
        }
        if is_clause_break(c) {
            end_word(&mut word, &mut clause);
            end_clause(&mut clause, &mut clauses);
        } else if c.is_whitespace() || is_word_separator(c) {
            end_word(&mut word, &mut clause);
        } else if is_combining_accent(c) && word.chars().last().is_some_and(is_latin_base) {
            // A decomposed accent on a Latin letter ("a" + U+0301): drop it, as
            // the precomposed "á" folds to "a".
        } else {
            word.push(fold_latin_diacritic(c));
        }
    }
    end_word(&mut word, &mut clause);
    end_clause(&mut clause, &mut clauses);
    clauses
}

fn end_word(word: &mut String, clause: &mut Vec<String>) {
    if !word.is_empty() {
        clause.push(std::mem::take(word));
    }
}

fn end_clause(clause: &mut Vec<String>, clauses: &mut Vec<Vec<String>>) {
    if !clause.is_empty() {
        clauses.push(std::mem::take(clause));
    }
}

/// Apostrophes and the marks typed in their place; removing them keeps a
/// contraction one word.
fn is_apostrophe(c: char) -> bool {
    matches!(
        c,
        '\'' | '\u{2019}' | '\u{2018}' | '\u{02BC}' | '`' | '\u{00B4}'
    )
}

/// Marks that end a clause or a sentence.
fn is_clause_break(c: char) -> bool {
    matches!(
        c,
        ',' | '.'
            | ';'
            | ':'
            | '!'
            | '?'
            | '¡'
            | '¿'
            | '\u{037E}' // Greek question mark
            | '\u{060C}' // Arabic comma
            | '\u{061F}' // Arabic question mark
            | '\u{06D4}' // Arabic full stop
            | '\u{0964}'..='\u{0965}' // Devanagari danda, double danda
            | '\u{2026}' // …
            | '\u{203C}'..='\u{203D}' // ‼ ‽
            | '\u{2047}'..='\u{2049}' // ⁇ ⁈ ⁉
            | '\u{3001}'..='\u{3002}' // 、 。
            | '\u{FF01}' // ！
            | '\u{FF0C}' // ，
            | '\u{FF0E}' // ．
            | '\u{FF1A}'..='\u{FF1B}' // ： ；
            | '\u{FF1F}' // ？
            | '\u{FF61}' // ｡
            | '\u{FF64}' // ､
    )
}

/// Punctuation that separates words without ending a clause: the rest of ASCII
/// punctuation, Latin-1 and general punctuation (quotes, dashes, bullets), CJK
/// brackets and their full-width forms. Symbols outside these (an emoji) are kept
/// as word characters, so a vocabulary may use them.
fn is_word_separator(c: char) -> bool {
    c.is_ascii_punctuation()
        || matches!(
            c,
            '«' | '»'
                | '·'
                | '¦'
                | '§'
                | '¶'
                | '¨'
                | '\u{200B}' // zero-width space
                | '\u{2060}' // word joiner
                | '\u{FEFF}' // byte-order mark
                | '\u{2010}'..='\u{2027}'
                | '\u{2030}'..='\u{205E}'
                | '\u{3003}' // ditto mark
                | '\u{3008}'..='\u{3011}'
                | '\u{3014}'..='\u{301F}'
                | '\u{FF02}'..='\u{FF0F}'
                | '\u{FF1C}'..='\u{FF20}'
                | '\u{FF3B}'..='\u{FF40}'
                | '\u{FF5B}'..='\u{FF65}'
        )
}

/// Combining diacritical marks (U+0300 to U+036F), the accents of decomposed
/// Latin text.
fn is_combining_accent(c: char) -> bool {
    ('\u{0300}'..='\u{036F}').contains(&c)
}

/// A letter that a combining accent may sit on and be removed from.
fn is_latin_base(c: char) -> bool {
    c.is_ascii_alphabetic()
}

/// The base letter of a lower-case accented Latin letter (Latin-1 Supplement
/// and Latin Extended-A), or `c` itself.
fn fold_latin_diacritic(c: char) -> char {
    match c {
        'à' | 'á' | 'â' | 'ã' | 'ä' | 'å' | 'ā' | 'ă' | 'ą' => 'a',
        'ç' | 'ć' | 'ĉ' | 'ċ' | 'č' => 'c',
        'ď' | 'đ' => 'd',
        'è' | 'é' | 'ê' | 'ë' | 'ē' | 'ĕ' | 'ė' | 'ę' | 'ě' => 'e',
        'ĝ' | 'ğ' | 'ġ' | 'ģ' => 'g',
        'ĥ' | 'ħ' => 'h',
        'ì' | 'í' | 'î' | 'ï' | 'ĩ' | 'ī' | 'ĭ' | 'į' => 'i',
        'ĵ' => 'j',
        'ķ' => 'k',
        'ĺ' | 'ļ' | 'ľ' | 'ŀ' | 'ł' => 'l',
        'ñ' | 'ń' | 'ņ' | 'ň' => 'n',
        'ò' | 'ó' | 'ô' | 'õ' | 'ö' | 'ø' | 'ō' | 'ŏ' | 'ő' => 'o',
        'ŕ' | 'ŗ' | 'ř' => 'r',
        'ś' | 'ŝ' | 'ş' | 'š' => 's',
        'ţ' | 'ť' | 'ŧ' => 't',
        'ù' | 'ú' | 'û' | 'ü' | 'ũ' | 'ū' | 'ŭ' | 'ů' | 'ű' | 'ų' => 'u',
        'ŵ' => 'w',
        'ý' | 'ÿ' | 'ŷ' => 'y',
        'ź' | 'ż' | 'ž' => 'z',
        other => other,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lowercases_and_drops_punctuation() {
        assert_eq!(
            normalize("¡Gira a la IZQUIERDA, por favor!"),
            "gira a la izquierda por favor"
        );
        assert_eq!(normalize("«Hacia» (adelante) -- ya"), "hacia adelante ya");
    }

    #[test]
    fn removes_spanish_accents_and_the_tilde() {
        assert_eq!(normalize("Hacia atrás"), "hacia atras");
        assert_eq!(normalize("ÁÉÍÓÚ Üñ"), "aeiou un");
        assert_eq!(
            normalize("Pésimo, magnífico, párate"),
            "pesimo magnifico parate"
        );
    }

    #[test]
    fn removes_decomposed_accents_from_latin_letters() {
        // "atrás" written as "a" + U+0301 (combining acute accent).
        assert_eq!(normalize("atra\u{0301}s"), "atras");
    }

    #[test]
    fn collapses_runs_of_whitespace_of_any_kind() {
        assert_eq!(
            normalize("  muy\t\tbien \n ya\u{3000}está  "),
            "muy bien ya esta"
        );
    }

    #[test]
    fn removing_an_apostrophe_keeps_a_contraction_one_word() {
        assert_eq!(normalize("Don't stop, that’s it"), "dont stop thats it");
    }

    #[test]
    fn keeps_letters_and_marks_of_other_scripts() {
        assert_eq!(normalize("앞으로 가!"), "앞으로 가");
        // Devanagari vowel signs are combining marks and must survive.
        assert_eq!(normalize("नमस्ते। आगे"), "नमस्ते आगे");
        assert_eq!(normalize("Ελα ΕΔΩ"), "ελα εδω");
    }

    #[test]
    fn clause_punctuation_splits_clauses_and_nothing_else_does() {
        assert_eq!(
            split_clauses("No, bien. ¿Sí? \"hacia\" adelante"),
            vec![
                vec!["no".to_owned()],
                vec!["bien".to_owned()],
                vec!["si".to_owned()],
                vec!["hacia".to_owned(), "adelante".to_owned()],
            ]
        );
    }

    #[test]
    fn text_without_words_has_no_clauses() {
        assert!(split_clauses("").is_empty());
        assert!(split_clauses(" ¡!¿?... ").is_empty());
        assert_eq!(normalize(" ¡! "), "");
    }
}
