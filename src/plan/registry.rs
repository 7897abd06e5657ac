//! Planners by name, including the ones that need models (see [`MODEL_PLANNERS`]).

use super::inpaint::InpaintFollower;
use super::learned::Learned;
use super::region_oracle::RegionOracle;
use super::risk::RiskAstar;
use super::{PlanError, Planner, Task, make_planner};
use crate::policy::PolicyModel;
use crate::predict::Generator;
use std::path::Path;
use std::sync::Arc;

/// The models the model-backed planners use.
#[derive(Clone, Default)]
pub struct Models {
    pub generator: Option<Arc<Generator>>,
    /// The exploration policy (`explore.onnx`).
    pub explore: Option<Arc<PolicyModel>>,
    /// The navigation policy (`navigate.onnx`).
    pub navigate: Option<Arc<PolicyModel>>,
    /// Why a model is missing, by file name.
    pub missing: Vec<(String, String)>,
}

impl std::fmt::Debug for Models {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Models")
            .field("generator", &self.generator.is_some())
            .field("explore", &self.explore)
            .field("navigate", &self.navigate)
            .field("missing", &self.missing)
            .finish()
    }
}

impl Models {
    /// Loads `generator.onnx`, `explore.onnx` and `navigate.onnx` from `dir`, each falling back
    /// to the model embedded in the binary; a model that cannot be loaded is recorded in
    /// `missing`.
    pub fn load(dir: &Path, threads: usize) -> Models {
        let mut m = Models::default();
        let gpath = dir.join("generator.onnx");
        let generator = if gpath.exists() {
            Generator::from_file(&gpath, threads).map_err(|e| e.to_string())
        } else {
            match crate::predict::embedded::GENERATOR {
                Some(b) => Generator::from_bytes(b, "embedded generator", threads)
                    .map_err(|e| e.to_string()),
                None => Err(format!(
                    "{} does not exist and none is embedded",
                    gpath.display()
                )),
            }
        };
        match generator {
            Ok(g) => m.generator = Some(Arc::new(g)),
            Err(e) => m.missing.push(("generator.onnx".into(), e)),
        }
        m.load_policies(Some(dir), threads);
        m
    }

    /// Loads the policies from `dir` (`None`: the embedded ones only), each falling back to the
    /// embedded model.
    pub fn load_policies(&mut self, dir: Option<&Path>, threads: usize) {
        use crate::predict::embedded::{EXPLORE, NAVIGATE};
        for (file, embedded, explore) in [
            ("explore.onnx", EXPLORE, true),
            ("navigate.onnx", NAVIGATE, false),
        ] {
            let path = dir.map(|d| d.join(file)).filter(|p| p.exists());
            let loaded = match (path, embedded) {
                (Some(p), _) => PolicyModel::from_file(&p, threads).map_err(|e| e.to_string()),
                (None, Some(b)) => PolicyModel::from_bytes(b, &format!("embedded {file}"), threads)
                    .map_err(|e| e.to_string()),
                (None, None) => Err(match dir {
                    Some(d) => format!(
                        "{} does not exist and none is embedded",
                        d.join(file).display()
                    ),
                    None => format!("this binary was built without models/{file}"),
                }),
            };
            match loaded {
                Ok(pm) if explore => self.explore = Some(Arc::new(pm)),
                Ok(pm) => self.navigate = Some(Arc::new(pm)),
                Err(e) => self.missing.push((file.into(), e)),
            }
        }
    }

    /// The model-backed planners these models make available for `task`.
    pub fn planners(&self, task: Task) -> Vec<String> {
        let policy = match task {
            Task::Explore => self.explore.is_some(),
            Task::Navigate => self.navigate.is_some(),
        };
        task_model_planners(task)
            .iter()
            .filter(|&&n| {
                if n == "cogniplan" {
                    policy
                } else {
                    self.generator.is_some()
                }
            })
            .map(|n| n.to_string())
            .collect()
    }

    /// Why `file` is not loaded: its load error, or that it is not loaded.
    pub fn why(&self, file: &str) -> String {
        self.missing
            .iter()
            .find(|(f, _)| f == file)
            .map_or_else(|| format!("{file} is not loaded"), |(_, e)| e.clone())
    }
}

/// The model-backed planners: `cogniplan` (the learned policy), `inpaint+nearest` (exploration),
/// `inpaint+astar` and `risk+astar` (navigation), each with |Z| = 4 layout predictions or `-zN`
/// for |Z| = N; and the privileged `region-oracle` (navigation, simulator only). In navigation
/// `:S` after a `cogniplan` or `region-oracle` name sets the trust region's slack, `:family`
/// takes the route-family region ([`RiskAstar::family`]; see [`RegionOracle`]).
pub const MODEL_PLANNERS: [&str; 5] = [
    "cogniplan",
    "inpaint+nearest",
    "inpaint+astar",
    "risk+astar",
    "region-oracle",
];

/// The trust-region slack suffix of a `cogniplan` or `region-oracle` name (`cogniplan-z4:0.05`,
/// navigation): the name without it and the suffix, if any. Other names come back whole.
fn split_slack(name: &str) -> (&str, Option<&str>) {
    match name.split_once(':') {
        Some((head, s)) if head.starts_with("region-oracle") || head.starts_with("cogniplan") => {
            (head, Some(s))
        }
        _ => (name, None),
    }
}

/// The trust region a name's suffix asks for (see [`split_slack`]): `:S`, a slack (a finite
/// number >= 0), or `:family`, the route-family region at the default slack
/// ([`RiskAstar::family`]).
#[derive(Clone, Copy, Debug, PartialEq)]
struct TrustName {
    slack: Option<f64>,
    family: bool,
}

fn trust_of(name: &str) -> Result<Option<TrustName>, PlanError> {
    let Some(s) = split_slack(name).1 else {
        return Ok(None);
    };
    if s == "family" {
        return Ok(Some(TrustName {
            slack: None,
            family: true,
        }));
    }
    match s.parse::<f64>() {
        Ok(v) if v.is_finite() && v >= 0.0 => Ok(Some(TrustName {
            slack: Some(v),
            family: false,
        })),
        _ => Err(PlanError::Failed(
            name.into(),
            format!(
                "the trust region after ':' must be a slack (a finite number >= 0) or \"family\", not {s:?}"
            ),
        )),
    }
}

/// Splits a model-backed planner's name into its base and |Z| (`cogniplan` = 4, `cogniplan-z1`
/// = 1; 0..=7, 0 only for `cogniplan`); `None` for other names.
pub fn model_planner(name: &str) -> Option<(&'static str, usize)> {
    let name = split_slack(name).0;
    MODEL_PLANNERS.iter().find_map(|&base| {
        let rest = name.strip_prefix(base)?;
        let z = match rest {
            "" => 4,
            r => r.strip_prefix("-z")?.parse::<usize>().ok()?,
        };
        let min = usize::from(base != "cogniplan");
        (min..=7).contains(&z).then_some((base, z))
    })
}

/// |Z| of a learned planner's name (`cogniplan` = 4, `cogniplan-zN` = N), `None` for others.
pub fn learned_predictions(name: &str) -> Option<usize> {
    model_planner(name)
        .filter(|(b, _)| *b == "cogniplan")
        .map(|(_, z)| z)
}

/// The model-backed planners of `task` a client may name (not the privileged `region-oracle`):
/// `cogniplan` needs the task's policy, the others the generator.
fn task_model_planners(task: Task) -> &'static [&'static str] {
    match task {
        Task::Explore => &["inpaint+nearest", "cogniplan"],
        Task::Navigate => &["inpaint+astar", "risk+astar", "cogniplan"],
    }
}

/// The planners `models` make available for `task`, for an "unknown planner" message.
fn available(task: Task, models: &Models) -> String {
    let model = models.planners(task);
    let mut v: Vec<String> = super::planner_names(task)
        .iter()
        .map(|s| s.to_string())
        .collect();
    v.extend(model.iter().cloned());
    let mut out = v.join(", ");
    if model.is_empty() {
        out.push_str(&format!(
            "; with the models also {}",
            task_model_planners(task).join(", ")
        ));
    }
    out.push_str("; a model-backed one takes -zN for |Z| = N layouts");
    out
}

/// Builds a planner by name: the classic ones ([`make_planner`]) or a model-backed one from
/// `models`.
pub fn build_planner(
    name: &str,
    task: Task,
    models: &Models,
) -> Result<Box<dyn Planner>, PlanError> {
    let Some((base, z)) = model_planner(name) else {
        if let Some(base) = MODEL_PLANNERS
            .iter()
            .find(|b| split_slack(name).0.starts_with(&format!("{b}-z")))
        {
            let min = usize::from(*base != "cogniplan");
            return Err(PlanError::Failed(
                name.into(),
                format!("|Z| after '{base}-z' must be a whole number in {min}..=7"),
            ));
        }
        return make_planner(name, task).map_err(|e| match e {
            PlanError::Unknown(n, _) => PlanError::Unknown(n, available(task, models)),
            e => e,
        });
    };
    let generator = || {
        models.generator.clone().ok_or_else(|| {
            PlanError::Failed(
                name.into(),
                format!("needs the generator: {}", models.why("generator.onnx")),
            )
        })
    };
    match (base, task) {
        ("inpaint+nearest", Task::Explore) | ("inpaint+astar", Task::Navigate) => {
            return Ok(Box::new(InpaintFollower::new(task, generator()?, z)));
        }
        ("risk+astar", Task::Navigate) => {
            return Ok(Box::new(RiskAstar::new(generator()?, z)));
        }
        ("region-oracle", Task::Navigate) => {
            let trust = trust_of(name)?;
            let mut oracle = RegionOracle::new(name, generator()?, z, trust.and_then(|t| t.slack));
            oracle.set_family(trust.is_some_and(|t| t.family));
            return Ok(Box::new(oracle));
        }
        ("inpaint+nearest" | "inpaint+astar" | "risk+astar" | "region-oracle", _) => {
            return Err(PlanError::WrongTask {
                planner: name.into(),
                task: task.name(),
            });
        }
        _ => {}
    }
    let (policy, file) = match task {
        Task::Explore => (&models.explore, "explore.onnx"),
        Task::Navigate => (&models.navigate, "navigate.onnx"),
    };
    let policy = policy.clone().ok_or_else(|| {
        PlanError::Failed(name.into(), format!("needs {file}: {}", models.why(file)))
    })?;
    let trust = trust_of(name)?;
    if trust.is_some() && (task != Task::Navigate || z == 0) {
        return Err(PlanError::Failed(
            name.into(),
            "a trust-region slack or family (':S', ':family') needs navigation with predictions (|Z| >= 1)".into(),
        ));
    }
    let generator = if z == 0 { None } else { Some(generator()?) };
    let mut learned = Learned::new(task, policy, generator, z)?;
    if let Some(t) = trust {
        if let Some(slack) = t.slack {
            learned.trust_slack = Some(slack);
        }
        learned.set_trust_family(t.family);
    }
    Ok(Box::new(learned))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn learned_names_and_missing_models() {
        assert_eq!(learned_predictions("cogniplan"), Some(4));
        assert_eq!(learned_predictions("cogniplan-z7"), Some(7));
        assert_eq!(learned_predictions("cogniplan-z8"), None);
        assert_eq!(learned_predictions("nearest"), None);
        assert_eq!(
            model_planner("inpaint+nearest-z7"),
            Some(("inpaint+nearest", 7))
        );
        assert_eq!(model_planner("inpaint+astar-z0"), None);
        let none = Models::default();
        assert!(build_planner("inpaint+astar", Task::Explore, &none).is_err());
        assert!(build_planner("risk+astar", Task::Explore, &none).is_err());
        assert_eq!(model_planner("risk+astar-z1"), Some(("risk+astar", 1)));
        assert_eq!(
            model_planner("region-oracle-z1:0.05"),
            Some(("region-oracle", 1))
        );
        assert_eq!(model_planner("risk+astar:0.05"), None);
        assert_eq!(model_planner("cogniplan:0.05"), Some(("cogniplan", 4)));
        assert_eq!(
            split_slack("cogniplan-z1:0.05"),
            ("cogniplan-z1", Some("0.05"))
        );
        assert!(trust_of("cogniplan:-1").is_err());
        assert!(trust_of("cogniplan:famly").is_err());
        let trust = |slack, family| Some(Some(TrustName { slack, family }));
        assert_eq!(trust_of("cogniplan:0.5").ok(), trust(Some(0.5), false));
        assert_eq!(trust_of("region-oracle-z1:family").ok(), trust(None, true));
        assert_eq!(trust_of("cogniplan").ok(), Some(None));
        assert!(build_planner("region-oracle", Task::Explore, &none).is_err());
        let e = build_planner("cogniplan", Task::Explore, &none)
            .err()
            .unwrap()
            .to_string();
        assert!(e.contains("explore.onnx"), "{e}");
        assert!(build_planner("nearest", Task::Explore, &none).is_ok());
    }

    #[test]
    fn unknown_names_list_what_these_models_offer() {
        let err = |name: &str, task| {
            build_planner(name, task, &Models::default())
                .err()
                .map(|e| e.to_string())
                .unwrap_or_default()
        };
        assert_eq!(
            err("bogus", Task::Explore),
            "unknown planner 'bogus' (available: nearest, utility; with the models also \
             inpaint+nearest, cogniplan; a model-backed one takes -zN for |Z| = N layouts)"
        );
        assert_eq!(
            err("teleport", Task::Navigate),
            "unknown planner 'teleport' (available: astar, dstar; with the models also \
             inpaint+astar, risk+astar, cogniplan; a model-backed one takes -zN for |Z| = N layouts)"
        );
        let e = err("cogniplan-z99", Task::Explore);
        assert!(
            e.contains("|Z| after 'cogniplan-z' must be a whole number in 0..=7"),
            "{e}"
        );
        let e = err("risk+astar-z0:0.1", Task::Navigate);
        assert!(
            e.contains("'risk+astar-z' must be a whole number in 1..=7"),
            "{e}"
        );
    }
}
