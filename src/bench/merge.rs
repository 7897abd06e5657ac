//! Merging saved bench runs (`episodes.json`): a later run's episode replaces an earlier one with
//! the same map and planner, so one planner can be re-run (a new model, a fixed bug) and the table
//! and progress plot rebuilt with the others' saved episodes.

use super::EpisodeRecord;
use std::collections::HashMap;
use std::collections::hash_map::Entry;
use thiserror::Error;

/// Why runs cannot be merged.
#[derive(Debug, Error, PartialEq)]
pub enum MergeError {
    #[error("no episodes to merge")]
    Empty,
    #[error("cannot merge a {other} run into {first} runs: every episode must have the same task")]
    MixedTasks { first: String, other: String },
}

/// Merges runs in order; the result keeps the order in which each (map, planner) first appears.
pub fn merge_runs(runs: &[Vec<EpisodeRecord>]) -> Result<Vec<EpisodeRecord>, MergeError> {
    let mut out: Vec<EpisodeRecord> = Vec::new();
    let mut at: HashMap<(String, String), usize> = HashMap::new();
    for r in runs.iter().flatten() {
        if let Some(first) = out.first()
            && first.task != r.task
        {
            return Err(MergeError::MixedTasks {
                first: first.task.name().into(),
                other: r.task.name().into(),
            });
        }
        match at.entry((r.map.clone(), r.planner.clone())) {
            Entry::Occupied(i) => out[*i.get()] = r.clone(),
            Entry::Vacant(slot) => {
                slot.insert(out.len());
                out.push(r.clone());
            }
        }
    }
    if out.is_empty() {
        return Err(MergeError::Empty);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plan::Task;

    fn rec(map: &str, planner: &str, task: Task, travel_m: f64) -> EpisodeRecord {
        crate::bench::test_record(map, planner, task, travel_m)
    }

    #[test]
    fn a_later_run_replaces_the_same_map_and_planner_and_keeps_the_rest() {
        let old = vec![
            rec("a", "nearest", Task::Explore, 10.0),
            rec("a", "cogniplan", Task::Explore, 20.0),
            rec("b", "nearest", Task::Explore, 30.0),
            rec("b", "cogniplan", Task::Explore, 40.0),
        ];
        let new = vec![
            rec("b", "cogniplan", Task::Explore, 4.0),
            rec("a", "cogniplan", Task::Explore, 2.0),
            rec("c", "cogniplan", Task::Explore, 5.0),
        ];
        let m = merge_runs(&[old, new]).unwrap();
        let got: Vec<(&str, &str, f64)> = m
            .iter()
            .map(|r| (r.map.as_str(), r.planner.as_str(), r.travel_m))
            .collect();
        assert_eq!(
            got,
            [
                ("a", "nearest", 10.0),
                ("a", "cogniplan", 2.0),
                ("b", "nearest", 30.0),
                ("b", "cogniplan", 4.0),
                ("c", "cogniplan", 5.0),
            ]
        );
    }

    #[test]
    fn mixed_tasks_and_nothing_are_errors() {
        let e = merge_runs(&[
            vec![rec("a", "nearest", Task::Explore, 1.0)],
            vec![rec("a", "astar", Task::Navigate, 1.0)],
        ])
        .unwrap_err();
        assert_eq!(
            e,
            MergeError::MixedTasks {
                first: "explore".into(),
                other: "navigate".into()
            }
        );
        assert_eq!(
            merge_runs(&[vec![], vec![]]).unwrap_err(),
            MergeError::Empty
        );
    }
}
