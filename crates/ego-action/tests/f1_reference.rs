//! Unigram F1 against its definition written in Python (`tests/data/make_f1_tables.py`):
//! "letter or digit" is `str.isalnum` (general category L* or N*) for every code point
//! Python's Unicode data assigns, and the tokens and F1 of texts that lowercasing or
//! combining marks used to get wrong match Python's.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test helpers: a failed unwrap is a failed test

const TABLE: &str = include_str!("data/isalnum.txt");
const CASES: &str = include_str!("data/f1_cases.json");

/// Code points whose general category changed between Python's Unicode version and the
/// crate's: none so far (a newer Unicode only assigns new code points, which are `Cn`
/// in the table and skipped).
const CHANGED_SINCE: &[u32] = &[];

#[test]
fn letters_and_digits_are_python_isalnum_for_every_assigned_code_point() {
    let mut lines = TABLE.lines();
    let version = lines.next().unwrap();
    assert!(version.starts_with("unicode "), "{version}");
    let mut checked = 0u32;
    let mut wrong = Vec::new();
    for line in lines {
        let mut f = line.split(' ');
        let (cat, a, b) = (f.next().unwrap(), f.next().unwrap(), f.next().unwrap());
        if cat == "Cn" || cat == "Cs" {
            continue; // unassigned there (maybe assigned since), or surrogates
        }
        let alnum = cat.starts_with('L') || cat.starts_with('N');
        let (a, b) = (
            u32::from_str_radix(a, 16).unwrap(),
            u32::from_str_radix(b, 16).unwrap(),
        );
        for cp in a..=b {
            let c = char::from_u32(cp).unwrap();
            if ego_action::is_letter_or_digit(c) != alnum && !CHANGED_SINCE.contains(&cp) {
                wrong.push(format!("U+{cp:04X} ({cat})"));
            }
            checked += 1;
        }
    }
    assert!(checked > 280_000, "{checked}");
    assert!(
        wrong.is_empty(),
        "{} code points differ: {:?}",
        wrong.len(),
        &wrong[..wrong.len().min(20)]
    );
}

#[test]
fn tokens_and_f1_match_the_python_definition() {
    let v: serde_json::Value = serde_json::from_str(CASES).unwrap();
    for case in v["cases"].as_array().unwrap() {
        let (p, r) = (
            case["predicted"].as_str().unwrap(),
            case["reference"].as_str().unwrap(),
        );
        let want = |k: &str| -> Vec<String> {
            case[k]
                .as_array()
                .unwrap()
                .iter()
                .map(|t| t.as_str().unwrap().to_string())
                .collect()
        };
        assert_eq!(ego_action::tokens(p), want("tokens_predicted"), "{p:?}");
        assert_eq!(ego_action::tokens(r), want("tokens_reference"), "{r:?}");
        let f1 = ego_action::unigram_f1(p, r);
        assert!(
            (f1 - case["f1"].as_f64().unwrap()).abs() < 1e-12,
            "{p:?} {r:?}: {f1}"
        );
    }
    // The two the issue names.
    assert!((ego_action::unigram_f1("ΟΔΟΣ", "οδος") - 1.0).abs() < 1e-12);
    assert!((ego_action::unigram_f1("हिन्दी", "ह न द") - 1.0).abs() < 1e-12);
}
