//! Paired comparisons of planners on the same maps (`paired.md` beside `table.md`).
//!
//! Two planners run on the same maps differ far less from each other than the maps differ among
//! themselves, so the per-map difference of their travel lengths is the quantity to read: its
//! mean, its standard error (`sd / sqrt(n)`, sample standard deviation), the mean as a share of
//! the second planner's mean, and on how many maps the first is shorter, equal (within
//! [`EQUAL_M`]) or longer. The project's reading rule (models/MODEL_CARD.md) calls a planner
//! shorter than another only where the mean difference is negative by more than two standard
//! errors; such cells are marked.

use super::EpisodeRecord;
use super::report::{kinds_in_order, planners_in_order};
use std::collections::HashMap;
use std::fmt::Write as _;

/// Travel lengths closer than this (metres) count as equal: the same route (the CSV keeps
/// millimetres).
pub const EQUAL_M: f64 = 1e-3;

/// The standard errors beyond which the reading rule calls a difference real.
pub const RULE_SE: f64 = 2.0;

/// The paired difference of planner `a` minus planner `b` over the maps both ran.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Paired {
    pub n: usize,
    /// Mean of `a - b` (m).
    pub mean: f64,
    /// Standard error of that mean (m); NaN for fewer than two maps.
    pub se: f64,
    /// `mean` as a share of `b`'s mean travel on the same maps (percent).
    pub percent: f64,
    pub shorter: usize,
    pub equal: usize,
    pub longer: usize,
}

impl Paired {
    /// From the pairs (travel of `a`, travel of `b`); `None` when there are none.
    pub fn of(pairs: &[(f64, f64)]) -> Option<Paired> {
        let n = pairs.len();
        if n == 0 {
            return None;
        }
        let d: Vec<f64> = pairs.iter().map(|(a, b)| a - b).collect();
        let mean = d.iter().sum::<f64>() / n as f64;
        let se = if n > 1 {
            (d.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64 / n as f64).sqrt()
        } else {
            f64::NAN
        };
        let base = pairs.iter().map(|p| p.1).sum::<f64>() / n as f64;
        let percent = if base > 0.0 { 100.0 * mean / base } else { 0.0 };
        let shorter = d.iter().filter(|&&x| x < -EQUAL_M).count();
        let longer = d.iter().filter(|&&x| x > EQUAL_M).count();
        Some(Paired {
            n,
            mean,
            se,
            percent,
            shorter,
            equal: n - shorter - longer,
            longer,
        })
    }

    /// The mean in standard errors (NaN without one; 0 when every map is equal).
    pub fn z(&self) -> f64 {
        if self.se > 0.0 {
            self.mean / self.se
        } else if self.se == 0.0 && self.mean == 0.0 {
            0.0
        } else {
            f64::NAN
        }
    }

    /// Whether the reading rule calls `a` shorter (or longer) than `b`: beyond [`RULE_SE`].
    pub fn decided(&self) -> bool {
        self.z().abs() > RULE_SE
    }
}

/// `a` minus `b` on the maps of `kind` (all kinds when `None`) that both ran.
pub fn paired(recs: &[EpisodeRecord], a: &str, b: &str, kind: Option<&str>) -> Option<Paired> {
    let of = |p: &str| -> HashMap<&str, f64> {
        recs.iter()
            .filter(|r| r.planner == p && kind.is_none_or(|k| r.kind == k))
            .map(|r| (r.map.as_str(), r.travel_m))
            .collect()
    };
    let (ta, tb) = (of(a), of(b));
    let mut maps: Vec<&&str> = ta.keys().filter(|m| tb.contains_key(**m)).collect();
    maps.sort();
    let pairs: Vec<(f64, f64)> = maps.iter().map(|m| (ta[**m], tb[**m])).collect();
    Paired::of(&pairs)
}

fn cell(p: Option<Paired>) -> String {
    match p {
        None => "–".into(),
        Some(p) => {
            let se = if p.se.is_nan() {
                "n/a".into()
            } else {
                format!("{:.2}", p.se)
            };
            let body = format!(
                "{:+.2} ± {se} ({:+.1}%; {}/{}/{})",
                p.mean, p.percent, p.shorter, p.equal, p.longer
            );
            if p.decided() {
                format!("**{body}**")
            } else {
                body
            }
        }
    }
}

/// The Markdown tables: for every two planners, the later one (in the records' order) minus the
/// earlier one, per layout kind and over all maps.
pub fn markdown(recs: &[EpisodeRecord]) -> String {
    let kinds = kinds_in_order(recs);
    let planners = planners_in_order(recs);
    let mut s = String::new();
    let _ = writeln!(
        s,
        "Paired differences in travel length (m): row planner minus column planner on the maps both ran, \
         mean ± standard error (share of the second planner's mean; maps shorter / equal / longer). \
         **Bold**: beyond {RULE_SE} standard errors, where the reading rule calls one of the two shorter."
    );
    if planners.len() < 2 {
        let _ = writeln!(s, "\nOnly one planner: nothing to compare.");
        return s;
    }
    let mut head = String::from("| planner − planner |");
    let mut rule = String::from("|---|");
    for k in &kinds {
        let _ = write!(head, " {k} |");
        rule.push_str("---:|");
    }
    head.push_str(" all |");
    rule.push_str("---:|");
    let _ = writeln!(s, "\n{head}\n{rule}");
    for (j, a) in planners.iter().enumerate() {
        for b in &planners[..j] {
            let mut row = format!("| {a} − {b} |");
            for k in kinds.iter().map(|k| Some(k.as_str())).chain([None]) {
                let _ = write!(row, " {} |", cell(paired(recs, a, b, k)));
            }
            let _ = writeln!(s, "{row}");
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plan::{Status, Task};

    fn rec(map: &str, kind: &str, planner: &str, travel: f64) -> EpisodeRecord {
        EpisodeRecord {
            map: map.into(),
            kind: kind.into(),
            planner: planner.into(),
            task: Task::Explore,
            status: Status::ExplorationComplete,
            success: true,
            travel_m: travel,
            explored_rate: 1.0,
            steps: 10,
            max_steps: 100,
            latency_ms_p50: 1.0,
            latency_ms_p95: 2.0,
            latency_ms_mean: 1.0,
            progress: Vec::new(),
            stages: None,
            optimal_m: None,
        }
    }

    #[test]
    fn differences_are_paired_by_map_with_standard_errors_and_counts() {
        let recs = vec![
            rec("room_1", "room", "nearest", 100.0),
            rec("room_2", "room", "nearest", 200.0),
            rec("room_3", "room", "nearest", 300.0),
            rec("tunnel_1", "tunnel", "nearest", 50.0),
            rec("room_1", "room", "cogniplan", 90.0),
            rec("room_2", "room", "cogniplan", 180.0),
            rec("room_3", "room", "cogniplan", 300.0),
            rec("tunnel_1", "tunnel", "cogniplan", 55.0),
            // A map only one planner ran is left out of the pairs.
            rec("tunnel_2", "tunnel", "cogniplan", 10.0),
        ];
        let room = paired(&recs, "cogniplan", "nearest", Some("room")).unwrap();
        assert_eq!(
            (room.n, room.shorter, room.equal, room.longer),
            (3, 2, 1, 0)
        );
        assert!((room.mean + 10.0).abs() < 1e-9);
        // Differences -10, -20, 0: sample sd 10, se 10 / sqrt(3).
        assert!((room.se - 10.0 / 3f64.sqrt()).abs() < 1e-9);
        assert!((room.percent + 5.0).abs() < 1e-9);
        assert!(!room.decided());
        let all = paired(&recs, "cogniplan", "nearest", None).unwrap();
        assert_eq!((all.n, all.longer), (4, 1));
        let tunnel = paired(&recs, "cogniplan", "nearest", Some("tunnel")).unwrap();
        assert!(tunnel.se.is_nan() && !tunnel.decided());
        assert!(paired(&recs, "cogniplan", "utility", None).is_none());
        let md = markdown(&recs);
        assert!(md.contains("| cogniplan − nearest | -10.00 ± 5.77 (-5.0%; 2/1/0) |"));
        assert!(!md.contains("nearest − cogniplan"));
    }

    #[test]
    fn a_consistent_gain_passes_the_rule_and_is_marked() {
        let mut recs = Vec::new();
        for (i, d) in [-5.0, -6.0, -4.0, -5.5, -4.5].iter().enumerate() {
            let m = format!("outdoor_{i}");
            recs.push(rec(&m, "outdoor", "utility", 100.0));
            recs.push(rec(&m, "outdoor", "cogniplan", 100.0 + d));
        }
        let p = paired(&recs, "cogniplan", "utility", None).unwrap();
        assert!(p.decided() && p.z() < -RULE_SE);
        assert!(markdown(&recs).contains("**-5.00 ± "));
        // The same planner twice: every map equal, nothing decided.
        let same = paired(&recs, "utility", "utility", None).unwrap();
        assert_eq!((same.equal, same.z()), (5, 0.0));
        assert!(!same.decided());
        assert!(markdown(&recs[..1]).contains("nothing to compare"));
    }
}
