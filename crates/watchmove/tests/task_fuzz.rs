//! Random damage to valid task files: the loader must answer (a task or an error), never panic,
//! and whatever it accepts must survive the writer unchanged.

use proptest::prelude::*;
use std::path::Path;
use watchmove::task::{builtin_names, builtin_source, Task};

/// TOML values likely to reach deep into the validator when they replace a valid one.
const VALUES: &[&str] = &[
    "0",
    "-1",
    "1.5",
    "1e308",
    "-1e308",
    "nan",
    "inf",
    "-inf",
    "99999999999999999999",
    "\"\"",
    "\"x\"",
    "\"circle\"",
    "\"distance\"",
    "[]",
    "[[]]",
    "{}",
    "[1]",
    "[1, 2, 3, 4]",
    "[8, 4]",
    "[24, 20, 3]",
    "true",
    "1979-05-27",
    "0.0001",
    "\"\u{e9}\"",
    "[[8, 4], [8, 4], [8, 4]]",
    "[{ object = 0, to = [9, 9] }]",
];

/// Arbitrary text to splice in anywhere.
const JUNK: &[&str] = &[
    "[[object]]",
    "[[test]]",
    "[[goal]]",
    "[demo]",
    "[world]",
    "[budget]",
    "\n",
    "=",
    ",",
    "]",
    "[",
    "\"",
    "format = 1",
    "file = \"x.json\"",
    "value = 0",
    "a = 0",
    "b = 0",
    "size = 1e-9",
    "\u{0}",
    "\u{feff}",
];

#[derive(Debug, Clone)]
enum Mutation {
    Delete { at: usize, len: usize },
    Insert { at: usize, fragment: usize },
    ReplaceNumber { nth: usize, fragment: usize },
    ReplaceValue { line: usize, fragment: usize },
    DeleteLine { line: usize },
    DuplicateLine { line: usize },
    SwapLines { a: usize, b: usize },
    Byte { at: usize, byte: u8 },
}

fn mutation() -> impl Strategy<Value = Mutation> {
    let value = 0..VALUES.len();
    // Weighted towards edits that keep the TOML valid, so most cases reach the validator.
    prop_oneof![
        1 => (any::<usize>(), 1usize..40).prop_map(|(at, len)| Mutation::Delete { at, len }),
        1 => (any::<usize>(), 0..VALUES.len() + JUNK.len())
            .prop_map(|(at, fragment)| Mutation::Insert { at, fragment }),
        4 => (any::<usize>(), value.clone())
            .prop_map(|(nth, fragment)| Mutation::ReplaceNumber { nth, fragment }),
        4 => (any::<usize>(), value).prop_map(|(line, fragment)| Mutation::ReplaceValue { line, fragment }),
        2 => any::<usize>().prop_map(|line| Mutation::DeleteLine { line }),
        1 => any::<usize>().prop_map(|line| Mutation::DuplicateLine { line }),
        1 => (any::<usize>(), any::<usize>()).prop_map(|(a, b)| Mutation::SwapLines { a, b }),
        1 => (any::<usize>(), 32u8..127).prop_map(|(at, byte)| Mutation::Byte { at, byte }),
    ]
}

/// The char boundary at or before `at % (len + 1)`.
fn boundary(text: &str, at: usize) -> usize {
    let mut i = at % (text.len() + 1);
    while !text.is_char_boundary(i) {
        i -= 1;
    }
    i
}

fn apply(text: &mut String, m: &Mutation) {
    match *m {
        Mutation::Delete { at, len } => {
            let start = boundary(text, at);
            let end = boundary(text, start.saturating_add(len).min(text.len()));
            text.replace_range(start..end, "");
        }
        Mutation::Insert { at, fragment } => {
            let at = boundary(text, at);
            let piece = VALUES
                .iter()
                .chain(JUNK)
                .nth(fragment)
                .copied()
                .unwrap_or("");
            text.insert_str(at, piece);
        }
        Mutation::ReplaceNumber { nth, fragment } => {
            let numbers: Vec<(usize, usize)> = number_spans(text);
            if !numbers.is_empty() {
                let (start, end) = numbers[nth % numbers.len()];
                text.replace_range(start..end, VALUES[fragment]);
            }
        }
        Mutation::ReplaceValue { line, fragment } => {
            let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
            let assignments: Vec<usize> = (0..lines.len())
                .filter(|&i| lines[i].contains(" = "))
                .collect();
            if !assignments.is_empty() {
                let i = assignments[line % assignments.len()];
                let key_end = lines[i].find(" = ").map_or(0, |k| k + 3);
                lines[i].replace_range(key_end.., VALUES[fragment]);
                *text = lines.join("\n");
            }
        }
        Mutation::DeleteLine { line } => {
            let mut lines: Vec<&str> = text.lines().collect();
            if !lines.is_empty() {
                let n = lines.len();
                lines.remove(line % n);
                *text = lines.join("\n");
            }
        }
        Mutation::DuplicateLine { line } => {
            let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
            if !lines.is_empty() {
                let i = line % lines.len();
                lines.insert(i, lines[i].clone());
                *text = lines.join("\n");
            }
        }
        Mutation::SwapLines { a, b } => {
            let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
            if !lines.is_empty() {
                let n = lines.len();
                lines.swap(a % n, b % n);
                *text = lines.join("\n");
            }
        }
        Mutation::Byte { at, byte } => {
            let at = boundary(text, at);
            text.insert(at, char::from(byte));
        }
    }
}

/// Byte ranges of the runs of ASCII digits in `text`.
fn number_spans(text: &str) -> Vec<(usize, usize)> {
    let bytes = text.as_bytes();
    let mut spans = Vec::new();
    let mut i = 0;
    while i < bytes.len() {
        if bytes[i].is_ascii_digit() {
            let start = i;
            while i < bytes.len() && bytes[i].is_ascii_digit() {
                i += 1;
            }
            spans.push((start, i));
        } else {
            i += 1;
        }
    }
    spans
}

fn check(text: &str) -> Result<(), TestCaseError> {
    // A base directory that does not exist: a mutated `file = ...` must fail to read, cleanly.
    let base = Path::new("/nonexistent/watchmove-fuzz");
    if let Ok(loaded) = Task::parse_str(text, "fuzz.toml", base) {
        let written = loaded.task.to_toml();
        let again = Task::parse_str(&written, "fuzz.toml", base);
        prop_assert!(
            again.is_ok(),
            "writer output rejected: {:?}\n{written}",
            again.err()
        );
        prop_assert_eq!(again.ok().map(|l| l.task), Some(loaded.task));
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 300, ..ProptestConfig::default() })]

    #[test]
    fn mutated_builtin_files_never_panic(
        task in 0..9usize,
        mutations in prop::collection::vec(mutation(), 1..4),
    ) {
        let mut text = builtin_source(builtin_names()[task]).expect("built-in").to_string();
        for m in &mutations {
            apply(&mut text, m);
        }
        check(&text)?;
    }

    #[test]
    fn arbitrary_text_never_panics(text in "\\PC{0,200}") {
        check(&text)?;
    }

    #[test]
    fn toml_shaped_garbage_never_panics(
        lines in prop::collection::vec(
            prop_oneof![
                Just("format = 1".to_string()),
                Just("name = \"t\"".to_string()),
                Just("[[object]]".to_string()),
                Just("shape = \"circle\"".to_string()),
                Just("color = \"red\"".to_string()),
                Just("[train]".to_string()),
                Just("[[test]]".to_string()),
                Just("init = [[8, 4], [12, 4]]".to_string()),
                Just("[demo]".to_string()),
                Just("moves = [{ object = 0, to = [9, 9] }]".to_string()),
                Just("[[goal]]".to_string()),
                Just("relation = \"close\"".to_string()),
                Just("a = 0".to_string()),
                Just("b = 1".to_string()),
                "[a-z_]{1,8} = [-0-9.e\\[\\], ]{0,12}",
            ],
            0..30,
        ),
    ) {
        check(&lines.join("\n"))?;
    }
}
