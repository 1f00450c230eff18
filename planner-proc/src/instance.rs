//! Instance files: the JSON instance format of issue 3 and the WTA text format of the public
//! instances (Andersen, Pavlikov & Toffolo 2022; `docs/MODEL.md`).
//!
//! JSON: `{"objective": "saturating"|"additive", "weights": [m], "p": [n][m],
//! "cost": [n][m] (null = ineligible), "budget": number|null, "capacity": [m] (null = unlimited),
//! "robot_ids": [n], "goal_ids": [m]}`; only `weights` and `p` are required. Unknown fields are
//! rejected so that a misspelt `budget` is not silently ignored.
//!
//! WTA: header `m n mu`, then `n` target values, then `m·n` lines `i j p`. Weapon `i` with `mu`
//! uses becomes robots `i*mu .. i*mu+mu-1`, each taking one goal; no cost, no budget.

use crate::model::{ModelError, ObjectiveKind, Problem, ProblemSpec};
use serde_json::Value;
use std::path::Path;

/// The largest instance file read, bytes (the WTA files of `shared/bench` are under 0.5 MiB);
/// larger ones, and anything that is no regular file (`/dev/zero`, a FIFO), are refused.
pub const MAX_INSTANCE_BYTES: u64 = 16 << 20;

/// The most robots of an instance (after WTA's expansion of weapons into uses).
pub const MAX_ROBOTS: usize = 1 << 20;

/// The most robot–goal pairs of an instance: the problem keeps an effect and a cost per pair
/// (16 bytes), so an instance stays under 256 MiB however its header is written.
pub const MAX_PAIRS: usize = 1 << 24;

/// Refuses `robots × goals` beyond [`MAX_PAIRS`] before anything of that size is allocated.
fn check_pairs(robots: usize, goals: usize) -> Result<(), String> {
    match robots.checked_mul(goals) {
        Some(pairs) if pairs <= MAX_PAIRS => Ok(()),
        _ => Err(format!(
            "{robots} robots × {goals} goals exceed the limit of {MAX_PAIRS} robot–goal pairs"
        )),
    }
}

/// Instance file format.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Format {
    /// Detect from the content: `{` starts JSON, a digit starts WTA.
    #[default]
    Auto,
    /// The JSON instance format.
    Json,
    /// The WTA text format.
    Wta,
}

/// Why an instance could not be read. Field paths look like `p[3][7]`.
#[derive(Debug, thiserror::Error)]
pub enum InstanceError {
    /// The file could not be read (or is no regular file, or too large).
    #[error(transparent)]
    Read(#[from] bus::user_files::InputError),
    /// Not valid JSON.
    #[error(
        "malformed JSON at line {line}, column {column}{}: {message}",
        at_field(field)
    )]
    Json {
        /// 1-based line.
        line: usize,
        /// 1-based column.
        column: usize,
        /// Field being read where the syntax broke, if known.
        field: Option<String>,
        /// serde_json's description.
        message: String,
    },
    /// A JSON field has the wrong type or is unknown.
    #[error("{field}: {reason}")]
    Field {
        /// Path of the field.
        field: String,
        /// What is wrong.
        reason: String,
    },
    /// The WTA text is malformed.
    #[error("line {line}: {field}{}{reason}", if field.is_empty() { "" } else { ": " })]
    Wta {
        /// 1-based line.
        line: usize,
        /// Field path (`p[i][j]` with i the weapon), may be empty.
        field: String,
        /// What is wrong.
        reason: String,
    },
    /// The values are invalid for the model.
    #[error(transparent)]
    Model(#[from] ModelError),
    /// Neither JSON nor WTA.
    #[error(
        "cannot detect the format: expected JSON (starting with '{{') or WTA text (starting with a number); use --format"
    )]
    UnknownFormat,
}

fn at_field(field: &Option<String>) -> String {
    field
        .as_ref()
        .map(|f| format!(" (in {f})"))
        .unwrap_or_default()
}

/// Reads an instance file.
pub fn load(path: &Path, format: Format) -> Result<Problem, InstanceError> {
    let text = bus::user_files::read_text(path, MAX_INSTANCE_BYTES)?;
    parse(&text, format)
}

/// Parses instance text in the given (or detected) format.
pub fn parse(text: &str, format: Format) -> Result<Problem, InstanceError> {
    let format = match format {
        Format::Auto => detect(text)?,
        f => f,
    };
    match format {
        Format::Json => parse_json(text),
        Format::Wta => parse_wta(text),
        Format::Auto => Err(InstanceError::UnknownFormat),
    }
}

fn detect(text: &str) -> Result<Format, InstanceError> {
    match text.trim_start().chars().next() {
        Some('{') | Some('[') => Ok(Format::Json),
        Some(c) if c.is_ascii_digit() => Ok(Format::Wta),
        _ => Err(InstanceError::UnknownFormat),
    }
}

fn field_err(field: impl Into<String>, reason: impl Into<String>) -> InstanceError {
    InstanceError::Field {
        field: field.into(),
        reason: reason.into(),
    }
}

fn describe(v: &Value) -> String {
    match v {
        Value::Null => "null".into(),
        Value::Bool(b) => format!("boolean {b}"),
        Value::Number(n) => format!("number {n}"),
        Value::String(s) => format!("string {s:?}"),
        Value::Array(_) => "an array".into(),
        Value::Object(_) => "an object".into(),
    }
}

fn number(v: &Value, field: &str) -> Result<f64, InstanceError> {
    v.as_f64()
        .ok_or_else(|| field_err(field, format!("expected a number, found {}", describe(v))))
}

fn array<'v>(v: &'v Value, field: &str) -> Result<&'v Vec<Value>, InstanceError> {
    v.as_array()
        .ok_or_else(|| field_err(field, format!("expected an array, found {}", describe(v))))
}

fn u32_of(v: &Value, field: &str) -> Result<u32, InstanceError> {
    v.as_u64()
        .and_then(|x| u32::try_from(x).ok())
        .ok_or_else(|| {
            field_err(
                field,
                format!(
                    "expected an integer in 0..=4294967295, found {}",
                    describe(v)
                ),
            )
        })
}

const FIELDS: [&str; 8] = [
    "objective",
    "weights",
    "p",
    "cost",
    "budget",
    "capacity",
    "robot_ids",
    "goal_ids",
];

fn parse_json(text: &str) -> Result<Problem, InstanceError> {
    let root: Value = serde_json::from_str(text).map_err(|e| {
        let (line, column) = (e.line(), e.column());
        let mut message = e.to_string();
        // serde_json appends " at line L column C"; we report those separately.
        if let Some(pos) = message.rfind(" at line ") {
            message.truncate(pos);
        }
        let offset = byte_offset(text, line, column);
        let rest = text.get(offset.saturating_sub(1)..).unwrap_or("");
        let rest = rest.trim_start_matches([',', ':', ' ', '[']);
        if rest.starts_with("NaN") || rest.starts_with("Infinity") || rest.starts_with("-Infinity")
        {
            message.push_str(" (NaN and Infinity are not JSON numbers)");
        }
        InstanceError::Json {
            line,
            column,
            field: json_path_at(text, offset),
            message,
        }
    })?;
    let obj = root.as_object().ok_or_else(|| {
        field_err(
            "(root)",
            format!("expected an object, found {}", describe(&root)),
        )
    })?;
    for key in obj.keys() {
        if !FIELDS.contains(&key.as_str()) {
            return Err(field_err(
                key.clone(),
                format!("unknown field (expected one of {})", FIELDS.join(", ")),
            ));
        }
    }
    let objective = match obj.get("objective") {
        None | Some(Value::Null) => ObjectiveKind::Saturating,
        Some(Value::String(s)) if s == "saturating" => ObjectiveKind::Saturating,
        Some(Value::String(s)) if s == "additive" => ObjectiveKind::Additive,
        Some(v) => {
            return Err(field_err(
                "objective",
                format!(
                    "expected \"saturating\" or \"additive\", found {}",
                    describe(v)
                ),
            ));
        }
    };
    let weights = array(
        obj.get("weights")
            .ok_or_else(|| field_err("weights", "missing (one value per goal)"))?,
        "weights",
    )?
    .iter()
    .enumerate()
    .map(|(j, v)| number(v, &format!("weights[{j}]")))
    .collect::<Result<Vec<_>, _>>()?;
    let p_rows = array(
        obj.get("p")
            .ok_or_else(|| field_err("p", "missing (one row per robot)"))?,
        "p",
    )?;
    check_pairs(p_rows.len(), weights.len()).map_err(|reason| field_err("p", reason))?;
    let mut p = Vec::with_capacity(p_rows.len());
    for (i, row) in p_rows.iter().enumerate() {
        let row = array(row, &format!("p[{i}]"))?;
        p.push(
            row.iter()
                .enumerate()
                .map(|(j, v)| number(v, &format!("p[{i}][{j}]")))
                .collect::<Result<Vec<_>, _>>()?,
        );
    }
    let cost = match obj.get("cost") {
        None | Some(Value::Null) => None,
        Some(v) => {
            let rows = array(v, "cost")?;
            let mut cost = Vec::with_capacity(rows.len());
            for (i, row) in rows.iter().enumerate() {
                let row = array(row, &format!("cost[{i}]"))?;
                cost.push(
                    row.iter()
                        .enumerate()
                        .map(|(j, v)| match v {
                            Value::Null => Ok(None),
                            v => number(v, &format!("cost[{i}][{j}]")).map(Some),
                        })
                        .collect::<Result<Vec<_>, _>>()?,
                );
            }
            Some(cost)
        }
    };
    let budget = match obj.get("budget") {
        None | Some(Value::Null) => None,
        Some(v) => Some(number(v, "budget")?),
    };
    let capacity = match obj.get("capacity") {
        None | Some(Value::Null) => None,
        Some(v) => Some(
            array(v, "capacity")?
                .iter()
                .enumerate()
                .map(|(j, v)| match v {
                    Value::Null => Ok(None),
                    v => u32_of(v, &format!("capacity[{j}]")).map(Some),
                })
                .collect::<Result<Vec<_>, _>>()?,
        ),
    };
    let ids = |key: &str| -> Result<Option<Vec<u32>>, InstanceError> {
        match obj.get(key) {
            None | Some(Value::Null) => Ok(None),
            Some(v) => array(v, key)?
                .iter()
                .enumerate()
                .map(|(k, v)| u32_of(v, &format!("{key}[{k}]")))
                .collect::<Result<Vec<_>, _>>()
                .map(Some),
        }
    };
    let robot_ids = ids("robot_ids")?;
    let goal_ids = ids("goal_ids")?;
    Ok(Problem::new(ProblemSpec {
        objective,
        weights,
        p,
        cost,
        budget,
        capacity,
        robot_ids,
        goal_ids,
    })?)
}

/// Byte offset of a 1-based (line, column) position as serde_json reports it.
fn byte_offset(text: &str, line: usize, column: usize) -> usize {
    let mut offset = 0;
    for (k, l) in text.split_inclusive('\n').enumerate() {
        if k + 1 == line {
            return (offset + column).min(text.len());
        }
        offset += l.len();
    }
    text.len()
}

enum Frame {
    Object {
        key: Option<String>,
        expect_key: bool,
    },
    Array {
        index: usize,
    },
}

/// Best-effort path (`p[3][7]`) of the value being read at byte `offset`, found by scanning the
/// prefix; used only to make syntax errors point at a field.
fn json_path_at(text: &str, offset: usize) -> Option<String> {
    let bytes = text.as_bytes();
    let end = offset.min(bytes.len());
    let mut stack: Vec<Frame> = Vec::new();
    let mut k = 0;
    while k < end {
        match bytes[k] {
            b'{' => stack.push(Frame::Object {
                key: None,
                expect_key: true,
            }),
            b'[' => stack.push(Frame::Array { index: 0 }),
            b'}' | b']' => {
                stack.pop();
            }
            b',' => match stack.last_mut() {
                Some(Frame::Array { index }) => *index += 1,
                Some(Frame::Object { expect_key, .. }) => *expect_key = true,
                None => {}
            },
            b'"' => {
                let start = k + 1;
                k += 1;
                while k < bytes.len() && bytes[k] != b'"' {
                    if bytes[k] == b'\\' {
                        k += 1;
                    }
                    k += 1;
                }
                if let Some(Frame::Object { key, expect_key }) = stack.last_mut()
                    && *expect_key
                {
                    *key = text.get(start..k.min(bytes.len())).map(str::to_string);
                    *expect_key = false;
                }
            }
            _ => {}
        }
        k += 1;
    }
    let mut path = String::new();
    for frame in &stack {
        match frame {
            Frame::Object { key: Some(key), .. } => {
                if !path.is_empty() {
                    path.push('.');
                }
                path.push_str(key);
            }
            Frame::Object { key: None, .. } => {}
            Frame::Array { index } => path.push_str(&format!("[{index}]")),
        }
    }
    (!path.is_empty()).then_some(path)
}

fn parse_wta(text: &str) -> Result<Problem, InstanceError> {
    let wta = |line: usize, field: String, reason: String| InstanceError::Wta {
        line,
        field,
        reason,
    };
    let mut lines = text
        .lines()
        .enumerate()
        .map(|(k, l)| (k + 1, l.trim()))
        .filter(|(_, l)| !l.is_empty());
    let (hline, header) = lines.next().ok_or_else(|| {
        wta(
            1,
            String::new(),
            "empty file (expected header `m n mu`)".into(),
        )
    })?;
    let h: Vec<&str> = header.split_whitespace().collect();
    if h.len() != 3 {
        return Err(wta(
            hline,
            "header".into(),
            format!("expected `m n mu` (3 integers), found {header:?}"),
        ));
    }
    let int = |s: &str, name: &str| -> Result<usize, InstanceError> {
        s.parse::<usize>().map_err(|_| {
            wta(
                hline,
                name.into(),
                format!("expected a non-negative integer, found {s:?}"),
            )
        })
    };
    let weapons = int(h[0], "m")?;
    let targets = int(h[1], "n")?;
    let mu = int(h[2], "mu")?;
    if mu == 0 {
        return Err(wta(
            hline,
            "mu".into(),
            "uses per weapon must be >= 1".into(),
        ));
    }
    let robots = weapons
        .checked_mul(mu)
        .filter(|&r| r <= MAX_ROBOTS)
        .ok_or_else(|| {
            wta(
                hline,
                "m".into(),
                format!("too many robots (m * mu > {MAX_ROBOTS})"),
            )
        })?;
    check_pairs(robots, targets).map_err(|reason| wta(hline, "n".into(), reason))?;
    // Sized by what the file holds, not by what its header claims (`0 1000000000000 1`).
    let mut weights = Vec::with_capacity(targets.min(text.len() / 2));
    for j in 0..targets {
        let (line, l) = lines.next().ok_or_else(|| {
            wta(
                hline,
                format!("V[{j}]"),
                format!("file ends after {j} of {targets} target values"),
            )
        })?;
        let v: f64 = l.parse().map_err(|_| {
            wta(
                line,
                format!("V[{j}]"),
                format!("expected a number, found {l:?}"),
            )
        })?;
        if !v.is_finite() || v < 0.0 {
            return Err(wta(
                line,
                format!("V[{j}]"),
                format!("target value {v} is not a finite number >= 0"),
            ));
        }
        weights.push(v);
    }
    // The given pairs, as many as the file has lines: the dense matrix is built only once
    // all m·n are known to be there.
    let mut given = std::collections::BTreeMap::new();
    for (line, l) in lines {
        let t: Vec<&str> = l.split_whitespace().collect();
        if t.len() != 3 {
            return Err(wta(
                line,
                String::new(),
                format!("expected `i j p`, found {l:?}"),
            ));
        }
        let i: usize = t[0].parse().ok().filter(|&i| i < weapons).ok_or_else(|| {
            wta(
                line,
                "i".into(),
                format!("weapon index {:?} not in 0..{weapons}", t[0]),
            )
        })?;
        let j: usize = t[1].parse().ok().filter(|&j| j < targets).ok_or_else(|| {
            wta(
                line,
                "j".into(),
                format!("target index {:?} not in 0..{targets}", t[1]),
            )
        })?;
        let field = format!("p[{i}][{j}]");
        let v: f64 = t[2].parse().map_err(|_| {
            wta(
                line,
                field.clone(),
                format!("expected a number, found {:?}", t[2]),
            )
        })?;
        if !(0.0..=1.0).contains(&v) {
            return Err(wta(line, field, format!("probability {v} outside [0, 1]")));
        }
        if given.insert((i, j), v).is_some() {
            return Err(wta(line, field, "pair given twice".into()));
        }
    }
    // Every key is in 0..m × 0..n and none twice: all are there iff there are m·n of them.
    let seen = given.len();
    if seen != weapons * targets {
        let missing = (0..weapons)
            .flat_map(|i| (0..targets).map(move |j| (i, j)))
            .find(|k| !given.contains_key(k))
            .unwrap_or((0, 0));
        return Err(wta(
            text.lines().count(),
            format!("p[{}][{}]", missing.0, missing.1),
            format!("missing ({seen} of {} pairs given)", weapons * targets),
        ));
    }
    let mut p: Vec<Vec<f64>> = vec![Vec::with_capacity(targets); weapons];
    for ((i, _), v) in given {
        p[i].push(v);
    }
    let mut rows = Vec::with_capacity(robots);
    for row in p {
        for _ in 0..mu {
            rows.push(row.clone());
        }
    }
    Ok(Problem::new(ProblemSpec {
        objective: ObjectiveKind::Saturating,
        weights,
        p: rows,
        ..ProblemSpec::default()
    })?)
}

/// The problem in the JSON instance format (round-trips through [`parse`]).
pub fn to_json(problem: &Problem) -> Value {
    let n = problem.robots();
    let m = problem.goals();
    let p: Vec<Vec<f64>> = (0..n)
        .map(|i| (0..m).map(|j| problem.e(i, j)).collect())
        .collect();
    let cost: Vec<Vec<Option<f64>>> = (0..n)
        .map(|i| {
            (0..m)
                .map(|j| {
                    let c = problem.cost(i, j);
                    c.is_finite().then_some(c)
                })
                .collect()
        })
        .collect();
    let capacity: Vec<Option<u32>> = (0..m)
        .map(|j| {
            let u = problem.capacity(j);
            (u != crate::model::UNLIMITED).then_some(u)
        })
        .collect();
    serde_json::json!({
        "objective": problem.objective_kind(),
        "weights": problem.weights(),
        "p": p,
        "cost": cost,
        "budget": problem.budget(),
        "capacity": capacity,
        "robot_ids": problem.robot_ids(),
        "goal_ids": problem.goal_ids(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn err(text: &str) -> String {
        parse(text, Format::Auto).unwrap_err().to_string()
    }

    #[test]
    fn json_round_trip() {
        let text = r#"{"objective": "additive", "weights": [1, 2.5],
            "p": [[0.5, 0.25], [0, 1]], "cost": [[1, null], [0.5, 2]], "budget": 2,
            "capacity": [1, null], "robot_ids": [7, 3], "goal_ids": [10, 11]}"#;
        let pb = parse(text, Format::Auto).unwrap();
        assert_eq!(pb.objective_kind(), ObjectiveKind::Additive);
        assert_eq!((pb.robots(), pb.goals()), (2, 2));
        assert!(!pb.eligible(0, 1));
        assert_eq!(pb.capacity(0), 1);
        assert_eq!(pb.robot_ids(), &[7, 3]);
        let again = parse(&to_json(&pb).to_string(), Format::Json).unwrap();
        assert_eq!(again, pb);
    }

    #[test]
    fn json_errors_name_the_field() {
        let e = err(r#"{"weights": [1, 2], "p": [[0.5, 0.5], [0.5]]}"#);
        assert!(e.starts_with("p[1]: expected 2 entries, found 1"), "{e}");
        let e = err(r#"{"weights": [1, 2], "p": [[0.5, 0.5], [0.5, 1.5]]}"#);
        assert!(
            e.starts_with("p[1][1]: probability 1.5 outside [0, 1]"),
            "{e}"
        );
        let e = err(r#"{"weights": [1, -2], "p": [[0.5, 0.5]]}"#);
        assert!(e.starts_with("weights[1]:"), "{e}");
        let e = err(r#"{"weights": [1, 2], "p": [[0.5, "x"]]}"#);
        assert!(e.starts_with("p[0][1]: expected a number"), "{e}");
        let e = err("{\"weights\": [1, 2],\n \"p\": [[0.5, NaN]]}");
        assert!(
            e.contains("line 2") && e.contains("p[0][1]") && e.contains("NaN"),
            "{e}"
        );
        let e = err(r#"{"weights": [1], "p": [[0.5]], "budgte": 3}"#);
        assert!(e.starts_with("budgte: unknown field"), "{e}");
        let e = err(r#"{"weights": [1], "p": [[0.5]]"#);
        assert!(e.starts_with("malformed JSON at line 1"), "{e}");
        let e = err(r#"{"p": [[0.5]]}"#);
        assert!(e.starts_with("weights: missing"), "{e}");
        let e = err(r#"{"weights": [1], "p": [[0.5]], "capacity": [1.5]}"#);
        assert!(e.starts_with("capacity[0]:"), "{e}");
        assert!(err("hello").contains("cannot detect"));
    }

    #[test]
    fn wta_expands_uses_into_robots() {
        let text = "2 3 2\n10\n20\n30\n0 0 0.5\n0 1 0.1\n0 2 0.2\n1 0 0.3\n1 1 0.4\n1 2 0.9\n";
        let pb = parse(text, Format::Auto).unwrap();
        assert_eq!((pb.robots(), pb.goals()), (4, 3));
        assert_eq!(pb.weights(), &[10.0, 20.0, 30.0]);
        assert_eq!(pb.e(1, 0), 0.5);
        assert_eq!(pb.e(2, 2), 0.9);
        assert_eq!(pb.e(3, 1), 0.4);
        assert_eq!(pb.budget(), None);
    }

    #[test]
    fn header_counts_beyond_the_limits_or_the_content_are_refused_before_allocating() {
        // Each of these used to abort on an allocation of gigabytes or terabytes.
        let e = parse("0 1000000000000 1\n", Format::Wta)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("file ends after 0 of 1000000000000 target values"),
            "{e}"
        );
        let mut text = "1 100 16777216\n".to_owned();
        text.push_str(&"1\n".repeat(100));
        let e = parse(&text, Format::Wta).unwrap_err().to_string();
        assert!(
            e.starts_with("line 1: m: too many robots (m * mu > 1048576)"),
            "{e}"
        );
        let e = parse("1 100 1048576\n1\n", Format::Wta)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("1048576 robots × 100 goals exceed the limit of 16777216"),
            "{e}"
        );
        let json = format!(
            "{{\"weights\": [{}], \"p\": [{}]}}",
            vec!["1"; 1_000_000].join(","),
            vec!["[]"; 1_000_000].join(",")
        );
        let e = err(&json);
        assert!(
            e.starts_with("p: 1000000 robots × 1000000 goals exceed the limit"),
            "{e}"
        );
    }

    #[test]
    fn files_are_read_with_a_cap() {
        let e = load(Path::new("/dev/zero"), Format::Auto).unwrap_err();
        assert_eq!(e.to_string(), "not a regular file but a character device");
        let dir = tempfile::tempdir().unwrap();
        let big = dir.path().join("big.json");
        std::fs::write(&big, vec![b' '; MAX_INSTANCE_BYTES as usize + 1]).unwrap();
        let e = load(&big, Format::Auto).unwrap_err();
        assert!(
            e.to_string()
                .starts_with("larger than the limit of 16777216 bytes"),
            "{e}"
        );
    }

    use proptest::prelude::*;

    proptest! {
        #![proptest_config(ProptestConfig {
            cases: 256,
            rng_algorithm: proptest::test_runner::RngAlgorithm::ChaCha,
            rng_seed: proptest::test_runner::RngSeed::Fixed(0x1257),
            failure_persistence: None,
            ..ProptestConfig::default()
        })]

        /// Any header over a short body: an error or a problem of the header's size, never a
        /// panic or an allocation by the header's word alone.
        #[test]
        fn any_wta_header_is_checked(
            m in prop_oneof![0u64..4, any::<u64>()],
            n in prop_oneof![0u64..4, any::<u64>()],
            mu in prop_oneof![0u64..4, any::<u64>()],
            body in proptest::collection::vec((0u64..4, 0u64..4, 0.0f64..=1.0), 0..12),
        ) {
            let mut text = format!("{m} {n} {mu}\n");
            for k in 0..n.min(4) {
                text.push_str(&format!("{k}\n"));
            }
            for (i, j, p) in &body {
                text.push_str(&format!("{i} {j} {p}\n"));
            }
            if let Ok(pb) = parse(&text, Format::Wta) {
                prop_assert_eq!(pb.goals() as u64, n);
                prop_assert_eq!(pb.robots() as u64, m * mu);
            }
        }

        /// Arbitrary shapes of JSON arrays: an error or a problem, never a panic.
        #[test]
        fn any_json_shape_is_checked(
            weights in proptest::collection::vec(prop_oneof![Just(-1.0), 0.0f64..10.0], 0..6),
            rows in proptest::collection::vec(proptest::collection::vec(-0.5f64..1.5, 0..6), 0..6),
            capacity in proptest::collection::vec(prop_oneof![Just(None), (0u64..1 << 33).prop_map(Some)], 0..6),
            budget in prop_oneof![Just(None), any::<f64>().prop_map(Some)],
        ) {
            let json = serde_json::json!({
                "weights": weights, "p": rows, "capacity": capacity, "budget": budget,
            });
            if let Ok(pb) = parse(&json.to_string(), Format::Json) {
                prop_assert_eq!(pb.goals(), weights.len());
                prop_assert_eq!(pb.robots(), rows.len());
            }
        }

        /// Arbitrary text in either format never panics.
        #[test]
        fn any_text_is_parsed_or_refused(text in "\\PC{0,200}") {
            let _ = parse(&text, Format::Auto);
            let _ = parse(&text, Format::Wta);
            let _ = parse(&text, Format::Json);
        }
    }

    #[test]
    fn wta_errors_name_line_and_field() {
        let e = parse("1 2 1\n5\n6\n0 0 0.5\n0 1 1.5\n", Format::Wta)
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("line 5: p[0][1]: probability 1.5"), "{e}");
        let e = parse("1 2 1\n5\n6\n0 0 0.5\n", Format::Wta)
            .unwrap_err()
            .to_string();
        assert!(e.contains("p[0][1]: missing"), "{e}");
        let e = parse("1 2 1\n5\n-6\n", Format::Wta)
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("line 3: V[1]"), "{e}");
        let e = parse("1 2 1\n5\n6\n0 0 nan\n0 1 0.5\n", Format::Wta)
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("line 4: p[0][0]"), "{e}");
        let e = parse("1 2\n", Format::Wta).unwrap_err().to_string();
        assert!(e.starts_with("line 1: header"), "{e}");
    }
}
