//! The STL engine against a direct reference evaluator, its own text syntax, and finite
//! differences.

use handover::stl::{
    self, Cmp, Compiled, Convention, Formula, Interval, LinExpr, Predicate, Signal, Smooth,
};
use proptest::prelude::*;

/// The definition, evaluated literally (recursion, no deques), both conventions.
fn reference(f: &Formula, s: &Signal, k: usize, conv: Convention) -> f64 {
    let n = s.len();
    let dt = s.dt();
    let w = |iv: &Interval| ((iv.lo / dt).round() as usize, (iv.hi / dt).round() as usize);
    let inf = f64::INFINITY;
    match f {
        Formula::True => inf,
        Formula::False => -inf,
        Formula::Atom(Predicate::Linear { lhs, cmp, rhs }) => {
            let ev = |e: &LinExpr| {
                e.constant
                    + e.terms
                        .iter()
                        .map(|(c, x)| c * s.samples(s.channel(x).unwrap())[k])
                        .sum::<f64>()
            };
            match cmp {
                Cmp::Le | Cmp::Lt => ev(rhs) - ev(lhs),
                Cmp::Ge | Cmp::Gt => ev(lhs) - ev(rhs),
            }
        }
        Formula::Atom(Predicate::InBox { .. }) => unreachable!("not generated"),
        Formula::Not(g) => -reference(g, s, k, conv),
        Formula::And(fs) => fs
            .iter()
            .map(|g| reference(g, s, k, conv))
            .fold(inf, f64::min),
        Formula::Or(fs) => fs
            .iter()
            .map(|g| reference(g, s, k, conv))
            .fold(-inf, f64::max),
        Formula::Implies(a, b) => (-reference(a, s, k, conv)).max(reference(b, s, k, conv)),
        Formula::Always(iv, g) => {
            let (lo, hi) = iv.as_ref().map_or((0, n - 1 - k), w);
            if conv == Convention::Strict && iv.is_some() && k + hi >= n {
                return -inf;
            }
            (k + lo..=(k + hi).min(n - 1))
                .map(|j| reference(g, s, j, conv))
                .fold(inf, f64::min)
        }
        Formula::Eventually(iv, g) => {
            let (lo, hi) = iv.as_ref().map_or((0, n - 1 - k), w);
            (k + lo..=(k + hi).min(n - 1))
                .map(|j| reference(g, s, j, conv))
                .fold(-inf, f64::max)
        }
        Formula::Until(iv, a, b) => {
            let (lo, hi) = w(iv);
            (k + lo..=(k + hi).min(n - 1))
                .map(|j| {
                    let hold = (k..=j)
                        .map(|i| reference(a, s, i, conv))
                        .fold(inf, f64::min);
                    hold.min(reference(b, s, j, conv))
                })
                .fold(-inf, f64::max)
        }
        Formula::Next(g) => {
            if k + 1 < n {
                reference(g, s, k + 1, conv)
            } else {
                -inf
            }
        }
        Formula::Once(iv, g) => {
            let (lo, hi) = w(iv);
            if k < lo {
                return -inf;
            }
            (k.saturating_sub(hi)..=k - lo)
                .map(|j| reference(g, s, j, conv))
                .fold(-inf, f64::max)
        }
        Formula::Historically(iv, g) => {
            let (lo, hi) = w(iv);
            if conv == Convention::Strict && k < hi {
                return -inf;
            }
            if k < lo {
                return inf;
            }
            (k.saturating_sub(hi)..=k - lo)
                .map(|j| reference(g, s, j, conv))
                .fold(inf, f64::min)
        }
    }
}

fn predicate() -> impl Strategy<Value = Formula> {
    (-3.0..3.0f64, -3.0..3.0f64, -2.0..2.0f64, 0..4usize).prop_map(|(a, b, c, op)| {
        let cmp = [Cmp::Le, Cmp::Lt, Cmp::Ge, Cmp::Gt][op];
        let lhs = LinExpr {
            terms: vec![(a, "x".into()), (b, "y".into())],
            constant: 0.0,
        };
        Formula::Atom(Predicate::Linear {
            lhs,
            cmp,
            rhs: LinExpr::constant(c),
        })
    })
}

fn interval() -> impl Strategy<Value = Interval> {
    (0..6u32, 0..8u32).prop_map(|(a, w)| Interval::new(a as f64 * 0.1, (a + w) as f64 * 0.1))
}

fn formula() -> impl Strategy<Value = Formula> {
    predicate().prop_recursive(4, 40, 3, |inner| {
        prop_oneof![
            inner.clone().prop_map(|f| Formula::Not(Box::new(f))),
            prop::collection::vec(inner.clone(), 2..4).prop_map(Formula::And),
            prop::collection::vec(inner.clone(), 2..4).prop_map(Formula::Or),
            (inner.clone(), inner.clone())
                .prop_map(|(a, b)| Formula::Implies(Box::new(a), Box::new(b))),
            (prop::option::of(interval()), inner.clone())
                .prop_map(|(i, f)| Formula::Always(i, Box::new(f))),
            (prop::option::of(interval()), inner.clone())
                .prop_map(|(i, f)| Formula::Eventually(i, Box::new(f))),
            (interval(), inner.clone(), inner.clone()).prop_map(|(i, a, b)| Formula::Until(
                i,
                Box::new(a),
                Box::new(b)
            )),
            inner.clone().prop_map(|f| Formula::Next(Box::new(f))),
            (interval(), inner.clone()).prop_map(|(i, f)| Formula::Once(i, Box::new(f))),
            (interval(), inner).prop_map(|(i, f)| Formula::Historically(i, Box::new(f))),
        ]
    })
}

fn signal(len: usize) -> impl Strategy<Value = Signal> {
    (
        prop::collection::vec(-2.0..2.0f64, len),
        prop::collection::vec(-2.0..2.0f64, len),
    )
        .prop_map(|(x, y)| Signal::new(0.1, vec![("x".into(), x), ("y".into(), y)]).unwrap())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 300, ..ProptestConfig::default() })]

    #[test]
    fn print_then_parse_is_the_identity(f in formula()) {
        let text = stl::print(&f);
        prop_assert_eq!(stl::parse(&text).unwrap(), f.clone(), "{}", text);
        let pretty = stl::pretty(&f, 30);
        prop_assert_eq!(stl::parse(&pretty).unwrap(), f, "{}", pretty);
    }

    #[test]
    fn exact_robustness_matches_the_definition(f in formula(), s in signal(25)) {
        let c = Compiled::new(&f, &s).unwrap();
        for conv in [Convention::Strict, Convention::Truncate] {
            let t = c.trace(&s, conv);
            let root = t.values.last().unwrap();
            for k in [0, 3, 12, 24] {
                let want = reference(&f, &s, k, conv);
                prop_assert!(root[k] == want || (root[k] - want).abs() < 1e-12, "{f} at {k} ({conv:?}): {} vs {want}", root[k]);
            }
        }
    }

    #[test]
    fn negation_flips_the_sign(f in formula(), s in signal(20)) {
        let a = Compiled::new(&f, &s).unwrap().robustness(&s, Convention::Truncate);
        let b = Compiled::new(&!f.clone(), &s).unwrap().robustness(&s, Convention::Truncate);
        prop_assert_eq!(a, -b);
    }
}

/// Smooth gradients against central finite differences on random trajectories.
#[test]
fn smooth_gradients_match_finite_differences() {
    use proptest::strategy::ValueTree;
    use proptest::test_runner::TestRunner;
    let mut runner = TestRunner::deterministic();
    let formulas = [
        "always[0,1.5](x - 0.5*y <= 1.8 and y >= -1.9)",
        "eventually[0.2,1](always[0,0.5](in_box([x, y], [-1, -1], [1, 1])))",
        "(x >= -1.5 until[0.3,0.9] y >= 0.2) or eventually[0,1.8](x + y > 0.5)",
        "always[0,1](x <= 1.9 implies once[0,0.4](y > -2.5))",
        "always[0.5,1](historically[0,0.5](x > -2.2)) and eventually(in_box([x, y], [-1, -1], [1, 1], 0.4))",
    ];
    // (checked, skipped) for AGM and for LSE.
    let (mut agm, mut lse) = ((0, 0), (0, 0));
    for text in formulas {
        let f = stl::parse(text).unwrap();
        for _ in 0..6 {
            let s = signal(24).new_tree(&mut runner).unwrap().current();
            let c = Compiled::new(&f, &s).unwrap();
            for sm in [Smooth::Agm, Smooth::Lse { k: 5.0 }] {
                let v = c.smooth(&s, sm);
                assert!(v.value.is_finite(), "{text}: {}", v.value);
                let count = if sm == Smooth::Agm {
                    &mut agm
                } else {
                    &mut lse
                };
                for ch in 0..2 {
                    for k in 0..s.len() {
                        let h = 1e-6;
                        let bump = |d: f64| {
                            let mut cols: Vec<(String, Vec<f64>)> = (0..2)
                                .map(|i| (s.names()[i].clone(), s.samples(i).to_vec()))
                                .collect();
                            cols[ch].1[k] += d;
                            let s2 = Signal::new(s.dt(), cols).unwrap();
                            c.smooth(&s2, sm).value
                        };
                        let (up, down) = (bump(h), bump(-h));
                        let fd = (up - down) / (2.0 * h);
                        // A sample on a kink (AGM is piecewise smooth: a branch switch between
                        // x - h and x + h) has no derivative to check. Told from the values
                        // alone, never from the gradient under test: the slopes on either side
                        // disagree.
                        let (right, left) = ((up - v.value) / h, (v.value - down) / h);
                        if (right - left).abs() > 1e-4 * right.abs().max(left.abs()).max(1.0) {
                            count.1 += 1;
                            continue;
                        }
                        let g = v.gradient[ch][k];
                        let scale = g.abs().max(fd.abs()).max(1e-3);
                        assert!(
                            (g - fd).abs() <= 1e-6 * scale,
                            "{text} {sm:?} ch {ch} k {k}: analytic {g} vs fd {fd}"
                        );
                        count.0 += 1;
                    }
                }
            }
        }
    }
    // Each smoothing has its own count: the kinks are rare, and LSE has none.
    let all = formulas.len() * 6 * 2 * 24;
    eprintln!("checked AGM {agm:?}, LSE {lse:?} (checked, skipped) of {all} each");
    assert_eq!(lse, (all, 0), "LSE is smooth everywhere");
    assert!(
        agm.0 + agm.1 == all && agm.0 * 100 >= all * 99,
        "AGM: {} partial derivatives checked, {} skipped as kinks, of {all}",
        agm.0,
        agm.1
    );
}

#[test]
fn lse_approaches_exact_as_the_temperature_grows() {
    let f = stl::parse("eventually[0,1](always[0,0.5](x >= 0.1))").unwrap();
    let x: Vec<f64> = (0..20).map(|k| (k as f64 * 0.3).sin()).collect();
    let s = Signal::new(0.1, vec![("x".into(), x)]).unwrap();
    let c = Compiled::new(&f, &s).unwrap();
    let exact = c.robustness(&s, Convention::Strict);
    let coarse = (c.smooth(&s, Smooth::Lse { k: 10.0 }).value - exact).abs();
    let fine = (c.smooth(&s, Smooth::Lse { k: 1000.0 }).value - exact).abs();
    assert!(
        fine < coarse && fine < 0.01,
        "exact {exact}, errors {coarse} then {fine}"
    );
}

#[test]
fn parse_errors_point_at_the_column() {
    let e = stl::parse("always[0,2](x >= 1 and )").unwrap_err();
    assert_eq!(e.column, 24);
    assert!(e.message.contains("expected a formula, found `)`"), "{e}");
    let e = stl::parse("eventually[2,1](x > 0)").unwrap_err();
    assert_eq!(e.column, 11);
    assert!(e.message.contains("0 <= lo <= hi"), "{e}");
    let e = stl::parse("x >= 1 y").unwrap_err();
    assert_eq!(e.column, 8);
    let shown = e.to_string();
    assert!(shown.contains("x >= 1 y\n         ^"), "{shown}");
}

#[test]
fn issue_examples_parse() {
    for text in [
        "always[0,23](x >= -3.5 and x <= 3.5)",
        "eventually[0,20](always[0,3](in_box(p, [1,-0.2,1.1], [1.4,0.2,1.5])))",
    ] {
        let f = stl::parse(text).unwrap();
        assert_eq!(stl::parse(&stl::print(&f)).unwrap(), f);
    }
}

#[test]
fn compile_errors_name_the_problem() {
    let s = Signal::new(0.1, vec![("x".into(), vec![0.0; 5])]).unwrap();
    let e = Compiled::new(&stl::parse("z >= 0").unwrap(), &s).unwrap_err();
    assert_eq!(
        e.to_string(),
        "the formula reads `z`, which the signal does not have (channels: x)"
    );
    let e = Compiled::new(&stl::parse("always[0,0.15](x >= 0)").unwrap(), &s).unwrap_err();
    assert_eq!(
        e.to_string(),
        "the interval bound 0.15 s is not a whole number of samples of 0.1 s"
    );
}
