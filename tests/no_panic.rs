//! No input file makes the parser or the validator panic (property tests).

use handover::mission::{self, LoadError};
use proptest::prelude::*;

const MOCKUP: &str = include_str!("../missions/mockup.toml");
const SUBSTATION: &str = include_str!("../missions/substation.toml");

fn assert_reports(text: &str) {
    match mission::parse(text, "fuzz.toml") {
        Ok(m) => assert!(m.timing.n >= 1 && !m.operators.is_empty() && !m.stations.is_empty()),
        Err(LoadError::Invalid { problems, .. }) => {
            assert!(
                !problems.is_empty(),
                "an invalid file names at least one problem"
            );
            for p in &problems {
                assert!(p.at.is_some(), "every problem has a line: {p:?}");
            }
        }
        Err(e) => panic!("parse cannot fail with I/O: {e}"),
    }
}

/// Values that break numeric fields in interesting ways.
fn nasty_value() -> impl Strategy<Value = String> {
    prop_oneof![
        Just("nan".to_string()),
        Just("inf".to_string()),
        Just("-inf".to_string()),
        Just("0".to_string()),
        Just("-1.0".to_string()),
        Just("1e308".to_string()),
        Just("\"text\"".to_string()),
        Just("[]".to_string()),
        Just("[1.0]".to_string()),
        Just("[1.0, 2.0, 3.0, 4.0]".to_string()),
        Just("{ min = [0, 0, 0] }".to_string()),
        Just("true".to_string()),
        Just("9223372036854775807".to_string()),
        Just("-9223372036854775808".to_string()),
        (-1e3..1e3f64).prop_map(|x| format!("{x}")),
        "[a-z ]{0,8}".prop_map(|s| format!("\"{s}\"")),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 400, ..ProptestConfig::default() })]

    #[test]
    fn arbitrary_text_never_panics(text in "\\PC{0,400}") {
        assert_reports(&text);
    }

    #[test]
    fn one_bad_value_never_panics(line in 0usize..120, value in nasty_value(), big in any::<bool>()) {
        let base = if big { SUBSTATION } else { MOCKUP };
        let lines: Vec<&str> = base.lines().collect();
        let i = line % lines.len();
        let mut out: Vec<String> = lines.iter().map(|l| l.to_string()).collect();
        if let Some(eq) = lines[i].find(" = ") {
            out[i] = format!("{} = {value}", &lines[i][..eq]);
        }
        assert_reports(&out.join("\n"));
    }

    #[test]
    fn dropped_or_duplicated_lines_never_panic(line in 0usize..120, dup in any::<bool>()) {
        let lines: Vec<&str> = MOCKUP.lines().collect();
        let i = line % lines.len();
        let mut out: Vec<&str> = lines.clone();
        if dup { out.insert(i, lines[i]); } else { out.remove(i); }
        assert_reports(&out.join("\n"));
    }
}
