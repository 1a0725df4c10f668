//! Peer check: our exact robustness against rtamt's discrete-time offline evaluation on
//! random formula/trace pairs (`tests/peer/rtamt_cases.py` generates them and runs rtamt).
//! A failure of the script (its self-check, a mismatch with its own evaluator) fails the
//! test with what it said; a missing python3 or rtamt skips, saying which, except in CI
//! (`CI` set, not `0` or `false`), where it fails.

mod common;
use handover::stl::{self, Compiled, Convention, Signal};

#[test]
fn exact_robustness_agrees_with_rtamt() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("cases.json");
    let args = ["--count", "300", "--seed", "7", "--out"];
    if !common::run_peer("tests/peer/rtamt_cases.py", &args, &out) {
        return;
    }
    let json: serde_json::Value = serde_json::from_slice(&std::fs::read(&out).unwrap()).unwrap();
    let cases = json["cases"].as_array().unwrap();
    assert!(cases.len() >= 300);
    let (mut fit, mut cut) = (0, 0);
    for case in cases {
        let text = case["formula"].as_str().unwrap();
        let f = stl::parse(text).unwrap_or_else(|e| panic!("{text}: {e}"));
        let channels = ["x", "y"]
            .iter()
            .map(|c| {
                let v = case["signals"][c]
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|x| x.as_f64().unwrap())
                    .collect();
                (c.to_string(), v)
            })
            .collect();
        let s = Signal::new(case["dt"].as_f64().unwrap(), channels).unwrap();
        let theirs = match &case["robustness"] {
            serde_json::Value::String(s) if s == "inf" => f64::INFINITY,
            serde_json::Value::String(s) if s == "-inf" => f64::NEG_INFINITY,
            v => v.as_f64().unwrap(),
        };
        let c = Compiled::new(&f, &s).unwrap();
        // rtamt cuts windows at the end of the trace: our Truncate convention.
        let ours = c.robustness(&s, Convention::Truncate);
        assert!(
            ours == theirs || (ours - theirs).abs() <= 1e-9,
            "{text}: ours {ours}, rtamt {theirs}"
        );
        if case["fits"].as_bool().unwrap() {
            // Where every window fits, the conventions coincide.
            assert_eq!(c.robustness(&s, Convention::Strict), ours, "{text}");
            fit += 1;
        } else {
            cut += 1;
        }
    }
    assert!(fit >= 150 && cut >= 50, "{fit} fitting and {cut} cut cases");
}
