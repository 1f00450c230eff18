//! `planner-proc solve` end to end: WTA and JSON files, the JSON output, and bad input (field
//! path on stderr, non-zero exit, nothing on stdout).

// Helpers outside #[test] functions are not covered by clippy.toml's allow-*-in-tests.
#![allow(clippy::unwrap_used, clippy::expect_used)]
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn planner(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_planner-proc"))
        .args(args)
        .output()
        .expect("run planner-proc")
}

fn wta_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../shared/bench/wta")
}

fn json_of(out: &Output) -> serde_json::Value {
    assert!(
        out.status.success(),
        "stderr: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("one JSON object on stdout")
}

fn write_instance(text: &str) -> tempfile::NamedTempFile {
    let mut f = tempfile::NamedTempFile::new().unwrap();
    f.write_all(text.as_bytes()).unwrap();
    f
}

#[test]
fn solve_wta_file() {
    let path = wta_dir().join("wta_50x100x1.txt");
    if !path.exists() {
        println!(
            "note: {} absent, WTA end-to-end test skipped",
            path.display()
        );
        return;
    }
    let path = path.to_str().unwrap();
    let fips = json_of(&planner(&[
        "solve",
        "--instance",
        path,
        "--json",
        "--time-limit-ms",
        "300",
        "--seed",
        "3",
    ]));
    let greedy = json_of(&planner(&[
        "solve",
        "--instance",
        path,
        "--json",
        "--algorithm",
        "greedy",
        "--format",
        "wta",
    ]));
    for v in [&fips, &greedy] {
        let a = v["assignment"].as_array().unwrap();
        assert_eq!(a.len(), 50);
        assert!(
            a.iter()
                .all(|x| x.is_null() || x.as_u64().is_some_and(|j| j < 100))
        );
        assert_eq!(v["feasible"], true);
        assert_eq!(v["cost"], 0.0);
        let (w, r, ub) = (
            v["objective"].as_f64().unwrap(),
            v["residual"].as_f64().unwrap(),
            v["upper_bound"].as_f64().unwrap(),
        );
        // Σ V of the file is 5521.
        assert!((w + r - 5521.0).abs() < 1e-6);
        assert!(ub >= w);
        // The best known survival is 1734.3023: nothing may claim better.
        assert!(r >= 1734.30);
        for key in ["elapsed_ms", "iterations"] {
            assert!(v[key].is_number(), "{key}");
        }
    }
    assert_eq!(fips["algorithm"], "fips");
    assert_eq!(greedy["algorithm"], "greedy");
    // FIPS starts from the greedy answer, so it can only be better.
    assert!(fips["objective"].as_f64().unwrap() >= greedy["objective"].as_f64().unwrap());
}

const SMALL: &str = r#"{
  "objective": "saturating",
  "weights": [0.9, 0.5, 0.7],
  "p": [[0.8, 0.2, 0.4], [0.3, 0.9, 0.1], [0.6, 0.6, 0.6], [0.5, 0.1, 0.9]],
  "cost": [[1.0, 0.5, null], [0.4, 1.2, 0.8], [0.7, 0.7, 0.7], [null, 0.3, 0.9]],
  "budget": 2.0,
  "capacity": [2, 1, null]
}"#;

#[test]
fn solve_json_file_with_every_algorithm() {
    let f = write_instance(SMALL);
    let path = f.path().to_str().unwrap();
    let exact = json_of(&planner(&[
        "solve",
        "--instance",
        path,
        "--json",
        "--algorithm",
        "exact",
    ]));
    let fips = json_of(&planner(&[
        "solve",
        "--instance",
        path,
        "--json",
        "--time-limit-ms",
        "200",
    ]));
    let greedy = json_of(&planner(&[
        "solve",
        "--instance",
        path,
        "--json",
        "--algorithm",
        "greedy",
    ]));
    let w = |v: &serde_json::Value| v["objective"].as_f64().unwrap();
    for v in [&exact, &fips, &greedy] {
        assert_eq!(v["feasible"], true);
        assert!(v["cost"].as_f64().unwrap() <= 2.0 + 1e-9);
        assert_eq!(v["assignment"].as_array().unwrap().len(), 4);
        assert!(w(v) <= w(&exact) + 1e-9);
        assert!(v["upper_bound"].as_f64().unwrap() >= w(&exact) - 1e-9);
    }
    // The summary form is for people: one line with W and the bound.
    let out = planner(&["solve", "--instance", path, "--algorithm", "exact"]);
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(
        text.starts_with("exact: W = ") && text.contains("proved optimal"),
        "{text}"
    );
}

/// Bad input: non-zero exit, the field path and the file on stderr, nothing on stdout.
fn rejects(text: &str, expect: &[&str], extra: &[&str]) {
    let f = write_instance(text);
    let path = f.path().to_str().unwrap();
    let mut args = vec!["solve", "--instance", path, "--json"];
    args.extend_from_slice(extra);
    let out = planner(&args);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "accepted: {text}");
    assert!(
        out.stdout.is_empty(),
        "printed: {}",
        String::from_utf8_lossy(&out.stdout)
    );
    assert!(stderr.contains(path), "file not named: {stderr}");
    for e in expect {
        assert!(stderr.contains(e), "missing {e:?} in: {stderr}");
    }
}

#[test]
fn bad_input_is_refused_with_the_field_path() {
    rejects(
        r#"{"weights": [1, 2], "p": [[0.5, 0.5], [0.5]]}"#,
        &["p[1]", "expected 2 entries"],
        &[],
    );
    rejects(
        r#"{"weights": [1, 2], "p": [[0.5, 0.5], [0.5, 1.2]]}"#,
        &["p[1][1]", "outside [0, 1]"],
        &[],
    );
    rejects(
        "{\"weights\": [1, 2],\n \"p\": [[0.5, NaN]]}",
        &["p[0][1]", "NaN", "line 2"],
        &[],
    );
    rejects(
        r#"{"weights": [1, -2], "p": [[0.5, 0.5]]}"#,
        &["weights[1]", "-2"],
        &[],
    );
    rejects(
        r#"{"weights": [1], "p": [[0.5]], "cost": [[-1]]}"#,
        &["cost[0][0]"],
        &[],
    );
    rejects(r#"{"weights": [1], "p": [[0.5]"#, &["malformed JSON"], &[]);
    rejects("2 1 1\n5\n0 0 0.5\n1 0 2\n", &["p[1][0]", "line 4"], &[]);
    // A JSON file forced through the WTA reader.
    rejects(SMALL, &["line 1"], &["--format", "wta"]);
    // Exact refuses a large instance instead of running for ever.
    let mut big = String::from("{\"weights\": [1, 1, 1, 1, 1, 1], \"p\": [");
    for i in 0..30 {
        big.push_str(if i > 0 {
            ",[0.5,0.5,0.5,0.5,0.5,0.5]"
        } else {
            "[0.5,0.5,0.5,0.5,0.5,0.5]"
        });
    }
    big.push_str("]}");
    rejects(&big, &["too large for exact"], &["--algorithm", "exact"]);
}

#[test]
fn missing_file_is_an_error() {
    let out = planner(&["solve", "--instance", "/nonexistent/instance.json"]);
    assert!(!out.status.success());
    assert!(out.stdout.is_empty());
    assert!(String::from_utf8_lossy(&out.stderr).contains("/nonexistent/instance.json"));
}

/// Headers and shapes that promise more than the limits or the file hold: refused with exit
/// status 2 before anything of their size is allocated (each used to abort with exit 134).
#[test]
fn oversized_instances_are_refused_before_allocating() {
    let mut wta = String::from("1 100 16777216\n");
    wta.push_str(&"1\n".repeat(100));
    for j in 0..100 {
        wta.push_str(&format!("0 {j} 0.5\n"));
    }
    let json = format!(
        "{{\"weights\": [{}], \"p\": [{}]}}",
        vec!["1"; 1_000_000].join(","),
        vec!["[]"; 1_000_000].join(",")
    );
    for (text, expect) in [
        (wta.as_str(), "too many robots"),
        ("0 1000000000000 1\n", "file ends after 0 of 1000000000000"),
        (
            json.as_str(),
            "exceed the limit of 16777216 robot–goal pairs",
        ),
    ] {
        rejects(text, &[expect], &[]);
        let f = write_instance(text);
        let out = planner(&["solve", "--instance", f.path().to_str().unwrap()]);
        assert_eq!(out.status.code(), Some(2), "{expect}");
    }
}

#[test]
fn special_files_and_out_of_range_options_are_refused() {
    let out = planner(&["solve", "--instance", "/dev/zero"]);
    assert_eq!(out.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("/dev/zero") && stderr.contains("not a regular file"),
        "{stderr}"
    );
    let f = write_instance(SMALL);
    let out = planner(&[
        "solve",
        "--instance",
        f.path().to_str().unwrap(),
        "--time-limit-ms",
        "18446744073709551615",
    ]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--time-limit-ms"));
    let dir = tempfile::tempdir().unwrap();
    let out = planner(&["bench", "--json", dir.path().to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("is a directory"));
}

/// The in-loop replay of a dumped problem (`--no-time-limit`, iterations and a stall stop)
/// is deterministic: the same seed gives the same answer, and the stall stop ends it early.
#[test]
fn in_loop_replay_stops_on_iterations_and_repeats() {
    let problem = planner_proc::generate::in_loop(300, 4).unwrap();
    let f = write_instance(&planner_proc::instance::to_json(&problem).to_string());
    let path = f.path().to_str().unwrap();
    let args = [
        "solve",
        "--instance",
        path,
        "--json",
        "--seed",
        "2015",
        "--max-iterations",
        "12",
        "--stall-iterations",
        "6",
        "--no-time-limit",
        "--copy-search",
        "off",
    ];
    let (a, b) = (json_of(&planner(&args)), json_of(&planner(&args)));
    assert_eq!(a["assignment"], b["assignment"]);
    assert_eq!(a["objective"], b["objective"]);
    assert!(a["iterations"].as_u64().unwrap() <= 12);
    assert_eq!(a["feasible"], true);
}
