//! Unigram F1 between two texts, as DESIGN.md "Metrics" defines it.

use std::collections::HashMap;

/// The lowercase tokens of a text: the whole text lowercased (so a final `Σ` becomes
/// `ς`, as Python's `str.lower`), every character that is not a letter or digit turned
/// into a space, then split on white space.
pub fn tokens(text: &str) -> Vec<String> {
    let cleaned: String = text
        .to_lowercase()
        .chars()
        .map(|c| if is_letter_or_digit(c) { c } else { ' ' })
        .collect();
    cleaned.split_whitespace().map(str::to_string).collect()
}

/// A letter or digit as Python's `str.isalnum` decides: general category L* or N*.
/// (`char::is_alphanumeric` also counts combining vowel signs and circled letters,
/// which carry the Alphabetic property but are marks and symbols.)
pub fn is_letter_or_digit(c: char) -> bool {
    use unicode_general_category::{GeneralCategory as G, get_general_category};
    matches!(
        get_general_category(c),
        G::UppercaseLetter
            | G::LowercaseLetter
            | G::TitlecaseLetter
            | G::ModifierLetter
            | G::OtherLetter
            | G::DecimalNumber
            | G::LetterNumber
            | G::OtherNumber
    )
}

/// Unigram F1 of a predicted text against a reference: multiset overlap,
/// precision = overlap / predicted, recall = overlap / reference,
/// F1 = 2PR / (P + R); both empty gives 1, exactly one empty gives 0.
pub fn unigram_f1(predicted: &str, reference: &str) -> f64 {
    let p = tokens(predicted);
    let r = tokens(reference);
    match (p.is_empty(), r.is_empty()) {
        (true, true) => return 1.0,
        (true, false) | (false, true) => return 0.0,
        (false, false) => {}
    }
    let mut counts: HashMap<&str, usize> = HashMap::new();
    for t in &r {
        *counts.entry(t.as_str()).or_default() += 1;
    }
    let mut overlap = 0usize;
    for t in &p {
        if let Some(c) = counts.get_mut(t.as_str()).filter(|c| **c > 0) {
            *c -= 1;
            overlap += 1;
        }
    }
    if overlap == 0 {
        return 0.0;
    }
    let precision = overlap as f64 / p.len() as f64;
    let recall = overlap as f64 / r.len() as f64;
    2.0 * precision * recall / (precision + recall)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hand_computed_cases() {
        assert!((unigram_f1("Pick up the cup", "Pick up the cup") - 1.0).abs() < 1e-12);
        // overlap {pick, up, the} = 3; P = 3/4, R = 3/5; F1 = 2*0.75*0.6/1.35 = 2/3
        assert!(
            (unigram_f1("Pick up the cup", "Pick up the water bottle") - 2.0 / 3.0).abs() < 1e-12
        );
        assert!((unigram_f1("", "") - 1.0).abs() < 1e-12);
        assert!(unigram_f1("", "hi").abs() < 1e-12);
        assert!(unigram_f1("hi", "").abs() < 1e-12);
        assert!(unigram_f1("a b", "c d").abs() < 1e-12);
    }

    #[test]
    fn punctuation_and_case_are_ignored() {
        assert_eq!(
            tokens("Ask \"Where's the BATH-room?\""),
            ["ask", "where", "s", "the", "bath", "room"]
        );
        assert!((unigram_f1("SAY HI!", "say, hi") - 1.0).abs() < 1e-12);
    }

    #[test]
    fn counts_are_a_multiset() {
        // P: the the the (3), R: the cat (2); overlap 1; P = 1/3, R = 1/2; F1 = 0.4
        assert!((unigram_f1("the the the", "the cat") - 0.4).abs() < 1e-12);
    }

    #[test]
    fn punctuation_only_counts_as_empty() {
        assert!((unigram_f1("...", "!!") - 1.0).abs() < 1e-12);
    }
}
