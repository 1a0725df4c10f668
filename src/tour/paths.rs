//! Obstacle-free paths between two points of a site: a visibility graph.
//!
//! Obstacles, operator bodies and behind regions are inflated by a clearance (default
//! 0.25 m) and the workspace is shrunk by it. Waypoints are the corners of the inflated boxes'
//! footprints, at every height where something happens on the site (box bottoms and tops, task
//! points, the start), kept where they are inside the shrunk workspace and outside every
//! inflated box. Two points see each other when the segment between them enters no inflated
//! box; the path minimizes the summed rest-to-rest time of its straight legs
//! ([`super::leg_time`]) by Dijkstra's algorithm.
//!
//! A path around boxes may in truth slide along an edge between two corners; restricting
//! turns to corners makes it a little longer, never unsafe. An end point that lies within the
//! clearance of a box (a task box next to a body) is allowed to leave that box's margin, but
//! never to enter the box itself.

use super::leg_time;
use crate::coord::Enu;
use crate::mission::{Box3, Mission};
use std::collections::BinaryHeap;

/// The clearance from obstacles, bodies and behind regions, metres.
pub const DEFAULT_CLEARANCE: f64 = 0.25;

/// A path: its points from start to end, length and rest-to-rest time.
#[derive(Clone, Debug, PartialEq)]
pub struct Path {
    /// The points, first the start, last the end.
    pub points: Vec<Enu>,
    /// Length, metres.
    pub length: f64,
    /// Time of rest-to-rest legs along it, seconds.
    pub time: f64,
}

/// The site's visibility graph.
#[derive(Clone, Debug)]
pub struct Planner {
    raw: Vec<Box3>,
    inflated: Vec<Box3>,
    waypoints: Vec<Enu>,
    /// `visible[i * w + j]` between waypoints `i` and `j`.
    visible: Vec<bool>,
    vmax: [f64; 3],
    amax: [f64; 3],
    inner: Box3,
}

fn inflate(b: &Box3, by: f64) -> Box3 {
    let d = Enu::new(by, by, by);
    Box3 {
        min: b.min - d,
        max: b.max + d,
        yaw: b.yaw,
    }
}

/// Whether the segment `a -> b` passes through the interior of `bx` (slab test in the box's
/// frame; touching a face does not count).
pub fn crosses(bx: &Box3, a: Enu, b: Enu) -> bool {
    let to_frame = |p: Enu| {
        if bx.yaw == 0.0 {
            return p;
        }
        let c = bx.center();
        let (s, co) = bx.yaw.sin_cos();
        let (dx, dy) = (p.x - c.x, p.y - c.y);
        Enu::new(c.x + co * dx + s * dy, c.y - s * dx + co * dy, p.z)
    };
    let (pa, pb) = (to_frame(a).to_array(), to_frame(b).to_array());
    let (lo, hi) = (bx.min.to_array(), bx.max.to_array());
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    for j in 0..3 {
        let d = pb[j] - pa[j];
        if d.abs() < 1e-15 {
            if pa[j] <= lo[j] + 1e-9 || pa[j] >= hi[j] - 1e-9 {
                return false;
            }
        } else {
            let (mut u, mut v) = ((lo[j] - pa[j]) / d, (hi[j] - pa[j]) / d);
            if u > v {
                std::mem::swap(&mut u, &mut v);
            }
            t0 = t0.max(u);
            t1 = t1.min(v);
        }
    }
    (t1 - t0) * (b - a).norm() > 1e-9
}

impl Planner {
    /// The visibility graph of mission `m` with `clearance` metres around every keep-out box.
    pub fn new(m: &Mission, clearance: f64) -> Self {
        let raw: Vec<Box3> = m.keep_out().into_iter().map(|(_, b)| b).collect();
        let inflated: Vec<Box3> = raw.iter().map(|b| inflate(b, clearance)).collect();
        let inner = inflate(&m.workspace, -clearance);
        let mut heights: Vec<f64> = vec![m.vehicle.start.z];
        for b in &inflated {
            heights.push(b.min.z);
            heights.push(b.max.z);
        }
        for op in &m.operators {
            heights.push(op.handover.center().z);
            heights.extend(op.approach.iter().map(|a| a.region.center().z));
        }
        heights.extend(m.stations.iter().map(|s| s.region.center().z));
        let heights: Vec<f64> = {
            let mut h: Vec<f64> = heights
                .into_iter()
                .map(|z| z.clamp(inner.min.z, inner.max.z))
                .collect();
            h.sort_by(f64::total_cmp);
            h.dedup_by(|a, b| (*a - *b).abs() < 1e-6);
            h
        };
        let mut waypoints = Vec::new();
        for b in &inflated {
            // Footprint corners pushed out a hair so that legs along faces stay outside.
            let grown = inflate(b, 1e-4);
            let c = grown.corners();
            for corner in &c[..4] {
                for &z in &heights {
                    let p = Enu::new(corner.x, corner.y, z);
                    let free = inflated.iter().all(|o| o.robustness(p) < 0.0);
                    if free && inner.robustness(p) >= 0.0 {
                        waypoints.push(p);
                    }
                }
            }
        }
        let w = waypoints.len();
        let mut visible = vec![false; w * w];
        for i in 0..w {
            for j in i + 1..w {
                let ok = !inflated
                    .iter()
                    .any(|b| crosses(b, waypoints[i], waypoints[j]));
                visible[i * w + j] = ok;
                visible[j * w + i] = ok;
            }
        }
        Planner {
            raw,
            inflated,
            waypoints,
            visible,
            vmax: m.vehicle.max_velocity,
            amax: m.vehicle.max_acceleration,
            inner,
        }
    }

    /// Per box, whether one of the end points `ends` lies in its margin (so the box is tested
    /// uninflated for segments from or to them).
    fn relaxed(&self, ends: &[Enu]) -> Vec<bool> {
        self.inflated
            .iter()
            .map(|bx| ends.iter().any(|&p| bx.robustness(p) >= 0.0))
            .collect()
    }

    /// Whether the segment `a -> b` is free; `relax[i]` tests box `i` uninflated (an end point
    /// lies in its margin).
    fn free(&self, a: Enu, b: Enu, relax: &[bool]) -> bool {
        self.inflated
            .iter()
            .zip(&self.raw)
            .zip(relax)
            .all(|((inf, raw), r)| !crosses(if *r { raw } else { inf }, a, b))
    }

    /// The quickest path from `a` to `b`, or `None` when the site separates them.
    pub fn path(&self, a: Enu, b: Enu) -> Option<Path> {
        let relax = self.relaxed(&[a, b]);
        let time = |p: Enu, q: Enu| leg_time((q - p).to_array(), self.vmax, self.amax);
        if self.free(a, b, &relax) {
            return Some(Path {
                points: vec![a, b],
                length: (b - a).norm(),
                time: time(a, b),
            });
        }
        let w = self.waypoints.len();
        // Nodes: 0..w waypoints, w = a, w + 1 = b.
        let from_a: Vec<bool> = self
            .waypoints
            .iter()
            .map(|&p| self.free(a, p, &relax))
            .collect();
        let to_b: Vec<bool> = self
            .waypoints
            .iter()
            .map(|&p| self.free(p, b, &relax))
            .collect();
        let point = |i: usize| {
            if i < w {
                self.waypoints[i]
            } else if i == w {
                a
            } else {
                b
            }
        };
        let mut dist = vec![f64::INFINITY; w + 2];
        let mut prev = vec![usize::MAX; w + 2];
        let mut heap = BinaryHeap::new();
        dist[w] = 0.0;
        heap.push(Entry(0.0, w));
        while let Some(Entry(d, u)) = heap.pop() {
            if d > dist[u] {
                continue;
            }
            if u == w + 1 {
                break;
            }
            let pu = point(u);
            for v in 0..w + 2 {
                let ok = match (u, v) {
                    _ if u == v => false,
                    (_, v) if v == w => false,
                    (u, v) if u == w && v == w + 1 => false,
                    (u, v) if u == w => from_a[v],
                    (u, v) if v == w + 1 => to_b[u],
                    (u, v) => self.visible[u * w + v],
                };
                if !ok {
                    continue;
                }
                let nd = d + time(pu, point(v));
                if nd < dist[v] {
                    dist[v] = nd;
                    prev[v] = u;
                    heap.push(Entry(nd, v));
                }
            }
        }
        if !dist[w + 1].is_finite() {
            return None;
        }
        let mut points = vec![b];
        let mut u = w + 1;
        while prev[u] != usize::MAX {
            u = prev[u];
            points.push(point(u));
        }
        points.reverse();
        let length = points.windows(2).map(|s| (s[1] - s[0]).norm()).sum();
        Some(Path {
            points,
            length,
            time: dist[w + 1],
        })
    }

    /// The point the vehicle can reach from `a` that comes closest to box `target` (greatest
    /// robustness `r_target`): `target`'s own centre when a path reaches it, else the best of
    /// the waypoints that paths from `a` reach, and `a` itself. `None` only when `a` itself
    /// keeps no clearance and sees no waypoint.
    pub fn nearest_reachable(&self, a: Enu, target: &Box3) -> Option<Enu> {
        let c = target.center();
        if self.path(a, c).is_some() {
            return Some(c);
        }
        let relax = self.relaxed(&[a]);
        let w = self.waypoints.len();
        let mut seen: Vec<bool> = self
            .waypoints
            .iter()
            .map(|&p| self.free(a, p, &relax))
            .collect();
        let mut stack: Vec<usize> = (0..w).filter(|i| seen[*i]).collect();
        while let Some(u) = stack.pop() {
            for (v, s) in seen.iter_mut().enumerate() {
                if !*s && self.visible[u * w + v] {
                    *s = true;
                    stack.push(v);
                }
            }
        }
        self.waypoints
            .iter()
            .zip(&seen)
            .filter(|(_, s)| **s)
            .map(|(p, _)| *p)
            .chain(self.clear(a).then_some(a))
            .max_by(|p, q| target.robustness(*p).total_cmp(&target.robustness(*q)))
    }

    /// Whether `p` keeps the clearance (inside the shrunk workspace, outside every inflated
    /// box).
    pub fn clear(&self, p: Enu) -> bool {
        self.inner.robustness(p) >= 0.0 && self.inflated.iter().all(|b| b.robustness(p) < 0.0)
    }
}

/// A heap entry ordered by smallest time first.
#[derive(PartialEq)]
struct Entry(f64, usize);

impl Eq for Entry {}

impl PartialOrd for Entry {
    fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(other))
    }
}

impl Ord for Entry {
    fn cmp(&self, other: &Self) -> std::cmp::Ordering {
        other.0.total_cmp(&self.0).then(other.1.cmp(&self.1))
    }
}
