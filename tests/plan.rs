//! The optimizer: quality rules on every mission, the energy trade-off, honest failure,
//! replanning, the plan file and the command line.

mod common;
use common::*;
use handover::coord::Enu;
use handover::mission::{self, Mission};
use handover::spec;
use handover::traj::{self, PlanFile, ReplanFrom, Robustness, TrajSettings};

fn load(name: &str) -> Mission {
    mission::load(&at(&format!("missions/{name}"))).unwrap()
}

fn plan(m: &Mission, s: &TrajSettings) -> traj::Plan {
    traj::plan(m, s).unwrap()
}

#[test]
fn every_mission_plans_at_least_as_robust_as_its_guess() {
    for path in missions() {
        let m = mission::load(&path).unwrap();
        let p = plan(&m, &TrajSettings::default());
        // The reported score is the exact one, recomputed here.
        let sc = spec::score(&m, &p.trajectory.p).unwrap();
        assert_eq!(sc.rho, p.score.rho);
        assert!(
            p.violations.is_empty() && p.trajectory.violations(&m).is_empty(),
            "{}: {:?}",
            m.name,
            p.violations
        );
        assert!(
            p.score.rho >= p.guess.0 - 1e-6,
            "{}: rho {} below the guess {}",
            m.name,
            p.score.rho,
            p.guess.0
        );
        // Every shipped mission has 0.4 m handover boxes: 0.2 is the most any plan reaches.
        assert!(p.score.rho > 0.2 - 1e-6, "{}: rho {}", m.name, p.score.rho);
        assert!(
            p.energy <= p.guess.1 + 1e-9,
            "{}: at equal robustness the plan spends less energy",
            m.name
        );
    }
}

#[test]
fn the_energy_weight_trades_robustness_for_energy() {
    let m = load("mockup.toml");
    let w0 = plan(&m, &TrajSettings::default());
    let w1 = plan(
        &m,
        &TrajSettings {
            energy_weight: 0.01,
            ..TrajSettings::default()
        },
    );
    assert!(w1.score.rho > 0.0);
    assert!(
        w1.energy <= 0.9 * w0.energy,
        "weight 0.01 lowers E by at least 10%: {} vs {}",
        w1.energy,
        w0.energy
    );
    // Both CasADi+IPOPT points of the seed's method are dominated (rho as high, E no higher).
    assert!(
        w1.score.rho >= 0.191 && w1.energy <= 13.1,
        "({}, {})",
        w1.score.rho,
        w1.energy
    );
    let w2 = plan(
        &m,
        &TrajSettings {
            energy_weight: 0.025,
            ..TrajSettings::default()
        },
    );
    assert!(
        w2.score.rho >= 0.172 && w2.energy <= 4.69,
        "({}, {})",
        w2.score.rho,
        w2.energy
    );
}

#[test]
fn min_rho_spends_the_least_energy_that_meets_it() {
    let m = load("mockup.toml");
    let most = plan(&m, &TrajSettings::default());
    let p = plan(
        &m,
        &TrajSettings {
            min_rho: Some(0.172),
            ..TrajSettings::default()
        },
    );
    assert!(p.score.rho >= 0.172 - 1e-9, "{}", p.score.rho);
    assert!(
        p.energy <= p.guess.1 && p.energy < most.energy,
        "{} vs guess {} and most robust {}",
        p.energy,
        p.guess.1,
        most.energy
    );
    assert!(p.energy <= 4.69);
    // An unreachable margin falls back to the most robust plan and says so by its rho.
    let q = plan(
        &m,
        &TrajSettings {
            min_rho: Some(0.5),
            ..TrajSettings::default()
        },
    );
    assert!(q.score.rho < 0.5 && q.score.rho > 0.19);
}

#[test]
fn plans_are_deterministic() {
    let m = load("mockup-side.toml");
    let a = plan(&m, &TrajSettings::default());
    let b = plan(&m, &TrajSettings::default());
    assert_eq!(a.trajectory, b.trajectory);
    assert_eq!(a.score, b.score);
}

#[test]
fn smooth_robustness_options_report_the_exact_score() {
    let m = load("mockup.toml");
    for r in [Robustness::Agm, Robustness::Lse { k: 200.0 }] {
        let s = TrajSettings {
            robustness: r,
            max_iterations: 8,
            ..TrajSettings::default()
        };
        let p = plan(&m, &s);
        assert_eq!(spec::score(&m, &p.trajectory.p).unwrap().rho, p.score.rho);
        assert!(
            p.score.rho >= p.guess.0 - 1e-6,
            "{r:?}: never below the guess"
        );
        assert!(p.violations.is_empty());
    }
}

/// Half the handover box of ho2 turned into an approach box 3 m away that must be passed
/// 0.2 s before the handover: no vehicle can do it.
#[test]
fn an_unsatisfiable_mission_returns_its_best_plan_and_says_why() {
    let text = std::fs::read_to_string(at("missions/mockup.toml")).unwrap();
    let text = text
        .replace("approach_window = 2.0   # T_app: an approach box is passed at most this long before a handover starts", "approach_window = 0.2")
        .replace("{ min = [-1.4, 0.2, 1.0], max = [-1.0, 0.7, 1.6] },\n  { min = [-1.4, -0.7, 1.0], max = [-1.0, -0.2, 1.6] },", "{ min = [-1.4, 2.2, 1.0], max = [-1.0, 2.7, 1.6] },");
    let (_d, path) = temp_file("far.toml", &text);
    let m = mission::load(&path).unwrap();
    let p = plan(&m, &TrajSettings::default());
    assert!(p.score.rho <= 0.0);
    assert!(p.violations.is_empty(), "still a flyable trajectory");
    let why = p.weakest.clone().unwrap();
    assert!(why.contains("handover ho2"), "{why}");
    let r = handover(&["plan".to_string(), arg(&path)]);
    assert_eq!(r.code, 3, "{}", r.stdout);
    assert_contains(&r.stdout, "NOT satisfied: handover ho2");
}

#[test]
fn a_replan_in_flight_joins_the_flown_prefix_and_still_satisfies_the_mission() {
    let m = load("mockup.toml");
    let first = plan(&m, &TrajSettings::default());
    let k0 = (8.0 / m.timing.sample_time).round() as usize;
    let from = ReplanFrom::along(&m, &first, k0).unwrap();
    let done = from.served.clone();
    assert_eq!(done, [true, false], "ho1 is served by 8 s");
    assert_eq!(from.tools, 0, "its tool handed over, not yet refilled");
    let again = traj::replan(&m, &from, Some(&first), &TrajSettings::default()).unwrap();
    assert_eq!(again.trajectory.len(), m.timing.n + 1 - k0);
    assert_eq!(
        (again.trajectory.p[0], again.trajectory.v[0]),
        (from.position, from.velocity)
    );
    let rest = m.remaining(k0, from.position, from.velocity, &done, 0);
    // ho1, served, has no task left but still stands there: their body and behind regions
    // stay keep-out for the replan.
    assert_eq!(rest.operators.len(), 1);
    let kept = rest.keep_out();
    for (what, b) in m.operators[0].keep_out() {
        assert!(
            kept.iter().any(|(name, r)| r == b && name.contains(what)),
            "ho1's {what} is not keep-out in the rest: {kept:?}"
        );
    }
    assert!(again.trajectory.violations(&rest).is_empty());
    assert!(again.score.rho > 0.19, "{}", again.score.rho);
    // The flown prefix and the new plan together satisfy the whole mission.
    let mut p: Vec<Enu> = first.trajectory.p[..k0].to_vec();
    p.extend_from_slice(&again.trajectory.p);
    let whole = spec::score(&m, &p).unwrap();
    assert!(whole.rho > 0.19, "{}", whole.rho);
    // Knocked 10 cm off the plan, the replan still makes it.
    let off = ReplanFrom {
        position: from.position + Enu::new(0.1, -0.05, 0.05),
        ..from.clone()
    };
    let again = traj::replan(&m, &off, Some(&first), &TrajSettings::default()).unwrap();
    assert!(
        again.score.rho > 0.1 && again.violations.is_empty(),
        "{}",
        again.score.rho
    );
    // Without a warm start too.
    let cold = traj::replan(&m, &off, None, &TrajSettings::default()).unwrap();
    assert!(
        cold.score.rho > 0.1 && cold.violations.is_empty(),
        "{}",
        cold.score.rho
    );
}

#[test]
fn a_dwell_broken_by_a_gust_is_flown_again_when_the_replan_searches_the_schedule() {
    // Where `demo --speed 2 --gust m+5.2,2,0,6,0` leaves the vehicle at 7.30 s: pushed out of
    // ho1's dwell, 0.17 m inside its box on the operator's side; ho1 is pending again.
    let m = load("mockup.toml");
    let first = plan(&m, &TrajSettings::default());
    let from = ReplanFrom {
        sample: 146,
        position: Enu::new(1.3738, -0.0105, 1.3011),
        velocity: Enu::new(-0.0653, -0.1092, -0.0147),
        served: vec![false, false],
        tools: m.vehicle.tools_at_start,
    };
    let rest = from.rest(&m);
    // On the inherited schedule there is no room for a whole new dwell.
    let inherited = traj::replan(&m, &from, Some(&first), &TrajSettings::default()).unwrap();
    assert!(inherited.score.rho <= 0.0, "{}", inherited.score.rho);
    // Searching the schedule of the rest finds one: ho1 dwells again, from its approach.
    let searched = TrajSettings {
        replan_retime: traj::REPLAN_RETIME,
        ..TrajSettings::default()
    };
    let again = traj::replan(&m, &from, Some(&first), &searched).unwrap();
    assert!(
        again.score.rho > 0.0 && again.violations.is_empty(),
        "rho {}",
        again.score.rho
    );
    let order: Vec<&str> = again
        .score
        .schedule
        .iter()
        .map(|x| x.task.name(&rest))
        .collect();
    assert_eq!(order, ["ho1", "rs1", "ho2", "rs1"]);
    // Past its deadline a re-timed replan still returns a plan of the vehicle model, no
    // worse than the inherited plan shifted to where the vehicle is.
    let late = TrajSettings {
        time_limit: Some(0.0),
        ..searched
    };
    let hurried = traj::replan(&m, &from, Some(&first), &late).unwrap();
    assert!(hurried.violations.is_empty());
    let offset = m.timing.n + 1 - first.trajectory.len();
    let shift = from.position - first.trajectory.p[from.sample - offset];
    let shifted: Vec<Enu> = first.trajectory.p[from.sample - offset..]
        .iter()
        .map(|p| *p + shift)
        .collect();
    let as_was = spec::score(&rest, &shifted).unwrap();
    assert!(
        hurried.score.rho >= as_was.rho - 1e-9,
        "{} against {}",
        hurried.score.rho,
        as_was.rho
    );
}

#[test]
fn plan_writes_csv_json_and_svg_that_the_rest_reads() {
    let dir = tempfile::tempdir().unwrap();
    let (csv, json, svg) = (
        dir.path().join("p.csv"),
        dir.path().join("p.json"),
        dir.path().join("p.svg"),
    );
    let r = handover(&[
        "plan".to_string(),
        "missions/mockup.toml".into(),
        "--csv".into(),
        arg(&csv),
        "--out".into(),
        arg(&json),
        "--svg".into(),
        arg(&svg),
    ]);
    assert_eq!(r.code, 0, "{}\n{}", r.stdout, r.stderr);
    assert_contains(&r.stdout, "QP solve(s)");
    assert!(
        r.stdout.trim_end().ends_with("rho = 0.200000"),
        "{}",
        r.stdout
    );
    let ev = handover(&["eval".to_string(), "missions/mockup.toml".into(), arg(&csv)]);
    assert_eq!(ev.code, 0, "{}", ev.stdout);
    // The plan file reads back, for this mission only.
    let f = PlanFile::read(&json).unwrap();
    let bytes = std::fs::read(at("missions/mockup.toml")).unwrap();
    let m = load("mockup.toml");
    f.check_mission(&m, &bytes, &json).unwrap();
    assert_eq!(
        f.sequence
            .iter()
            .map(|t| t.name.as_str())
            .collect::<Vec<_>>(),
        ["ho1", "rs1", "ho2", "rs1"]
    );
    assert!((spec::score(&m, &f.trajectory().p).unwrap().rho - f.rho).abs() < 1e-9);
    let other = load("mockup-side.toml");
    let e = f
        .check_mission(
            &other,
            &std::fs::read(at("missions/mockup-side.toml")).unwrap(),
            &json,
        )
        .unwrap_err();
    assert!(
        e.to_string().contains("the plan is for mission \"mockup\""),
        "{e}"
    );
    let mut edited = bytes.clone();
    edited.extend_from_slice(b"\n# edited\n");
    let e = f.check_mission(&m, &edited, &json).unwrap_err();
    assert!(e.to_string().contains("another version of mission"), "{e}");
    // A newer format version is refused with the reason.
    let text =
        std::fs::read_to_string(&json)
            .unwrap()
            .replacen("\"version\": 1", "\"version\": 9", 1);
    std::fs::write(&json, text).unwrap();
    let e = PlanFile::read(&json).unwrap_err();
    assert!(
        e.to_string()
            .contains("plan format version 9 is not supported"),
        "{e}"
    );
    // The picture has the views and the plots, every box named after its obstacle,
    // operator or station, and the key of the colours.
    let s = std::fs::read_to_string(&svg).unwrap();
    for needle in [
        "<svg",
        "top view",
        "side view",
        "velocity",
        "acceleration",
        "robustness",
        "handover ho1",
        ">\nworkspace\n<",
        ">\ntower\n<",
        ">\nrs1\n<",
        ">\nho1\n<",
        ">\nho2\n<",
        // In the front view the two operators stand one behind the other.
        ">\nho1, ho2\n<",
        ">\nobstacle\n<",
        ">\nbody of an operator\n<",
        ">\nbehind an operator\n<",
        ">\nhandover box\n<",
        ">\napproach box\n<",
        ">\nrefill station\n<",
        ">\nplan\n<",
    ] {
        assert!(s.contains(needle), "the SVG lacks {needle:?}");
    }
}

#[test]
fn a_picture_is_written_in_the_format_its_extension_names() {
    let dir = tempfile::tempdir().unwrap();
    let is_png = |p: &std::path::Path| std::fs::read(p).unwrap().starts_with(b"\x89PNG\r\n");
    let is_svg = |p: &std::path::Path| std::fs::read_to_string(p).unwrap().contains("<svg");
    // plan --svg: .png is a PNG, .svg an SVG (any case), no extension both beside it.
    let (json, png, svg, both) = (
        dir.path().join("p.json"),
        dir.path().join("plan.PNG"),
        dir.path().join("plan.svg"),
        dir.path().join("both"),
    );
    for (out, extra) in [(&png, Some(&json)), (&svg, None), (&both, None)] {
        let mut args = vec!["plan".to_string(), "missions/mockup.toml".into()];
        args.extend(["--svg".into(), arg(out)]);
        if let Some(j) = extra {
            args.extend(["--out".into(), arg(j)]);
        }
        let r = handover(&args);
        assert_eq!(r.code, 0, "{}", r.stderr);
    }
    assert!(is_png(&png), "{}", png.display());
    assert!(is_svg(&svg));
    assert!(is_svg(&dir.path().join("both.svg")) && is_png(&dir.path().join("both.png")));
    assert!(!both.exists());
    // Any other extension is refused before anything is planned, naming the file and the
    // formats.
    let bad = dir.path().join("plan.jpg");
    let r = handover(&["plan", "missions/mockup.toml", "--svg", &arg(&bad)]);
    assert_eq!(r.code, 2, "{}", r.stderr);
    assert_contains(
        &r.stderr,
        &format!(
            "{}: a picture is written as .svg or .png (no extension: both), not .jpg",
            arg(&bad)
        ),
    );
    assert!(r.stdout.is_empty(), "planned anyway: {}", r.stdout);
    assert!(!bad.exists());
    // plot --out: the one file it names, both without an extension, the same refusal.
    let only = dir.path().join("only.png");
    let plot = |out: &std::path::Path| {
        handover(&[
            "plot",
            &arg(&json),
            "--mission",
            "missions/mockup.toml",
            "--out",
            &arg(out),
        ])
    };
    let r = plot(&only);
    assert_eq!(r.code, 0, "{}", r.stderr);
    assert_eq!(r.stdout, format!("{}\n", arg(&only)));
    assert!(is_png(&only));
    assert!(!dir.path().join("only.svg").exists());
    let only = dir.path().join("only.svg");
    assert_eq!(plot(&only).stdout, format!("{}\n", arg(&only)));
    assert!(is_svg(&only));
    let r = plot(&dir.path().join("fig.gif"));
    assert_eq!(r.code, 2);
    assert_contains(&r.stderr, "fig.gif: a picture is written as .svg or .png");
}

#[test]
fn plan_json_has_the_eval_keys_and_stage_times() {
    let r = handover(&[
        "plan",
        "missions/mockup.toml",
        "--json",
        "--energy-weight",
        "0.01",
    ]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    let j: serde_json::Value = serde_json::from_str(&r.stdout).unwrap();
    for key in [
        "rho",
        "safety",
        "energy",
        "agm",
        "lse",
        "feasible",
        "violations",
        "sequence",
        "iterations",
        "times",
        "guess",
    ] {
        assert!(j.get(key).is_some(), "{key}: {j}");
    }
    assert!(j["times"]["total"].as_f64().unwrap() > 0.0);
    assert_eq!(j["settings"]["energy_weight"], 0.01);
    // Bad settings are bad input.
    let r = handover(&["plan", "missions/mockup.toml", "--energy-weight", "-1"]);
    assert_eq!(r.code, 2);
    assert_contains(&r.stderr, "--energy-weight: must be a finite number >= 0");
    let r = handover(&[
        "plan",
        "missions/mockup.toml",
        "--min-rho",
        "0.1",
        "--robustness",
        "agm",
    ]);
    assert_eq!(r.code, 2);
    assert_contains(&r.stderr, "needs the exact robustness");
}

/// The width and height of a PNG file (its IHDR chunk).
fn png_size(p: &std::path::Path) -> (u32, u32) {
    let b = std::fs::read(p).unwrap();
    assert_eq!(
        &b[..8],
        b"\x89PNG\r\n\x1a\n",
        "{} is not a PNG",
        p.display()
    );
    let be = |i: usize| u32::from_be_bytes([b[i], b[i + 1], b[i + 2], b[i + 3]]);
    (be(16), be(20))
}

#[test]
fn plot_draws_a_plan_with_its_energy_profile_against_one_without_the_energy_term() {
    let dir = tempfile::tempdir().unwrap();
    let (w0, w1) = (dir.path().join("w0.json"), dir.path().join("w1.json"));
    let energy = |out: &std::path::Path, w: &str| -> f64 {
        let r = handover(&[
            "plan",
            "missions/mockup.toml",
            "--energy-weight",
            w,
            "--json",
            "--out",
            &arg(out),
        ]);
        assert_eq!(r.code, 0, "{}", r.stderr);
        let j: serde_json::Value = serde_json::from_str(&r.stdout).unwrap();
        j["energy"].as_f64().unwrap()
    };
    let (e0, e1) = (energy(&w0, "0"), energy(&w1, "0.01"));
    let stem = dir.path().join("fig");
    let r = handover(&[
        "plot",
        &arg(&w0),
        "--mission",
        "missions/mockup.toml",
        "--compare",
        &arg(&w1),
        "--out",
        &arg(&stem),
    ]);
    assert_eq!(r.code, 0, "{}\n{}", r.stdout, r.stderr);
    let (svg, png) = (stem.with_extension("svg"), stem.with_extension("png"));
    assert_eq!(r.stdout, format!("{}\n{}\n", arg(&svg), arg(&png)));
    let text = std::fs::read_to_string(&svg).unwrap();
    for needle in [
        "top view",
        "side view",
        "velocity [m/s] and limits",
        "energy profile",
    ] {
        assert_contains(&text, needle);
    }
    // The legend carries both plans' E, and the saving of the one with the energy term.
    assert_contains(
        &text,
        &format!("without the energy term (W = 0): E = {e0:.2}"),
    );
    let saving = (e1 / e0 - 1.0) * 100.0;
    assert!(saving < -5.0, "{e1} vs {e0}");
    assert_contains(
        &text,
        &format!("with the energy term (W = 0.01): E = {e1:.2} ({saving:+.0}%)"),
    );
    assert!(!text.contains("position error"), "a plan has no flight");
    // Three rows of panels 500 pixels high, under the title and the key.
    let (w, h) = png_size(&png);
    assert_eq!(w, 1500);
    assert!((1530..1600).contains(&h), "{h}");
    // A plan file needs its mission, and the right one.
    let r = handover(&["plot", &arg(&w0)]);
    assert_eq!(r.code, 2);
    assert_contains(&r.stderr, "a plan file needs its mission: --mission FILE");
    let r = handover(&["plot", &arg(&w0), "--mission", "missions/mockup-side.toml"]);
    assert_eq!(r.code, 2);
    assert_contains(&r.stderr, "the plan is for mission \"mockup\"");
}

/// The mock-up's site with another horizon.
fn mockup_at(horizon: f64) -> Mission {
    let text = std::fs::read_to_string(at("missions/mockup.toml")).unwrap();
    let text = text.replace("horizon = 23.0 ", &format!("horizon = {horizon:.1} "));
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("tight.toml");
    std::fs::write(&path, text).unwrap();
    let m = mission::load(&path).unwrap();
    assert_eq!(m.timing.horizon, horizon);
    m
}

#[test]
fn a_tight_horizon_is_met_by_choosing_the_timing() {
    // At 17 s the rest-to-rest legs of the guess need 22.6 s: the guess fails by 0.24 m, and
    // only a schedule that flies through the approach boxes without stopping satisfies it.
    let m = mockup_at(17.0);
    let p = plan(&m, &TrajSettings::default());
    assert!(p.guess.0 < -0.2, "the guess {}", p.guess.0);
    assert!(p.score.rho > 0.05, "rho {}", p.score.rho);
    assert_eq!(spec::score(&m, &p.trajectory.p).unwrap().rho, p.score.rho);
    // The vehicle model, checked again from the trajectory itself.
    assert!(p.trajectory.violations(&m).is_empty(), "{:?}", p.violations);
    let (vmax, amax) = (m.vehicle.max_velocity, m.vehicle.max_acceleration);
    for (v, a) in p.trajectory.v.iter().zip(&p.trajectory.a) {
        for j in 0..3 {
            assert!(v.to_array()[j].abs() <= vmax[j] + 1e-4);
            assert!(a.to_array()[j].abs() <= amax[j] + 1e-9);
        }
    }
    assert!(p.trajectory.v.last().unwrap().norm() < 1e-3);
}

#[test]
fn a_best_effort_plan_keeps_its_clearance() {
    // 13 s is below the lower bound (15.91 s): no plan meets the tasks. The best effort keeps
    // the safety margin (0.1 m) and fails the tasks by the least it found, which is still
    // better than the squeezed guess.
    let m = mockup_at(13.0);
    let s = TrajSettings::default();
    let p = plan(&m, &s);
    assert!(p.score.rho <= 0.0);
    assert!(
        p.score.safety >= s.safety_margin - 1e-6,
        "safety {} below the margin {}",
        p.score.safety,
        s.safety_margin
    );
    assert!(
        p.score.tasks >= p.guess.0 - 1e-6,
        "{} vs the guess {}",
        p.score.tasks,
        p.guess.0
    );
    assert!(
        p.weakest
            .as_deref()
            .is_some_and(|w| !w.starts_with("safety")),
        "{:?}",
        p.weakest
    );
    // A bigger margin is kept too, at the tasks' cost.
    let wide = plan(
        &m,
        &TrajSettings {
            safety_margin: 0.45,
            ..TrajSettings::default()
        },
    );
    assert!(wide.score.safety >= 0.45 - 1e-6, "{}", wide.score.safety);
}

#[test]
fn a_handover_box_reached_only_through_a_body_gets_a_plan_that_keeps_clear() {
    let m = mission::parse(&caged_mockup(), "caged.toml").unwrap();
    let s = TrajSettings::default();
    let p = plan(&m, &s);
    // Safety is a floor: the vehicle never enters the body or the cage to reach the box.
    assert!(
        p.score.safety >= s.safety_margin - 1e-6,
        "safety {}",
        p.score.safety
    );
    assert_eq!(spec::score(&m, &p.trajectory.p).unwrap(), p.score);
    assert!(p.trajectory.violations(&m).is_empty(), "{:?}", p.violations);
    // ho1 is served from just outside the cage: the wall (0.1 m) and the margin (0.1 m).
    let value = |name: &str| {
        p.score
            .schedule
            .iter()
            .find(|t| t.task.name(&m) == name && t.task.kind() != "end")
            .unwrap()
            .value
    };
    assert!(p.score.rho < 0.0);
    assert!(
        (value("ho1") - -0.2).abs() < 0.01,
        "ho1 at {}",
        value("ho1")
    );
    // Every other worker is still served: ho1's shortfall does not drag them down.
    assert!(value("ho2") > 0.1, "ho2 at {}", value("ho2"));
    assert!(value("rs1") > 0.1, "the refill at {}", value("rs1"));
    assert!(
        p.note.as_deref().is_some_and(
            |n| n.contains("no path from the start enters the handover box of \"ho1\"")
        ),
        "{:?}",
        p.note
    );
    assert!(
        p.weakest.as_deref().is_some_and(|w| w.contains("ho1")),
        "{:?}",
        p.weakest
    );
}

#[test]
fn the_bound_check_prints_is_below_every_horizon_a_plan_meets() {
    // The shipped missions and the tightest mock-up the planner meets.
    let mut cases: Vec<Mission> = missions()
        .iter()
        .map(|p| mission::load(p).unwrap())
        .collect();
    cases.push(mockup_at(16.5));
    for m in cases {
        let p = plan(&m, &TrajSettings::default());
        let bound = handover::tour::time_lower_bound(&m);
        assert!(p.score.rho > 0.0, "{}: rho {}", m.name, p.score.rho);
        assert!(
            bound <= m.timing.horizon,
            "{}: the bound {bound} exceeds a horizon that is met, {}",
            m.name,
            m.timing.horizon
        );
        // And it counts the legs, not only the dwells.
        let t = &m.timing;
        let dwells: f64 = p
            .score
            .schedule
            .iter()
            .map(|s| s.task.dwell(&m) as f64 * t.sample_time)
            .sum();
        assert!(bound > dwells, "{}: {bound} vs dwells {dwells}", m.name);
        // Leg by leg too: the schedule a satisfied plan flies gives every leg at least the
        // time its bound says (the schedule search starts from these), to within a sample.
        let legs = handover::tour::leg_bounds(&m, &p.tour.tour.stops);
        assert_eq!(legs.len(), p.score.schedule.len(), "{}", m.name);
        let mut free_from = 0;
        for (x, least) in p.score.schedule.iter().zip(&legs) {
            // The last leg ends at rest, at `T_N`.
            let to = match x.task {
                spec::Task::End(_) => t.n,
                _ => x.start,
            };
            let flown = (to - free_from) as f64 * t.sample_time;
            assert!(
                flown + t.sample_time >= *least - 1e-9,
                "{}: the leg to {} takes {flown} s, its bound {least} s",
                m.name,
                x.task.name(&m)
            );
            free_from = x.start + x.task.dwell(&m);
        }
        assert!(
            legs.iter().sum::<f64>() + dwells >= bound - 1e-9,
            "{}",
            m.name
        );
    }
}

#[test]
fn a_handover_redone_from_the_operators_side_of_its_box_counts_the_turn_back_through_the_approach()
{
    // A gust pushed the vehicle out of ho1's dwell: it is inside the handover box, on the
    // operator's side, and the approach box (the front, x < 1.0) has to be passed again.
    let m = load("mockup.toml");
    let at = |k0: usize| ReplanFrom {
        sample: k0,
        position: Enu::new(1.37, 0.0, 1.3),
        velocity: Enu::new(0.0, 0.0, 0.0),
        served: vec![false; m.operators.len()],
        tools: m.vehicle.tools_at_start,
    };
    let needs = at(0).needs(&m);
    // Without the approach the leg to ho1 would be nothing; it is at least the 0.37 m out to
    // the approach box, stopping there to turn back.
    let mut plain = m.clone();
    plain.operators[0].approach.clear();
    let without = at(0).needs(&plain);
    let turn = handover::tour::fastest(0.37, 0.0, 0.0, 1.1, 1.1);
    assert!(
        needs >= without + turn - 1e-9,
        "{needs} s against {without} s without the approach"
    );
    // Still a true lower bound: a plan meets the rest with 15.45 s left.
    let k0 = m.timing.n - (15.45 / m.timing.sample_time).round() as usize;
    let p = traj::replan(&m, &at(k0), None, &TrajSettings::default()).unwrap();
    assert!(p.score.rho > 0.0, "rho {}", p.score.rho);
    assert!(needs < 15.45, "{needs}");
}
