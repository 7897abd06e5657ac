//! Bench outputs: episodes.json, episodes.csv, table.md (paper Tables 1/2 layout), paired.md
//! ([`super::paired`]) and progress.png.

use super::{EpisodeRecord, quantile};
use crate::render::RenderError;
use crate::render::plot::{Series, line_plot};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Mean and (population) standard deviation.
pub fn mean_std(v: &[f64]) -> (f64, f64) {
    if v.is_empty() {
        return (f64::NAN, f64::NAN);
    }
    let n = v.len() as f64;
    let m = v.iter().sum::<f64>() / n;
    let var = v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / n;
    (m, var.sqrt())
}

/// Layout labels in table order: room, tunnel, outdoor, then the rest alphabetically.
pub fn kinds_in_order(recs: &[EpisodeRecord]) -> Vec<String> {
    let rank = |k: &str| match k {
        "room" => 0,
        "tunnel" => 1,
        "outdoor" => 2,
        _ => 3,
    };
    let mut ks: Vec<String> = recs.iter().map(|r| r.kind.clone()).collect();
    ks.sort_by(|a, b| (rank(a), a).cmp(&(rank(b), b)));
    ks.dedup();
    ks
}

/// Planners in first-appearance order.
pub fn planners_in_order(recs: &[EpisodeRecord]) -> Vec<String> {
    let mut ps: Vec<String> = Vec::new();
    for r in recs {
        if !ps.contains(&r.planner) {
            ps.push(r.planner.clone());
        }
    }
    ps
}

/// The Markdown table: travel length mean ± std per layout kind and overall, gap of the overall
/// mean to the best planner, success rate, mean steps, decision latency p50 / p95.
pub fn markdown_table(recs: &[EpisodeRecord]) -> String {
    let kinds = kinds_in_order(recs);
    let planners = planners_in_order(recs);
    let travel = |p: &str, k: Option<&str>| -> Vec<f64> {
        recs.iter()
            .filter(|r| r.planner == p && k.is_none_or(|k| r.kind == k))
            .map(|r| r.travel_m)
            .collect()
    };
    let mut best: BTreeMap<String, f64> = BTreeMap::new();
    for k in kinds.iter().map(|k| Some(k.as_str())).chain([None]) {
        let b = planners
            .iter()
            .map(|p| mean_std(&travel(p, k)).0)
            .filter(|m| m.is_finite())
            .fold(f64::INFINITY, f64::min);
        best.insert(k.unwrap_or("").to_string(), b);
    }
    let mut s = String::new();
    let task = recs.first().map(|r| r.task.name()).unwrap_or("");
    let _ = writeln!(
        s,
        "Travel length (m), mean ± std over episodes ({task}); **bold** = shortest in its column."
    );
    let _ = writeln!(s);
    let mut head = String::from("| planner |");
    let mut rule = String::from("|---|");
    for k in &kinds {
        let n = recs.iter().filter(|r| &r.kind == k).count() / planners.len().max(1);
        let _ = write!(head, " {k} (n={n}) |");
        rule.push_str("---:|");
    }
    head.push_str(" all | gap to best | success | steps | decision p50 / p95 (ms) |");
    rule.push_str("---:|---:|---:|---:|---:|");
    let _ = writeln!(s, "{head}");
    let _ = writeln!(s, "{rule}");
    for p in &planners {
        let mut row = format!("| {p} |");
        for k in kinds.iter().map(|k| Some(k.as_str())).chain([None]) {
            let (m, sd) = mean_std(&travel(p, k));
            let b = best[k.unwrap_or("")];
            if (m - b).abs() < 1e-9 {
                let _ = write!(row, " **{m:.1} ± {sd:.1}** |");
            } else {
                let _ = write!(row, " {m:.1} ± {sd:.1} |");
            }
        }
        let mine: Vec<&EpisodeRecord> = recs.iter().filter(|r| &r.planner == p).collect();
        let (m, _) = mean_std(&travel(p, None));
        let b = best[""];
        let gap = if b > 0.0 { (m - b) / b * 100.0 } else { 0.0 };
        let succ = mine.iter().filter(|r| r.success).count() as f64 / mine.len().max(1) as f64;
        let steps = mean_std(&mine.iter().map(|r| r.steps as f64).collect::<Vec<_>>()).0;
        let p50: Vec<f64> = mine.iter().map(|r| r.latency_ms_p50).collect();
        let p95: Vec<f64> = mine.iter().map(|r| r.latency_ms_p95).collect();
        let _ = writeln!(
            row,
            " {gap:+.1}% | {:.1}% | {steps:.1} | {:.3} / {:.3} |",
            succ * 100.0,
            quantile(&p50, 0.5),
            quantile(&p95, 0.5),
        );
        s.push_str(&row);
    }
    let _ = writeln!(s);
    for p in &planners {
        let mut t = crate::plan::StageTimes::default();
        for r in recs.iter().filter(|r| &r.planner == p) {
            if let Some(st) = &r.stages {
                t.add(st);
            }
        }
        let total = t.predict_ms + t.graph_ms + t.policy_ms;
        if t.decisions > 0 && total > 0.0 {
            let _ = writeln!(
                s,
                "Decision time of {p} (mean over {} decisions): {:.1} ms = prediction {:.0}% + graph {:.0}% + policy {:.0}%",
                t.decisions,
                total / t.decisions as f64,
                100.0 * t.predict_ms / total,
                100.0 * t.graph_ms / total,
                100.0 * t.policy_ms / total,
            );
        }
        if let Some(line) = decided_by(p, &t) {
            let _ = writeln!(s, "{line}");
        }
    }
    let _ = writeln!(
        s,
        "Explored rate (mean): {}",
        planners
            .iter()
            .map(|p| {
                let v: Vec<f64> = recs
                    .iter()
                    .filter(|r| &r.planner == p)
                    .map(|r| r.explored_rate)
                    .collect();
                format!("{p} {:.2}%", mean_std(&v).0 * 100.0)
            })
            .collect::<Vec<_>>()
            .join(", ")
    );
    if let Some(line) = spl_line(recs, &planners) {
        let _ = writeln!(s, "{line}");
    }
    s
}

/// Navigation: mean SPL and the mean excess of travel over the shortest route (successful
/// episodes) of each planner whose records all carry the shortest route; `None` when none does.
fn spl_line(recs: &[EpisodeRecord], planners: &[String]) -> Option<String> {
    let parts: Vec<String> = planners
        .iter()
        .filter_map(|p| {
            let mine: Vec<&EpisodeRecord> = recs.iter().filter(|r| &r.planner == p).collect();
            let spl: Vec<f64> = mine.iter().filter_map(|r| r.spl()).collect();
            if spl.is_empty() || spl.len() < mine.len() {
                return None;
            }
            let excess: Vec<f64> = mine
                .iter()
                .filter(|r| r.success)
                .filter_map(|r| r.optimal_m.map(|o| r.travel_m - o))
                .collect();
            let beyond = if excess.is_empty() {
                "no success".to_string()
            } else {
                format!("+{:.1} m", mean_std(&excess).0.max(0.0))
            };
            Some(format!("{p} {:.3} ({beyond})", mean_std(&spl).0))
        })
        .collect();
    (!parts.is_empty()).then(|| {
        format!(
            "SPL (mean; success x shortest / max(travel, shortest), shortest route on the true map's navigation graph) and mean travel beyond the shortest route: {}",
            parts.join(", ")
        )
    })
}

/// The first line of [`csv`].
pub const CSV_HEADER: &str = "map,kind,planner,task,status,success,travel_m,explored_rate,steps,max_steps,latency_ms_p50,latency_ms_p95,latency_ms_mean";

/// CSV with one line per episode (read back by [`super::csv_read::read`]).
pub fn csv(recs: &[EpisodeRecord]) -> String {
    let mut s = format!("{CSV_HEADER}\n");
    for r in recs {
        let _ = writeln!(
            s,
            "{},{},{},{},{},{},{:.3},{:.6},{},{},{:.4},{:.4},{:.4}",
            r.map,
            r.kind,
            r.planner,
            r.task.name(),
            r.status.name(),
            r.success,
            r.travel_m,
            r.explored_rate,
            r.steps,
            r.max_steps,
            r.latency_ms_p50,
            r.latency_ms_p95,
            r.latency_ms_mean
        );
    }
    s
}

/// Where the progress plot's distance axis ends: the 99th percentile (nearest rank) of the
/// episodes' travel, so that one runaway episode (an oscillation to the step limit) does not
/// squeeze every curve into the left edge; with fewer than 100 episodes that is the longest one.
pub fn progress_x_max(recs: &[EpisodeRecord]) -> f64 {
    let travel: Vec<f64> = recs.iter().map(|r| r.travel_m).collect();
    let q = quantile(&travel, 0.99);
    if q.is_finite() { q.max(1.0) } else { 1.0 }
}

/// Mean explored rate as a function of travel distance up to [`progress_x_max`], per planner
/// (episodes that ended keep their final rate). A planner none of whose episodes has a curve
/// (read from a CSV) draws none.
pub fn progress_series(recs: &[EpisodeRecord], points: usize) -> Vec<Series> {
    let x_max = progress_x_max(recs);
    planners_in_order(recs)
        .into_iter()
        .filter(|p| {
            recs.iter()
                .any(|r| &r.planner == p && !r.progress.is_empty())
        })
        .map(|p| {
            let mine: Vec<&EpisodeRecord> = recs.iter().filter(|r| r.planner == p).collect();
            let pts = (0..=points)
                .map(|i| {
                    let x = x_max * i as f64 / points as f64;
                    let ys: Vec<f64> = mine
                        .iter()
                        .map(|r| {
                            r.progress
                                .iter()
                                .take_while(|(t, _)| *t <= x + 1e-9)
                                .last()
                                .map(|&(_, e)| e)
                                .unwrap_or(0.0)
                        })
                        .collect();
                    (x, mean_std(&ys).0)
                })
                .collect();
            Series::new(p, pts)
        })
        .collect()
}

/// Writes all bench outputs into `dir`; returns the paths written.
pub fn write_all(recs: &[EpisodeRecord], dir: &Path) -> Result<Vec<PathBuf>, RenderError> {
    let w = |name: &str, body: &[u8]| -> Result<PathBuf, RenderError> {
        let p = dir.join(name);
        std::fs::write(&p, body).map_err(|e| RenderError::Write {
            path: p.display().to_string(),
            reason: e.to_string(),
        })?;
        Ok(p)
    };
    std::fs::create_dir_all(dir).map_err(|e| RenderError::Write {
        path: dir.display().to_string(),
        reason: e.to_string(),
    })?;
    let json = serde_json::to_vec_pretty(recs).map_err(|e| RenderError::Write {
        path: "episodes.json".into(),
        reason: e.to_string(),
    })?;
    let mut out = vec![
        w("episodes.json", &json)?,
        w("episodes.csv", csv(recs).as_bytes())?,
        w("table.md", markdown_table(recs).as_bytes())?,
        w("paired.md", super::paired::markdown(recs).as_bytes())?,
    ];
    let plot = dir.join("progress.png");
    let task = recs.first().map(|r| r.task.name()).unwrap_or("explore");
    let longest = recs.iter().map(|r| r.travel_m).fold(0.0f64, f64::max);
    let x_label = if longest > progress_x_max(recs) {
        format!(
            "travel distance (m), up to the 99th percentile of episodes (longest {longest:.0} m)"
        )
    } else {
        "travel distance (m)".to_string()
    };
    line_plot(
        &plot,
        &format!(
            "Exploration progress ({task}, mean over {} maps)",
            recs.len() / planners_in_order(recs).len().max(1)
        ),
        &x_label,
        "explored rate",
        &progress_series(recs, 200),
        (0.0, 1.0),
    )?;
    out.push(plot);
    Ok(out)
}

/// Who decided a learned planner's steps, and the policy network's time per run; `None` for
/// planners without a policy (or records from before these counts).
fn decided_by(planner: &str, t: &crate::plan::StageTimes) -> Option<String> {
    let steps = t.policy_steps + t.deferred_steps + t.vetoed_steps + t.safe_steps;
    if t.policy_runs == 0 || steps == 0 {
        return None;
    }
    let share = |n: usize| 100.0 * n as f64 / steps as f64;
    Some(format!(
        "Steps of {planner}: policy {:.0}%, confidence gate to the classic planner {:.0}%, trust region to the classic planner {:.0}%, safe mode {:.0}% (of {steps}); the policy network took {:.1} ms a run ({} runs)",
        share(t.policy_steps),
        share(t.deferred_steps),
        share(t.vetoed_steps),
        share(t.safe_steps),
        t.policy_ms / t.policy_runs as f64,
        t.policy_runs,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plan::Task;

    fn rec(travel_m: f64) -> EpisodeRecord {
        crate::bench::test_record(&format!("m{travel_m}"), "nearest", Task::Explore, travel_m)
    }

    #[test]
    fn the_table_gives_spl_when_the_shortest_routes_are_known() {
        let nav = |map: &str, planner: &str, travel: f64, success: bool| {
            let mut r = crate::bench::test_record(map, planner, Task::Navigate, travel);
            r.success = success;
            r.optimal_m = Some(10.0);
            r
        };
        // a: 10 and 20 m on 10 m routes -> SPL (1 + 0.5) / 2, 5 m beyond; b: one failure.
        let recs = vec![
            nav("m1", "a", 10.0, true),
            nav("m2", "a", 20.0, true),
            nav("m1", "b", 12.5, true),
            nav("m2", "b", 30.0, false),
        ];
        let t = markdown_table(&recs);
        assert!(t.contains("a 0.750 (+5.0 m), b 0.400 (+2.5 m)"), "{t}");
        let failed = [nav("m1", "c", 5.0, false)];
        assert!(markdown_table(&failed).contains("c 0.000 (no success)"));
        // Records without the shortest route (exploration, CSV) give no SPL line.
        assert!(!markdown_table(&[rec(1.0), rec(2.0)]).contains("SPL"));
    }

    #[test]
    fn the_table_says_who_decided_a_learned_planners_steps() {
        let counted = |planner: &str, travel_m: f64, policy: usize, deferred: usize| {
            let mut r = crate::bench::test_record(
                &format!("m{travel_m}"),
                planner,
                Task::Navigate,
                travel_m,
            );
            r.stages = Some(crate::plan::StageTimes {
                decisions: 4,
                predict_ms: 100.0,
                policy_ms: 12.0 * (policy + deferred) as f64,
                policy_runs: policy + deferred,
                policy_steps: policy,
                deferred_steps: deferred,
                vetoed_steps: 1,
                safe_steps: 0,
                ..Default::default()
            });
            r
        };
        // Two episodes of one planner add up: 4 policy, 3 deferred, 2 vetoed steps of 9.
        let recs = vec![
            counted("cogniplan", 10.0, 3, 0),
            counted("cogniplan", 12.0, 1, 3),
        ];
        let table = markdown_table(&recs);
        let line = table
            .lines()
            .find(|l| l.starts_with("Steps of cogniplan"))
            .unwrap_or_else(|| panic!("no step counts in\n{table}"));
        for want in [
            "policy 44%",
            "confidence gate to the classic planner 33%",
            "trust region to the classic planner 22%",
            "safe mode 0% (of 9)",
            "12.0 ms a run (7 runs)",
        ] {
            assert!(line.contains(want), "{want:?} not in {line:?}");
        }
        // Planners without a policy (and older records) print no such line.
        let classic = vec![rec(10.0)];
        assert!(!markdown_table(&classic).contains("Steps of"));
    }

    #[test]
    fn one_runaway_episode_does_not_set_the_progress_axis() {
        let few: Vec<EpisodeRecord> = [10.0, 20.0, 30.0].map(rec).to_vec();
        assert_eq!(progress_x_max(&few), 30.0);
        let mut many: Vec<EpisodeRecord> = (0..150).map(|i| rec(100.0 + i as f64)).collect();
        many.push(rec(9_000.0));
        let x = progress_x_max(&many);
        assert!((247.0..=249.0).contains(&x), "{x}");
        let s = progress_series(&many, 50);
        assert_eq!(s[0].points.last().map(|p| p.0), Some(x));
        // Every curve still starts at 0 m and ends near 1: only the runaway is cut.
        assert_eq!(s[0].points[0].0, 0.0);
        assert!(s[0].points.last().is_some_and(|p| p.1 > 0.98));
    }
}
