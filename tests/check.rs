//! `handover check`: every shipped mission passes, broken files get precise messages.

mod common;
use common::*;
use handover::mission;

#[test]
fn every_shipped_mission_is_valid_and_summarized() {
    let all = missions();
    assert!(
        all.len() >= 5,
        "missions/ holds the mock-up, three variants and a larger site"
    );
    for m in all {
        let r = handover(&["check".to_string(), arg(&m)]);
        assert_eq!(r.code, 0, "{}: {}", m.display(), r.stderr);
        assert_contains(&r.stdout, "samples of");
        assert_contains(&r.stdout, "mission time >=");
        assert_contains(&r.stdout, ": ok");
    }
}

#[test]
fn shipped_mockup_is_the_shared_reference_verbatim() {
    let ours = std::fs::read(at("missions/mockup.toml")).unwrap();
    // The reference lies beside the repository (`../shared`), where CI puts it too.
    let shared = at("../shared/missions/mockup.toml");
    match std::fs::read(&shared) {
        Ok(theirs) => assert_eq!(
            ours, theirs,
            "missions/mockup.toml differs from shared/missions/mockup.toml"
        ),
        Err(e) => common::skip(&format!(
            "no reference to compare missions/mockup.toml with: {}: {e}",
            shared.display()
        )),
    }
}

#[test]
fn shorthand_reproduces_the_mockup_boxes() {
    let explicit = mission::load(&at("missions/mockup.toml")).unwrap();
    // The mock-up's operators in shorthand: ho1 from the front, ho2 from either side.
    let front = std::fs::read_to_string(at("missions/mockup-front.toml")).unwrap();
    // ... with ho2 (the last operator) given the mock-up's side preference.
    let i = front.rfind("approach = [\"front\"]").unwrap();
    let text = format!("{}approach = [\"left\", \"right\"]\n", &front[..i]);
    let short = mission::parse(&text, "shorthand").unwrap();
    for (a, b) in explicit.operators.iter().zip(&short.operators) {
        let same = |x: &mission::Box3, y: &mission::Box3| {
            let d = (x.min - y.min).norm() + (x.max - y.max).norm() + (x.yaw - y.yaw).abs();
            assert!(d < 1e-9, "{}: {x:?} != {y:?}", a.name);
        };
        same(a.body.as_ref().unwrap(), b.body.as_ref().unwrap());
        same(&a.handover, &b.handover);
        same(a.behind.as_ref().unwrap(), b.behind.as_ref().unwrap());
        assert_eq!(a.approach.len(), b.approach.len(), "{}", a.name);
        for (x, y) in a.approach.iter().zip(&b.approach) {
            same(&x.region, &y.region);
        }
        assert!(b.derived.contains(&"handover") && b.derived.contains(&"approach"));
    }
}

#[test]
fn explain_prints_derived_boxes() {
    let r = handover(&["check", "--explain", "missions/mockup-top.toml"]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    assert_contains(&r.stdout, "approach top");
    assert_contains(&r.stdout, "min [1, -0.3, 1.5]");
    assert_contains(&r.stdout, "(derived)");
}

/// A file with ten different mistakes gets ten messages, each at its line and field.
#[test]
fn ten_mistakes_ten_messages() {
    let r = handover(&["check", "tests/data/ten-mistakes.toml"]);
    assert_eq!(r.code, 2, "bad input exits 2\n{}", r.stderr);
    let f = "tests/data/ten-mistakes.toml";
    let expected = [
        format!("{f}:7:11: timing.horizon: 23.02 s is not a whole number of samples of 0.05 s"),
        "fix: use a multiple of sample_time, e.g. 23 or 23.05".to_string(),
        format!("{f}:9:15: timing.refill_time: must be a positive number of seconds, not -3"),
        format!("{f}:10:1: timing.approach_windw: unknown key `approach_windw` in timing"),
        "fix: did you mean `approach_window`?".to_string(),
        format!("{f}:14:9: vehicle.start: the start [9, 2, 1] is not inside the workspace (by 5.500 m)"),
        format!("{f}:15:16: vehicle.max_velocity: the z limit must be a positive number of m/s, not 0"),
        format!("{f}:17:12: vehicle.capacity: the vehicle must carry at least 1 tool, not 0"),
        format!("{f}:25:7: obstacles[0].min: min.x = 0.2 is not below max.x = -0.2"),
        format!("{f}:34:8: operators[0].name: the name \"ho1\" is already used by stations[0]"),
        format!("{f}:40:13: operators[1].approach[0]: unknown approach side \"frnt\""),
        "fix: did you mean \"front\"?".to_string(),
        format!("{f}:41:12: operators[1].handover: the handover box of \"ho2\" is not inside the workspace"),
    ];

    for e in &expected {
        assert_contains(&r.stderr, e);
    }
    assert_contains(&r.stderr, "10 problems found");
    assert_eq!(
        r.stderr.matches("\n  fix: ").count(),
        10,
        "every problem comes with a fix\n{}",
        r.stderr
    );
    assert!(r.stdout.is_empty());
}

#[test]
fn syntax_errors_point_at_the_line() {
    let (_d, p) = temp_file("bad.toml", "name = \"x\"\n[timing\nhorizon = 1\n");
    let r = handover(&["check".to_string(), arg(&p)]);
    assert_eq!(r.code, 2);
    assert_contains(&r.stderr, "bad.toml:2:");
    assert_contains(&r.stderr, "not valid TOML");
}

#[test]
fn missing_and_mistyped_fields_are_named() {
    let text = std::fs::read_to_string(at("missions/mockup.toml")).unwrap();
    let (_d, p) = temp_file(
        "m.toml",
        &text.replace("capacity = 1", "capacity = \"one\""),
    );
    let r = handover(&["check".to_string(), arg(&p)]);
    assert_eq!(r.code, 2);
    assert_contains(
        &r.stderr,
        "m.toml:18:12: vehicle.capacity: invalid type: string \"one\", expected i64",
    );
    let (_d, p) = temp_file("m.toml", &text.replace("horizon = 23.0", ""));
    let r = handover(&["check".to_string(), arg(&p)]);
    assert_eq!(r.code, 2);
    assert_contains(&r.stderr, "missing field `horizon`");
}

#[test]
fn exit_codes_follow_the_table() {
    assert_eq!(handover(&["check", "missions/mockup.toml"]).code, 0);
    // Unreadable file: bad input, 2, naming the file (as for every command).
    let r = handover(&["check", "missions/no-such-file.toml"]);
    assert_eq!(r.code, 2);
    assert_contains(
        &r.stderr,
        "cannot read mission file missions/no-such-file.toml",
    );
    // Usage error: 2.
    assert_eq!(handover(&["check"]).code, 2);
    assert_eq!(handover(&["no-such-command"]).code, 2);
    // Help is success.
    let r = handover(&["check", "--help"]);
    assert_eq!(r.code, 0);
    assert_contains(&r.stdout, "Examples:");
}

#[test]
fn dwells_that_cannot_fit_are_reported_with_numbers() {
    let text = std::fs::read_to_string(at("missions/mockup.toml")).unwrap();
    let (_d, p) = temp_file("m.toml", &text.replace("horizon = 23.0", "horizon = 8.0"));
    let r = handover(&["check".to_string(), arg(&p)]);
    assert_eq!(r.code, 2);
    assert_contains(&r.stderr, "the dwells alone need 9.00 s (2 handover(s) of 3 s and 1 refill(s) of 3 s) but the horizon is 8 s");
}

#[test]
fn start_inside_a_keep_out_region_is_refused() {
    let text = std::fs::read_to_string(at("missions/mockup.toml")).unwrap();
    let (_d, p) = temp_file(
        "m.toml",
        &text.replace("start = [0.5, 2.0, 1.0]", "start = [2.5, 0.0, 1.0]"),
    );
    let r = handover(&["check".to_string(), arg(&p)]);
    assert_eq!(r.code, 2);
    assert_contains(
        &r.stderr,
        "vehicle.start: the start [2.5, 0, 1] is inside the behind region of \"ho1\"",
    );
}

#[test]
fn no_station_and_no_operator_are_reported() {
    let text = std::fs::read_to_string(at("missions/mockup.toml")).unwrap();
    let cut = text.find("[[stations]]").unwrap();
    let (_d, p) = temp_file("m.toml", &text[..cut]);
    let r = handover(&["check".to_string(), arg(&p)]);
    assert_eq!(r.code, 2);
    assert_contains(&r.stderr, "the mission has no refill station");
    assert_contains(&r.stderr, "the mission has no operator");
}

#[test]
fn the_format_reference_documents_every_key() {
    let doc = std::fs::read_to_string(at("docs/mission-format.md")).unwrap();
    for path in mission::key_paths() {
        let last = path.rsplit('.').next().unwrap();
        assert!(
            doc.contains(&format!("`{last}`"))
                || doc.contains(&format!(" {last}`"))
                || doc.contains(&format!("[{last}]")),
            "docs/mission-format.md does not mention `{path}`"
        );
    }
}

/// A site that can never be flown: every mistake gets its message at its line, in one run.
#[test]
fn unflyable_site_every_mistake_at_its_line() {
    let f = "tests/data/unflyable.toml";
    let r = handover(&["check", f]);
    assert_eq!(r.code, 2, "bad input exits 2\n{}", r.stderr);
    let expected = [
        format!("{f}:12:9: vehicle.start: the start [-3, 0, 1] is inside the behind region of \"ho2\" (0.500 m deep)"),
        "  fix: move the start out of the behind region of \"ho2\"".to_string(),
        format!("{f}:31:1: stations[0]: station \"rs1\" lies entirely inside obstacle \"container\", which the vehicle must never enter"),
        "  fix: move the box clear of the obstacle".to_string(),
        format!("{f}:39:11: operators[0].heading: heading = 180 is more than a full turn (2π rad): headings are radians"),
        "  fix: did you mean 3.1416 rad (180°)? or write heading_deg = 180".to_string(),
        format!("{f}:46:12: operators[1].handover: the handover box of \"ho1\" lies entirely inside the body of \"ho1\", which the vehicle must never enter"),
        "  fix: move the box out of the body of \"ho1\", or correct that region's bounds".to_string(),
        format!("{f}:53:12: operators[2].handover: the handover box of \"ho2\" lies entirely inside the behind region of \"ho1\", which the vehicle must never enter"),
        "  fix: move the box out of the behind region of \"ho1\", or correct that region's bounds".to_string(),
        format!("{f}: 5 problems found"),
    ];
    // Exactly these lines, in file order.
    let got: Vec<&str> = r.stderr.lines().collect();
    assert_eq!(got, expected, "\n{}", r.stderr);
    assert!(r.stdout.is_empty());
}

/// `heading_deg = 90` is `heading = pi/2`: the same boxes, turned ones (30°) included.
#[test]
fn heading_deg_gives_the_same_boxes_as_heading() {
    let text = std::fs::read_to_string(at("missions/mockup-front.toml")).unwrap();
    let ho1 = "heading = 3.141592653589793";
    assert!(text.contains(ho1));
    for (rad, deg) in [
        ("heading = 1.5707963267948966", "heading_deg = 90"),
        ("heading = 0.5235987755982988", "heading_deg = 30"),
    ] {
        let (_a, a) = temp_file("site.toml", &text.replacen(ho1, rad, 1));
        let (_b, b) = temp_file("site.toml", &text.replacen(ho1, deg, 1));
        let ra = handover(&["check".to_string(), "--explain".to_string(), arg(&a)]);
        let rb = handover(&["check".to_string(), "--explain".to_string(), arg(&b)]);
        assert_eq!(ra.code, 0, "{}", ra.stderr);
        assert_eq!(rb.code, 0, "{}", rb.stderr);
        // Everything but the last line (`PATH: ok`) is the same.
        let body = |s: &str| {
            s.lines()
                .filter(|l| !l.ends_with(": ok"))
                .collect::<Vec<_>>()
                .join("\n")
        };
        assert_eq!(body(&ra.stdout), body(&rb.stdout), "{rad} / {deg}");
        assert_contains(&rb.stdout, "(derived)");
        let (ma, mb) = (mission::load(&a).unwrap(), mission::load(&b).unwrap());
        assert_eq!(ma.operators, mb.operators, "{rad} / {deg}");
    }
}

/// A horizon below the lower bound `check` prints: the mission cannot be satisfied, exit 3,
/// said at the horizon's line; the file is still a valid mission for the other commands.
#[test]
fn a_horizon_below_the_lower_bound_exits_3_at_its_line() {
    let text = std::fs::read_to_string(at("missions/mockup.toml")).unwrap();
    assert!(text.contains("\nhorizon = 23.0 "));
    let (_d, p) = temp_file(
        "m.toml",
        &text.replacen("horizon = 23.0", "horizon = 12.0", 1),
    );
    let r = handover(&["check".to_string(), arg(&p)]);
    assert_eq!(r.code, 3, "{}", r.stderr);
    let f = arg(&p);
    assert_eq!(
        r.stderr,
        format!(
            "{f}:8:11: timing.horizon: the horizon 12 s is below the lower bound on the mission time, 15.91 s: the mission cannot be satisfied\n  \
             fix: lengthen the horizon to at least 15.95 s, or shorten the dwells, raise the vehicle's limits or bring the boxes closer to the start\n"
        )
    );
    // The summary is still printed, with its bound, but not "ok".
    assert_contains(&r.stdout, "mission time >= 15.91 s");
    assert!(!r.stdout.contains(": ok"), "{}", r.stdout);
    // Not a parse error: other commands load the mission.
    let r = handover(&["spec".to_string(), arg(&p)]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    // At the horizon the fix suggests, check passes.
    let (_d, p) = temp_file(
        "m.toml",
        &text.replacen("horizon = 23.0", "horizon = 15.95", 1),
    );
    let r = handover(&["check".to_string(), arg(&p)]);
    assert_eq!(r.code, 0, "{}", r.stderr);
}

#[test]
fn a_box_no_path_enters_is_valid_but_warned_of() {
    // ho1's box caged by walls that reach back to ho1's body: the file is valid and may still
    // be planned (best effort), but check says which box the vehicle cannot reach.
    let (_d, p) = temp_file("caged.toml", &caged_mockup());
    let r = handover(&["check".to_string(), arg(&p)]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    assert_contains(
        &r.stderr,
        &format!(
            "{}: warning: no path from the start enters the handover box of \"ho1\"",
            arg(&p)
        ),
    );
    assert!(r.stdout.ends_with(": ok\n"), "{}", r.stdout);
    // The shipped missions have no such warning.
    let r = handover(&["check".to_string(), arg(&at("missions/mockup.toml"))]);
    assert!(!r.stderr.contains("warning"), "{}", r.stderr);
}

#[test]
fn a_file_that_is_not_utf8_is_named_with_the_byte_where_it_stops_being() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("bad.toml");
    std::fs::write(&p, b"name = \"x\xff\"\n").unwrap();
    for cmd in ["check", "tour", "plan", "eval"] {
        let mut args = vec![cmd.to_string(), arg(&p)];
        if cmd == "eval" {
            args.push("t.csv".into());
        }
        let r = handover(&args);
        assert_eq!(r.code, 2, "{cmd}: {}", r.stderr);
        assert_contains(
            &r.stderr,
            &format!(
                "cannot read mission file {}: it is not UTF-8 text (byte 9 is not)",
                arg(&p)
            ),
        );
    }
}
