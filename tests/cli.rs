//! The command line end to end: deterministic run.json, pictures written, bench outputs, and bad
//! input answered with a clear error and a non-zero exit, never a panic.

use std::path::Path;
use std::process::{Command, Output};

fn cogniplan(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_cogniplan"))
        .args(args)
        .output()
        .expect("run cogniplan")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[test]
fn same_seed_gives_byte_identical_run_json() {
    let dir = tempfile::tempdir().unwrap();
    let mut files = Vec::new();
    for run in ["a", "b"] {
        let out = dir.path().join(run);
        let o = cogniplan(&[
            "explore",
            "--map",
            "generated:outdoor:42",
            "--planner",
            "utility",
            "--seed",
            "3",
            "--out",
            out.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
        assert!(out.join("run.png").exists());
        files.push(std::fs::read(out.join("run.json")).unwrap());
    }
    assert_eq!(files[0], files[1]);
    let v: serde_json::Value = serde_json::from_slice(&files[0]).unwrap();
    assert_eq!(v["outcome"]["status"], "EXPLORATION_COMPLETE");
    assert!(v["steps"].as_array().unwrap().len() > 5);
}

#[test]
fn navigate_with_gif_and_generated_maps_round_trip() {
    let dir = tempfile::tempdir().unwrap();
    let maps = dir.path().join("maps");
    let o = cogniplan(&[
        "maps",
        "generate",
        "--kind",
        "room",
        "--count",
        "2",
        "--seed",
        "9",
        "--out",
        maps.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let map = maps.join("room_9.png");
    assert!(map.exists() && maps.join("manifest.json").exists());
    let out = dir.path().join("nav");
    let o = cogniplan(&[
        "navigate",
        "--map",
        map.to_str().unwrap(),
        "--planner",
        "dstar",
        "--gif",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let line = String::from_utf8_lossy(&o.stdout);
    assert!(line.contains("status=GOAL_REACHED"), "{line}");
    for f in ["run.json", "run.png", "run.gif"] {
        assert!(out.join(f).metadata().unwrap().len() > 100, "{f}");
    }
}

#[test]
fn bench_writes_all_outputs() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("bench");
    let o = cogniplan(&[
        "bench",
        "--task",
        "explore",
        "--maps",
        "generated:all:1:77",
        "--planners",
        "nearest,utility",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let recs: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("episodes.json")).unwrap()).unwrap();
    assert_eq!(recs.as_array().unwrap().len(), 6);
    let table = std::fs::read_to_string(out.join("table.md")).unwrap();
    for w in [
        "room",
        "tunnel",
        "outdoor",
        "nearest",
        "utility",
        "gap to best",
        "p50",
    ] {
        assert!(table.contains(w), "table lacks {w}:\n{table}");
    }
    let csv = std::fs::read_to_string(out.join("episodes.csv")).unwrap();
    assert_eq!(csv.lines().count(), 7);
    assert!(out.join("progress.png").metadata().unwrap().len() > 1000);
}

/// `--skip N` leaves out a set's first N maps before `--limit` applies (maps 3 of 4 here:
/// seeds 77..=80, skip 2, limit 1), and a skip that leaves nothing is a clear error.
#[test]
fn bench_skip_takes_the_maps_after_the_first_n() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("bench");
    let args = |skip: &'static str| {
        vec![
            "bench",
            "--task",
            "explore",
            "--maps",
            "generated:room:4:77",
            "--planners",
            "nearest",
            "--skip",
            skip,
            "--limit",
            "1",
            "--out",
            out.to_str().unwrap(),
        ]
    };
    let o = cogniplan(&args("2"));
    assert!(o.status.success(), "{}", stderr(&o));
    let recs: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("episodes.json")).unwrap()).unwrap();
    let maps: Vec<&str> = recs
        .as_array()
        .unwrap()
        .iter()
        .map(|r| r["map"].as_str().unwrap())
        .collect();
    assert_eq!(maps, ["room_79"]);
    fails_naming_the_set_once(
        &args("4"),
        "generated:room:4:77",
        "map set generated:room:4:77 has 4 maps, all left out by --skip 4",
    );
}

/// Arguments of a one-map exploration bench (generated tunnel 77).
fn one_tunnel_bench<'a>(planners: &'a str, out: &'a str) -> Vec<&'a str> {
    vec![
        "bench",
        "--task",
        "explore",
        "--maps",
        "generated:tunnel:1:77",
        "--planners",
        planners,
        "--out",
        out,
    ]
}

/// `report` merges saved runs: the later run's episode replaces the earlier one for the same map
/// and planner, the other episodes stay, and the outputs are written again.
#[test]
fn report_merges_saved_runs() {
    let dir = tempfile::tempdir().unwrap();
    let bench = |out: &std::path::Path, planners: &str, extra: &[&str]| {
        let mut args = one_tunnel_bench(planners, out.to_str().unwrap());
        args.extend_from_slice(extra);
        let o = cogniplan(&args);
        assert!(o.status.success(), "{}", stderr(&o));
        let recs: Vec<serde_json::Value> =
            serde_json::from_slice(&std::fs::read(out.join("episodes.json")).unwrap()).unwrap();
        recs
    };
    let travel = |recs: &[serde_json::Value], planner: &str| {
        recs.iter()
            .find(|r| r["planner"] == planner)
            .map(|r| r["travel_m"].as_f64().unwrap())
            .unwrap()
    };
    let (a, b, merged) = (
        dir.path().join("a"),
        dir.path().join("b"),
        dir.path().join("m"),
    );
    let full = bench(&a, "nearest,utility", &[]);
    let short = bench(&b, "nearest", &["--max-steps", "3"]);
    assert!(travel(&short, "nearest") < travel(&full, "nearest"));
    let o = cogniplan(&[
        "report",
        "--episodes",
        a.join("episodes.json").to_str().unwrap(),
        "--episodes",
        b.join("episodes.json").to_str().unwrap(),
        "--out",
        merged.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let m: Vec<serde_json::Value> =
        serde_json::from_slice(&std::fs::read(merged.join("episodes.json")).unwrap()).unwrap();
    assert_eq!(m.len(), 2);
    assert_eq!(travel(&m, "nearest"), travel(&short, "nearest"));
    assert_eq!(travel(&m, "utility"), travel(&full, "utility"));
    assert!(
        std::fs::read_to_string(merged.join("table.md"))
            .unwrap()
            .contains("utility")
    );
    assert!(merged.join("progress.png").exists());
    // paired.md: the later planner minus the earlier one on the one shared map.
    let paired = std::fs::read_to_string(merged.join("paired.md")).unwrap();
    let d = travel(&full, "utility") - travel(&short, "nearest");
    assert!(
        paired.contains(&format!("| utility − nearest | {d:+.2} ± n/a")),
        "{paired}"
    );
    // A run's episodes.csv merges too (travel kept to the millimetre, no progress curve).
    let from_csv = dir.path().join("from_csv");
    let o = cogniplan(&[
        "report",
        "--episodes",
        b.join("episodes.csv").to_str().unwrap(),
        "--episodes",
        a.join("episodes.json").to_str().unwrap(),
        "--out",
        from_csv.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let c: Vec<serde_json::Value> =
        serde_json::from_slice(&std::fs::read(from_csv.join("episodes.json")).unwrap()).unwrap();
    assert_eq!(c.len(), 2);
    assert!((travel(&c, "nearest") - travel(&full, "nearest")).abs() < 1e-3);
    let not_csv = dir.path().join("bad.csv");
    std::fs::write(&not_csv, b"a,b\n1,2\n").unwrap();
    fails_with(
        &[
            "report",
            "--episodes",
            not_csv.to_str().unwrap(),
            "--out",
            merged.to_str().unwrap(),
        ],
        "is not a bench episodes.csv",
    );
    // A file that is not a bench run is a clear error.
    let bad = dir.path().join("bad.json");
    std::fs::write(&bad, b"{\"not\": \"a run\"}").unwrap();
    fails_with(
        &[
            "report",
            "--episodes",
            bad.to_str().unwrap(),
            "--out",
            merged.to_str().unwrap(),
        ],
        "is not a bench episodes.json",
    );
}

/// A bench run journals every finished episode (`OUT/episodes.jsonl`); `--resume` runs only the
/// pairs the journal lacks (a last line cut short by a kill runs again) and gives the same
/// episodes; a journal from other settings is refused.
#[test]
fn bench_resumes_from_its_journal() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("b");
    let args = |extra: &[&'static str]| {
        let mut v: Vec<String> = [
            "bench",
            "--task",
            "explore",
            "--maps",
            "generated:tunnel:2:77",
            "--planners",
            "nearest,utility",
            "--out",
        ]
        .iter()
        .map(|s| s.to_string())
        .collect();
        v.push(out.to_str().unwrap().to_string());
        v.extend(extra.iter().map(|s| s.to_string()));
        v
    };
    let run = |extra: &[&'static str]| {
        let a = args(extra);
        let a: Vec<&str> = a.iter().map(String::as_str).collect();
        cogniplan(&a)
    };
    // Without a terminal, one progress line per episode goes to stderr.
    let episode_lines = |o: &Output| stderr(o).lines().filter(|l| l.starts_with("[")).count();
    let o = run(&[]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(episode_lines(&o), 4, "{}", stderr(&o));
    let read = || -> Vec<serde_json::Value> {
        let mut v: Vec<serde_json::Value> =
            serde_json::from_slice(&std::fs::read(out.join("episodes.json")).unwrap()).unwrap();
        for r in &mut v {
            for k in [
                "latency_ms_p50",
                "latency_ms_p95",
                "latency_ms_mean",
                "stages",
            ] {
                r.as_object_mut().unwrap().remove(k);
            }
        }
        v
    };
    let first = read();
    let journal = out.join("episodes.jsonl");
    let text = std::fs::read_to_string(&journal).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), 5, "a header and 4 episodes:\n{text}");
    // Stopped after two episodes, in the middle of writing the third.
    let cut = format!(
        "{}\n{}\n{}\n{}",
        lines[0],
        lines[1],
        lines[2],
        &lines[3][..40]
    );
    std::fs::write(&journal, cut).unwrap();
    // `report` reads a journal as it stands: the two finished episodes.
    let partial = dir.path().join("partial");
    let o = cogniplan(&[
        "report",
        "--episodes",
        journal.to_str().unwrap(),
        "--out",
        partial.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let p: Vec<serde_json::Value> =
        serde_json::from_slice(&std::fs::read(partial.join("episodes.json")).unwrap()).unwrap();
    assert_eq!(p.len(), 2);
    let o = run(&["--resume"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("2 of 4 episodes already done"),
        "{}",
        stderr(&o)
    );
    assert_eq!(episode_lines(&o), 2, "{}", stderr(&o));
    assert_eq!(read(), first);
    assert_eq!(
        std::fs::read_to_string(&journal).unwrap().lines().count(),
        5
    );
    // Nothing left to run.
    let o = run(&["--resume"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(episode_lines(&o), 0, "{}", stderr(&o));
    assert_eq!(read(), first);
    // Other settings than the journal's.
    let o = run(&["--resume", "--seed", "5"]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("other settings"), "{}", stderr(&o));
    assert!(!stderr(&o).contains("panicked"), "{}", stderr(&o));
}

/// A small `dataset inpaint` run: one episode per map of `spec`, written to `out`.
fn small_dataset(out: &Path, spec: &str) -> Output {
    small_dataset_with(out, spec, &[])
}

/// [`small_dataset`] with `extra` arguments.
fn small_dataset_with(out: &Path, spec: &str, extra: &[&str]) -> Output {
    let mut args = vec![
        "dataset",
        "inpaint",
        "--out",
        out.to_str().unwrap(),
        "--maps",
        spec,
        "--episodes",
        "1",
        "--growth",
        "0.5",
        "--jobs",
        "1",
    ];
    args.extend_from_slice(extra);
    cogniplan(&args)
}

/// `dataset inpaint` warns when held-out map seeds feed it, and stays quiet on training seeds.
#[test]
fn dataset_warns_when_held_out_seeds_feed_it() {
    let dir = tempfile::tempdir().unwrap();
    let run = |spec: &str, sub: &str| {
        let out = dir.path().join(sub);
        let o = small_dataset(&out, spec);
        assert!(o.status.success(), "{}", stderr(&o));
        assert!(out.join("manifest.jsonl").is_file());
        stderr(&o)
    };
    let held_out = run("generated:tunnel:2:999999", "a");
    assert!(
        held_out.contains("warning: 1 of the 2 maps have seeds >= 1000000"),
        "{held_out}"
    );
    assert!(!run("generated:tunnel:1:5", "b").contains("warning"));
}

/// A folder that holds a dataset is refused; `--overwrite` replaces it, removing the images the
/// old manifest listed and nothing else.
#[test]
fn dataset_into_a_dataset_folder_needs_overwrite() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("d");
    let o = small_dataset(&out, "generated:tunnel:2:5");
    assert!(o.status.success(), "{}", stderr(&o));
    let first = std::fs::read_to_string(out.join("manifest.jsonl")).unwrap();
    assert!(out.join("full/tunnel_6.png").is_file());
    std::fs::write(out.join("part/notes.txt"), "mine").unwrap();

    let o = small_dataset(&out, "generated:tunnel:1:5");
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("already holds a dataset"),
        "{}",
        stderr(&o)
    );
    assert!(stderr(&o).contains("--overwrite"), "{}", stderr(&o));
    assert_eq!(
        std::fs::read_to_string(out.join("manifest.jsonl")).unwrap(),
        first
    );

    let o = small_dataset_with(&out, "generated:tunnel:1:5", &["--overwrite"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let manifest = std::fs::read_to_string(out.join("manifest.jsonl")).unwrap();
    assert!(manifest.contains("\"full/tunnel_5.png\""), "{manifest}");
    assert!(!manifest.contains("tunnel_6"), "{manifest}");
    assert!(!out.join("full/tunnel_6.png").exists());
    let parts: Vec<String> = std::fs::read_dir(out.join("part"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert!(
        parts.iter().all(|p| !p.starts_with("tunnel_6")),
        "{parts:?}"
    );
    assert!(parts.iter().any(|p| p.starts_with("tunnel_5")), "{parts:?}");
    assert_eq!(
        std::fs::read_to_string(out.join("part/notes.txt")).unwrap(),
        "mine"
    );
}

/// `dataset inpaint --skip N` takes a set's maps after the first N, and each keeps the samples
/// (episode seeds) it has in the run that skips none; a skip that leaves nothing is an error.
#[test]
fn dataset_skip_keeps_each_maps_samples() {
    let dir = tempfile::tempdir().unwrap();
    let manifest = |skip: &str| {
        let out = dir.path().join(format!("skip{skip}"));
        let o = small_dataset_with(&out, "generated:tunnel:3:5", &["--skip", skip]);
        assert!(o.status.success(), "{}", stderr(&o));
        std::fs::read_to_string(out.join("manifest.jsonl")).unwrap()
    };
    let all = manifest("0");
    let skipped = manifest("2");
    let of_map = |m: &str, text: &str| -> Vec<String> {
        text.lines()
            .filter(|l| l.contains(&format!("\"full/{m}.png\"")))
            .map(String::from)
            .collect()
    };
    assert!(!of_map("tunnel_7", &all).is_empty());
    assert_eq!(of_map("tunnel_7", &skipped), of_map("tunnel_7", &all));
    assert!(of_map("tunnel_5", &skipped).is_empty());
    assert!(of_map("tunnel_6", &skipped).is_empty());
    let none = dir.path().join("none");
    fails_naming_the_set_once(
        &[
            "dataset",
            "inpaint",
            "--out",
            none.to_str().unwrap(),
            "--maps",
            "generated:tunnel:3:5",
            "--skip",
            "3",
        ],
        "generated:tunnel:3:5",
        "map set generated:tunnel:3:5 has 3 maps, all left out by --skip 3",
    );
}

/// A reader that goes away (`cogniplan bench ... | head -0`) ends the command quietly, not with a
/// panic on a failed print.
#[cfg(unix)]
#[test]
fn a_closed_stdout_is_not_a_panic() {
    use std::process::Stdio;
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("b");
    let mut child = Command::new(env!("CARGO_BIN_EXE_cogniplan"))
        .args(one_tunnel_bench("nearest", out.to_str().unwrap()))
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take()); // the reader is gone before anything is printed
    let o = child.wait_with_output().unwrap();
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(!e.contains("panicked"), "{e}");
    // The work itself was done before the print.
    assert!(dir.path().join("b/episodes.json").exists());
}

/// Runs a failing command, checks the message and that nothing panicked, and returns its stderr.
fn fails_with(args: &[&str], needle: &str) -> String {
    let o = cogniplan(args);
    let e = stderr(&o);
    assert!(!o.status.success(), "{args:?} succeeded");
    assert!(!e.contains("panicked"), "{args:?} panicked: {e}");
    assert!(
        e.to_lowercase().contains(&needle.to_lowercase()),
        "{args:?}: expected '{needle}' in: {e}"
    );
    e
}

/// Fails with `needle` in its message, and names the map set `set` once (no context repeats it).
fn fails_naming_the_set_once(args: &[&str], set: &str, needle: &str) {
    let e = fails_with(args, needle);
    assert_eq!(
        e.matches(set).count(),
        1,
        "{args:?}: '{set}' more than once in: {e}"
    );
}

#[test]
fn bad_input_gives_clear_errors() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let p = |n: &str| d.join(n).to_str().unwrap().to_string();
    let out = p("out");
    // Unreadable (missing) and garbage image. The system's reason is said once, not once per
    // error in the chain.
    let e = fails_with(
        &["explore", "--map", &p("missing.png"), "--out", &out],
        "missing.png",
    );
    let why = std::fs::read(d.join("missing.png"))
        .unwrap_err()
        .to_string();
    assert_eq!(e.matches(&why).count(), 1, "'{why}' not said once in: {e}");
    std::fs::write(d.join("garbage.png"), b"not a png at all").unwrap();
    fails_with(
        &["explore", "--map", &p("garbage.png"), "--out", &out],
        "garbage.png",
    );
    // Truncated image.
    let o = cogniplan(&[
        "maps",
        "generate",
        "--kind",
        "tunnel",
        "--count",
        "1",
        "--seed",
        "1",
        "--out",
        &p("m"),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let png = std::fs::read(d.join("m").join("tunnel_1.png")).unwrap();
    std::fs::write(d.join("trunc.png"), &png[..png.len() / 2]).unwrap();
    fails_with(
        &["explore", "--map", &p("trunc.png"), "--out", &out],
        "trunc.png",
    );
    // Malformed YAML.
    std::fs::write(d.join("bad.yaml"), "image: [unclosed\nresolution: 0.05\n").unwrap();
    fails_with(&["explore", "--map", &p("bad.yaml"), "--out", &out], "yaml");
    // A map with no free cell.
    let grey = image::GrayImage::from_pixel(20, 20, image::Luma([1u8]));
    grey.save(d.join("walls.png")).unwrap();
    fails_with(
        &["explore", "--map", &p("walls.png"), "--out", &out],
        "no free cell",
    );
    // A start inside a wall (the border ring of generated maps is occupied).
    let map = p("m/tunnel_1.png");
    fails_with(
        &["explore", "--map", &map, "--start", "0,0", "--out", &out],
        "obstacle",
    );
    fails_with(
        &["explore", "--map", &map, "--start", "1,x", "--out", &out],
        "not an integer",
    );
    // A goal outside the map.
    fails_with(
        &["navigate", "--map", &map, "--goal", "5000,3", "--out", &out],
        "outside",
    );
    // Unknown planner and a planner of the other task.
    fails_with(
        &[
            "explore",
            "--map",
            &map,
            "--planner",
            "magic",
            "--out",
            &out,
        ],
        "unknown planner",
    );
    fails_with(
        &[
            "explore",
            "--map",
            &map,
            "--planner",
            "dstar",
            "--out",
            &out,
        ],
        "does not support",
    );
    // Bad map set.
    fails_with(
        &[
            "bench",
            "--task",
            "explore",
            "--maps",
            "generated:castle:3",
            "--planners",
            "nearest",
            "--out",
            &out,
        ],
        "kind",
    );
    // Prediction: no model, bad |Z|, a belief with no known free cell.
    let belief = p("m/tunnel_1.png");
    fails_with(
        &[
            "predict",
            "--map",
            &belief,
            "--model",
            &p("none.onnx"),
            "--out",
            &out,
        ],
        "none.onnx",
    );
    fails_with(
        &[
            "predict",
            "--map",
            &belief,
            "--n",
            "9",
            "--model",
            &p("none.onnx"),
            "--out",
            &out,
        ],
        "1..=7",
    );
    let unknown = image::GrayImage::from_pixel(20, 20, image::Luma([127u8]));
    unknown.save(d.join("unknown.png")).unwrap();
    fails_with(
        &["predict", "--map", &p("unknown.png"), "--out", &out],
        "no known free cell",
    );
    assert!(!Path::new(&out).join("run.json").exists());
}

/// Input that used to panic, hang, lose results or be ignored is refused with a clear message
/// (a probe of the commands found each of these).
#[test]
fn edge_input_is_refused_before_any_work() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let p = |n: &str| d.join(n).to_str().unwrap().to_string();
    let out = p("out");
    let max = u64::MAX.to_string();
    // Seeds that overflow (panicked).
    fails_with(
        &[
            "maps", "generate", "--kind", "room", "--count", "2", "--seed", &max, "--out", &out,
        ],
        "does not fit in 64 bits",
    );
    fails_with(
        &[
            "maps", "generate", "--kind", "room", "--count", "0", "--out", &out,
        ],
        "--count must be at least 1",
    );
    let set = format!("generated:room:2:{max}");
    let bench = |extra: &[&str]| -> Vec<String> {
        let mut v: Vec<String> = ["bench", "--task", "explore", "--out", &p("b")]
            .iter()
            .map(|s| s.to_string())
            .collect();
        v.extend(extra.iter().map(|s| s.to_string()));
        v
    };
    let run = |v: Vec<String>, needle: &str| {
        let args: Vec<&str> = v.iter().map(String::as_str).collect();
        fails_with(&args, needle);
    };
    run(
        bench(&["--maps", &set, "--planners", "nearest"]),
        "SEED + COUNT - 1 must fit in 64 bits",
    );
    // A thread per requested job (hung), duplicates (counted twice), an empty selection.
    let one = ["--maps", "generated:room:1:5"];
    run(
        bench(&[&one[..], &["--planners", "nearest", "--jobs", "100000"]].concat()),
        "more than the 1024",
    );
    run(
        bench(&[&one[..], &["--planners", "nearest,nearest"]].concat()),
        "planner nearest is given twice",
    );
    run(
        bench(&[
            "--maps",
            "generated:room:1:5",
            "--maps",
            "generated:room:1:5",
            "--planners",
            "nearest",
        ]),
        "map room_5 is given twice",
    );
    run(
        bench(&[&one[..], &["--planners", "nearest", "--limit", "0"]].concat()),
        "--limit must be at least 1",
    );
    run(
        bench(&[&one[..], &["--planners", "nearest", "--max-steps", "0"]].concat()),
        "--max-steps must be at least 1",
    );
    // A misspelt planner leaves the run's journal as it was (it was emptied).
    let good: Vec<String> =
        bench(&[&one[..], &["--planners", "nearest", "--max-steps", "3"]].concat());
    let o = cogniplan(&good.iter().map(String::as_str).collect::<Vec<_>>());
    assert!(o.status.success(), "{}", stderr(&o));
    let journal = std::fs::read_to_string(d.join("b").join("episodes.jsonl")).unwrap();
    assert_eq!(journal.lines().count(), 2, "{journal}");
    run(
        bench(&[&one[..], &["--planners", "nearst"]].concat()),
        "unknown planner 'nearst'",
    );
    assert_eq!(
        std::fs::read_to_string(d.join("b").join("episodes.jsonl")).unwrap(),
        journal
    );
    // Explore: a goal, no steps, negative cells, no map, a folder, a mistyped models folder.
    let explore = ["explore", "--map", "generated:room:5", "--out", &out];
    fn with<'a>(base: &[&'a str], extra: &[&'a str]) -> Vec<&'a str> {
        [base, extra].concat()
    }
    fails_with(
        &with(&explore, &["--goal", "3,3"]),
        "--goal is for navigate",
    );
    fails_with(
        &with(&explore, &["--max-steps", "0"]),
        "--max-steps must be at least 1",
    );
    fails_with(&with(&explore, &["--start", "-1,5"]), "outside");
    fails_with(&with(&explore, &["--resolution", "NaN"]), "--resolution");
    fails_with(
        &with(&explore, &["--models", &p("no-such-folder")]),
        "is not a folder",
    );
    fails_with(&["explore", "--map", "", "--out", &out], "no map given");
    fails_with(
        &["explore", "--map", d.to_str().unwrap(), "--out", &out],
        "is a folder",
    );
    // A model window that would not fit in memory (aborted the process).
    let belief = image::GrayImage::from_pixel(8, 8, image::Luma([255u8]));
    belief.save(d.join("b.png")).unwrap();
    fails_with(
        &[
            "predict",
            "--map",
            &p("b.png"),
            "--window",
            "100000",
            "--out",
            &out,
        ],
        "up to 1024",
    );
}

/// Every `serve` flag can be set from the environment (containers are configured that way): its
/// help names a `COGNIPLAN_*` variable.
#[test]
fn every_serve_flag_has_an_environment_variable() {
    let o = cogniplan(&["serve", "--help"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let help = String::from_utf8_lossy(&o.stdout);
    let lines: Vec<&str> = help.lines().collect();
    let mut flags = 0;
    for (i, l) in lines.iter().enumerate() {
        let l = l.trim_start();
        if !l.starts_with("--") || l.starts_with("--help") {
            continue;
        }
        flags += 1;
        let text = lines.get(i + 1).copied().unwrap_or("");
        assert!(
            text.contains("[env: COGNIPLAN_"),
            "{l}: no variable in '{text}'"
        );
    }
    assert!(flags >= 15, "only {flags} flags in:\n{help}");
}

/// `predict` with no `--model`, run from a folder without `models/`, uses the generator embedded in
/// the binary: it writes |Z| layouts, the uncertainty map and the panel, and every layout keeps the
/// belief's known cells.
#[test]
fn predict_falls_back_to_the_embedded_generator() {
    let dir = tempfile::tempdir().unwrap();
    // A 60x60 belief: unknown, with a known 20x20 room (walls on its border) in the middle.
    let mut belief = image::GrayImage::from_pixel(60, 60, image::Luma([127u8]));
    for y in 20..40 {
        for x in 20..40 {
            let wall = x == 20 || x == 39 || y == 20 || y == 39;
            let door = wall && x == 39 && (28..32).contains(&y);
            let v = if wall && !door { 1u8 } else { 255 };
            belief.put_pixel(x, y, image::Luma([v]));
        }
    }
    belief.save(dir.path().join("belief.png")).unwrap();
    let o = Command::new(env!("CARGO_BIN_EXE_cogniplan"))
        .current_dir(dir.path())
        .args(["predict", "--map", "belief.png", "--n", "4", "--out", "p"])
        .output()
        .expect("run cogniplan");
    assert!(o.status.success(), "{}", stderr(&o));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        stdout.contains("predicted 4 layouts") && stdout.contains("the embedded generator"),
        "{stdout}"
    );
    let out = dir.path().join("p");
    for f in ["uncertainty.png", "panel.png"] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
    for k in 0..4 {
        let layout = image::open(out.join(format!("layout_{k}.png")))
            .unwrap()
            .to_luma8();
        assert_eq!(layout.dimensions(), (60, 60));
        for (x, y, p) in belief.enumerate_pixels() {
            if p.0[0] != 127 {
                assert_eq!(
                    layout.get_pixel(x, y).0[0] > 127,
                    p.0[0] == 255,
                    "layout {k} changed known cell ({x}, {y})"
                );
            }
        }
    }
    assert!(!out.join("layout_4.png").exists());
}

/// `eval inpaint --bands` splits the evaluated cells by distance from known free space: the bands
/// partition the range, so their counts add up to the whole table's; bad bands are a clear error.
#[test]
fn eval_inpaint_scores_by_distance_band() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("data");
    let o = small_dataset(&data, "generated:tunnel:1:5");
    assert!(o.status.success(), "{}", stderr(&o));
    let out = dir.path().join("eval");
    let o = cogniplan(&[
        "eval",
        "inpaint",
        "--data",
        data.to_str().unwrap(),
        "--limit",
        "2",
        "--range",
        "20",
        "--bands",
        "5,12,20",
        "--threads",
        "1",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let read = |f: &str| -> serde_json::Value {
        serde_json::from_slice(&std::fs::read(out.join(f)).unwrap()).unwrap()
    };
    let whole = read("inpaint_eval.json");
    let bands = read("inpaint_eval_bands.json");
    assert_eq!(bands["bands"], serde_json::json!([5, 12, 20]));
    let per = bands["per"]["all"].as_array().unwrap();
    assert_eq!(per.len(), 3);
    for field in ["tp", "fp", "fn_", "tn"] {
        let sum: u64 = per
            .iter()
            .map(|b| b["model_mean"][field].as_u64().unwrap())
            .sum();
        assert_eq!(sum, whole["all"]["model_mean"][field].as_u64().unwrap());
    }
    // Every band holds cells (a growing tunnel belief has unknown cells at each distance).
    assert!(
        per.iter()
            .all(|b| b["model_mean"]["tn"].as_u64().unwrap() > 0)
    );
    let md = std::fs::read_to_string(out.join("inpaint_eval.md")).unwrap();
    assert!(md.contains("By distance from known free space"), "{md}");
    assert!(md.contains("| all | 5–12 | 2.0–4.8 |"), "{md}");
    let png = image::open(out.join("inpaint_eval_bands.png")).unwrap();
    assert!(png.width() > 100 && png.height() > 100);
    fails_with(
        &[
            "eval",
            "inpaint",
            "--data",
            data.to_str().unwrap(),
            "--bands",
            "10,5",
            "--out",
            out.to_str().unwrap(),
        ],
        "strictly increasing",
    );
    // A broken manifest is named with its line; an empty selection is an error, not a table.
    let eval = |extra: &[&str]| {
        let mut v = vec!["eval", "inpaint", "--data", data.to_str().unwrap()];
        v.extend_from_slice(extra);
        v.extend_from_slice(&["--out", out.to_str().unwrap()]);
        v.iter().map(|s| s.to_string()).collect::<Vec<String>>()
    };
    let run = |v: Vec<String>, needle: &str| {
        fails_with(&v.iter().map(String::as_str).collect::<Vec<_>>(), needle);
    };
    run(
        eval(&["--limit", "0"]),
        "has no samples to evaluate (--limit 0)",
    );
    let manifest = data.join("manifest.jsonl");
    let text = std::fs::read_to_string(&manifest).unwrap();
    let n = text.lines().count();
    std::fs::write(&manifest, format!("{text}{{\"part\": 3}}\n")).unwrap();
    run(
        eval(&[]),
        &format!("manifest.jsonl line {}: malformed", n + 1),
    );
}

/// A navigation bench keeps each episode's shortest route on the true map: travel is never
/// shorter than it, and the table gives SPL.
#[test]
fn navigation_bench_records_the_shortest_route_and_spl() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("nav");
    let o = cogniplan(&[
        "bench",
        "--task",
        "navigate",
        "--maps",
        "generated:tunnel:2:930000",
        "--planners",
        "astar,dstar",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let recs: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("episodes.json")).unwrap()).unwrap();
    let recs = recs.as_array().unwrap();
    assert_eq!(recs.len(), 4);
    for r in recs {
        let (travel, best) = (
            r["travel_m"].as_f64().unwrap(),
            r["optimal_m"].as_f64().unwrap(),
        );
        assert!(best > 0.0 && travel >= best - 1e-9, "{r}");
    }
    let table = std::fs::read_to_string(out.join("table.md")).unwrap();
    assert!(table.contains("SPL (mean;"), "{table}");
}
