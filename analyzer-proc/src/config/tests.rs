use crate::testing::*;
use crate::{Analyzer, AnalyzerConfig, AnalyzerError};

#[test]
fn configuration_errors_name_the_field() {
    type Edit<'a> = &'a dyn Fn(&mut AnalyzerConfig);
    let cases: Vec<(Edit<'_>, &str)> = vec![
        (&|c| c.epoch_ticks = 0, "epoch_ticks"),
        (&|c| c.budget = Some(-1.0), "budget"),
        (&|c| c.fire_types[1].danger = 0.0, "fire_types[1].danger"),
        (&|c| c.fire_types[0].crews = Some(0), "fire_types[0].crews"),
        (
            &|c| c.fire_types[1].name = "brush".into(),
            "fire_types[1].name",
        ),
        (
            &|c| {
                c.robot_types[1].prior.pop();
            },
            "robot_types[1].prior",
        ),
        (
            &|c| c.robot_types[0].prior[1] = f64::NAN,
            "robot_types[0].prior[1]",
        ),
        (&|c| c.suppression.step = 0.0, "suppression.step"),
        (&|c| c.prior_strength = 0.0, "prior_strength"),
        (&|c| c.goals_per_threat = 0, "goals_per_threat"),
        (&|c| c.horizon_ticks = Some(0), "horizon_ticks"),
        (&|c| c.battery_reserve = 1.0, "battery_reserve"),
        (&|c| c.grid.margin = 0.1, "grid.margin"),
    ];
    for (edit, field) in cases {
        let mut c = config();
        edit(&mut c);
        let e = c.validate().unwrap_err();
        assert_eq!(e.field(), Some(field), "{e}");
    }
    // Through a file: the origin and the field are named.
    let text = CONFIG.replace("\"danger\": 0.7", "\"danger\": 1.7");
    let e = AnalyzerConfig::from_json(&text, "a.json").unwrap_err();
    assert_eq!(
        e.to_string(),
        "a.json: field `fire_types[1].danger`: 1.7 is not in (0, 1]"
    );
    // Unknown and missing fields are refused by name.
    let text = CONFIG.replace("\"epoch_ticks\"", "\"epoch_tick\"");
    let e = AnalyzerConfig::from_json(&text, "a.json")
        .unwrap_err()
        .to_string();
    assert!(e.contains("epoch_tick") && e.starts_with("a.json: "), "{e}");
    // The map must fit.
    let mut map = paper_map();
    map.n_kinds = 1;
    assert!(matches!(
        Analyzer::new(config(), &map),
        Err(AnalyzerError::Map { field, .. }) if field == "n_kinds"
    ));
    let mut map = paper_map();
    map.kinds[1].speed_limit = f32::NAN;
    assert!(matches!(
        Analyzer::new(config(), &map),
        Err(AnalyzerError::Map { field, .. }) if field == "kinds[1].speed_limit"
    ));
    // A round trip through JSON keeps everything, defaults included.
    let c = config();
    let json = serde_json::to_string(&c).unwrap();
    assert_eq!(AnalyzerConfig::from_json(&json, "x").unwrap(), c);
    assert_eq!(c.prior_strength, 10.0);
    assert_eq!(c.goals_per_threat, 1);
}
