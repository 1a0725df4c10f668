//! The pictures against their geometry: nothing of the data is drawn outside its panel.

use super::output::{encode_png, raster, Raster};
use super::*;
use crate::coord::Enu;
use std::f64::consts::TAU;

fn mockup() -> Mission {
    let text = std::fs::read_to_string("missions/mockup.toml").unwrap();
    crate::mission::parse(&text, "mockup.toml").unwrap()
}

/// A deterministic noise in [-1, 1] (a linear congruential generator).
struct Noise(u64);

impl Noise {
    fn next(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    }
}

/// A smooth trajectory of `n` accelerations from `start` (at rest): `p = A (1 - cos wt)` on
/// each axis, inside the mock-up's workspace from its start; `stretch` scales the periods.
fn smooth(m: &Mission, start: Enu, n: usize, stretch: f64) -> Trajectory {
    let dt = m.timing.sample_time;
    let axis = |amplitude: f64, period: f64, t: f64| {
        let w = TAU / (period * stretch);
        amplitude * w * w * (w * t).cos()
    };
    let accel: Vec<Enu> = (0..n)
        .map(|k| {
            let t = k as f64 * dt;
            Enu::new(axis(1.2, 9.0, t), axis(-1.5, 11.0, t), axis(0.3, 5.0, t))
        })
        .collect();
    Trajectory::integrate(start, dt, &accel)
}

/// What a log with a noisy estimate gives: the plan's positions with a centimetre of noise,
/// its velocities with 5 cm/s, accelerations differentiated from them. It leaves the
/// workspace at the end (a flight blown off its course), far beyond the views' margins.
fn noisy(m: &Mission, plan: &Trajectory) -> Trajectory {
    let dt = m.timing.sample_time;
    let mut rng = Noise(7);
    let mut jitter = |x: &[Enu], by: f64| -> Vec<Enu> {
        x.iter()
            .map(|p| *p + Enu::new(rng.next(), rng.next(), rng.next()) * by)
            .collect()
    };
    let mut p = jitter(&plan.p, 0.01);
    let v = jitter(&plan.v, 0.05);
    let n = p.len();
    for (i, q) in p.iter_mut().enumerate().skip(n - 40) {
        *q = *q + Enu::new(0.1, 0.0, 0.05) * (i + 40 - n) as f64;
    }
    let mut a: Vec<Enu> = v.windows(2).map(|w| (w[1] - w[0]) * (1.0 / dt)).collect();
    a.push(Enu::default());
    Trajectory { dt, p, v, a }
}

/// A flight with a replan, a noisy estimate and its monitor, to the horizon.
fn flight_figure() -> Figure {
    let m = mockup();
    let n = m.timing.n;
    let dt = m.timing.sample_time;
    let plan = smooth(&m, m.vehicle.start, n, 1.0);
    let k = 160;
    let replan = smooth(&m, plan.p[k], n - k, 0.8);
    let flown = noisy(&m, &plan);
    let mut rng = Noise(11);
    let score = crate::spec::score(&m, &flown.p).unwrap();
    Figure {
        title: "a noisy flight".into(),
        plans: vec![
            PlannedPath {
                label: "plan 1".into(),
                t0: 0.0,
                traj: plan.clone(),
            },
            PlannedPath {
                label: "replan 2 at 8.00 s".into(),
                t0: k as f64 * dt,
                traj: replan,
            },
        ],
        flown: Some(FlownPath {
            rho: Some(score.rho),
            interval: (score.rho, score.rho),
            energy: flown.energy(),
            traj: flown.clone(),
        }),
        score,
        error: (0..=n)
            .map(|k| (k as f64 * dt, 0.05 + 0.04 * rng.next()))
            .collect(),
        monitor: (0..=n)
            .map(|k| MonitorPoint {
                t: k as f64 * dt,
                lo: Some(-0.5 + 0.1 * rng.next()),
                hi: Some(0.8 + 0.1 * rng.next()),
                predicted: Some(0.1 + 0.2 * rng.next()),
            })
            .collect(),
        energy: Some([
            ("without".into(), plan.clone(), 0.0),
            ("with".into(), smooth(&m, m.vehicle.start, n, 1.2), 0.0),
        ]),
        halts: vec![Halt {
            kind: crate::review::HaltKind::Held,
            t: Some(20.0),
            p: Some(flown.p[400]),
            why: "the link was lost".into(),
        }],
        fleet: None,
        mission: m,
    }
}

/// The colours of the data: every curve and path but the near-black ones (the text's
/// colour, anti-aliased).
fn data_colours(f: &Figure) -> Vec<[u8; 3]> {
    let mut v: Vec<[u8; 3]> = series::time_panels(f)
        .iter()
        .flat_map(|p| p.lines.iter().map(|l| rgb(l.color)))
        .collect();
    v.extend((0..f.plans.len()).map(|i| rgb(draw::plan_colour(i))));
    v.extend([rgb(draw::FLOWN), rgb(draw::HALT)]);
    v.retain(|c| c.iter().any(|x| *x > 60));
    v.sort_unstable();
    v.dedup();
    v
}

fn rgb(c: plotters::style::RGBColor) -> [u8; 3] {
    [c.0, c.1, c.2]
}

#[test]
fn no_curve_or_path_is_drawn_outside_its_panel_in_the_png() {
    let f = flight_figure();
    let Raster {
        rgb,
        size: (w, h),
        layout,
    } = raster(&f).unwrap();
    // The key under the title shows each path's colour too.
    let areas: Vec<&draw::Area> = layout.panels.iter().chain([&layout.key]).collect();
    // PLOT_TEST_PNG=FILE writes the picture tested, to look at.
    if let Some(p) = std::env::var_os("PLOT_TEST_PNG") {
        encode_png(&rgb, (w, h), std::path::Path::new(&p)).unwrap();
        eprintln!("{layout:?}");
    }
    let colours = data_colours(&f);
    assert!(colours.len() >= 6, "{colours:?}");
    // A stroke 2 pixels wide reaches a pixel past the line; the area's far edge is its last
    // pixel plus one.
    let inside = |x: i32, y: i32| {
        areas.iter().any(|(xs, ys)| {
            xs.start - 2 <= x && x <= xs.end + 2 && ys.start - 2 <= y && y <= ys.end + 2
        })
    };
    let mut outside = Vec::new();
    for (i, px) in rgb.chunks(3).enumerate() {
        let (x, y) = ((i % w as usize) as i32, (i / w as usize) as i32);
        if colours.iter().any(|c| c[..] == px[..]) && !inside(x, y) {
            outside.push((x, y, [px[0], px[1], px[2]]));
        }
    }
    assert!(
        outside.is_empty(),
        "{} pixels of data outside the panels, e.g. {:?}",
        outside.len(),
        &outside[..outside.len().min(10)]
    );
}

#[test]
fn a_fleets_picture_draws_each_vehicle_in_its_colour_and_the_separation_it_flew() {
    let m = mockup();
    let n = m.timing.n;
    let a = smooth(&m, m.vehicle.start, n, 1.0);
    let b = smooth(&m, m.vehicle.start + Enu::new(-1.5, 0.5, 0.0), n, 1.3);
    let d = 0.8;
    let fig = Figure {
        title: "fleet".into(),
        mission: m.clone(),
        plans: Vec::new(),
        flown: None,
        score: crate::spec::score(&m, &a.p).unwrap(),
        error: Vec::new(),
        monitor: Vec::new(),
        energy: None,
        halts: Vec::new(),
        fleet: Some(FleetTracks {
            tracks: vec![
                Track {
                    name: "uav1".into(),
                    p: a.p.clone(),
                    error: vec![(0.0, 0.01), (1.0, 0.02)],
                },
                Track {
                    name: "uav2".into(),
                    p: b.p.clone(),
                    error: Vec::new(),
                },
            ],
            separation: d,
            flown: true,
        }),
    };
    // The separation plotted is Sep's: its least value, at its time.
    let curves = fig.curves();
    let sep = curves
        .iter()
        .find(|c| c.panel.starts_with("separation of each pair"))
        .expect("a separation panel");
    assert_eq!(sep.name, "uav1–uav2");
    let (want, k, _) = crate::spec::fleet::separation(&[&a.p, &b.p], d).unwrap();
    let least = sep
        .points
        .iter()
        .copied()
        .min_by(|x, y| x.1.total_cmp(&y.1))
        .unwrap();
    assert!(
        (least.1 - want).abs() < 1e-12,
        "{least:?} against Sep {want}"
    );
    assert!((least.0 - k as f64 * m.timing.sample_time).abs() < 1e-9);
    assert!(curves
        .iter()
        .any(|c| c.panel.starts_with("safety") && c.name == "uav2"));
    // Each vehicle's path in its colour in the top view, and in the key.
    let Raster {
        rgb: pixels,
        size,
        layout,
    } = raster(&fig).unwrap();
    let (xs, ys) = &layout.panels[0];
    let count = |c: plotters::style::RGBColor,
                 (xs, ys): (&std::ops::Range<i32>, &std::ops::Range<i32>)| {
        pixels
            .chunks(3)
            .enumerate()
            .filter(|(i, px)| {
                let (x, y) = ((i % size.0 as usize) as i32, (i / size.0 as usize) as i32);
                xs.contains(&x) && ys.contains(&y) && px[..] == rgb(c)[..]
            })
            .count()
    };
    for i in 0..2 {
        let c = fleet::vehicle_colour(i);
        assert!(
            count(c, (xs, ys)) > 50,
            "vehicle {i}'s path in the top view"
        );
        assert!(
            count(c, (&layout.key.0, &layout.key.1)) > 10,
            "vehicle {i} in the key"
        );
    }
    let text: Vec<String> = key::entries(&fig).into_iter().map(|e| e.text).collect();
    assert!(text.contains(&"uav1 flown".to_string()) && text.contains(&"uav2 flown".to_string()));
}
