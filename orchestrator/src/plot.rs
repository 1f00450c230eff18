//! `timeline.svg` (and `.png`): a run over its ticks in three panels on one time axis: damage
//! per tick against the baseline world's, fires burning, robots alive. Drawn with `plotters`'
//! SVG backend; `render::png` rasterises it.

use plotters::prelude::*;

use crate::report::{Report, TimelineRow};

const WIDTH: u32 = 1000;
const HEIGHT: u32 = 760;
const RUN: RGBColor = RGBColor(0xd6, 0x27, 0x28);
const BASELINE: RGBColor = RGBColor(0x7f, 0x7f, 0x7f);
const FIRES: RGBColor = RGBColor(0xff, 0x7f, 0x00);
const ROBOTS: RGBColor = RGBColor(0x1f, 0x77, 0xb4);

/// The timeline of `report`'s run as an SVG document.
pub fn timeline_svg(report: &Report, rows: &[TimelineRow]) -> Result<String, String> {
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (WIDTH, HEIGHT)).into_drawing_area();
        draw(&root, report, rows).map_err(|e| e.to_string())?;
        root.present().map_err(|e| e.to_string())?;
    }
    Ok(svg)
}

type Area<'a> = DrawingArea<SVGBackend<'a>, plotters::coord::Shift>;
type Failure<'a> = DrawingAreaErrorKind<<SVGBackend<'a> as DrawingBackend>::ErrorType>;

fn draw<'a>(root: &Area<'a>, report: &Report, rows: &[TimelineRow]) -> Result<(), Failure<'a>> {
    root.fill(&WHITE)?;
    let title = format!(
        "{} — seed {}, {} robots, {} ticks, {}: prevented {:.1} % of the baseline damage",
        report.scenario,
        report.seed,
        report.robots,
        report.ticks,
        report.policy,
        100.0 * report.prevented_fraction
    );
    let root = root.titled(&title, ("sans-serif", 18))?;
    let panels = root.split_evenly((3, 1));
    let ticks = rows.last().map_or(1, |r| r.tick + 1).max(1);
    let font = ("sans-serif", 14);

    let peak = rows
        .iter()
        .map(|r| r.damage.max(r.baseline_damage))
        .fold(0.0_f64, f64::max)
        .max(1e-9)
        * 1.05;
    let mut damage = ChartBuilder::on(&panels[0])
        .margin(8)
        .x_label_area_size(34)
        .y_label_area_size(70)
        .build_cartesian_2d(0..ticks, 0.0..peak)?;
    damage
        .configure_mesh()
        .x_desc("tick")
        .y_desc("damage per tick (danger × intensity)")
        .axis_desc_style(font)
        .draw()?;
    damage
        .draw_series(LineSeries::new(
            rows.iter().map(|r| (r.tick, r.baseline_damage)),
            BASELINE.stroke_width(2),
        ))?
        .label("baseline (nobody suppresses)")
        .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], BASELINE.stroke_width(2)));
    damage
        .draw_series(LineSeries::new(
            rows.iter().map(|r| (r.tick, r.damage)),
            RUN.stroke_width(2),
        ))?
        .label(format!("this run ({})", report.policy))
        .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], RUN.stroke_width(2)));
    damage
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(font)
        .draw()?;

    let count = |panel: &Area<'a>,
                 desc: &str,
                 label: &str,
                 colour: RGBColor,
                 value: &dyn Fn(&TimelineRow) -> usize|
     -> Result<(), Failure<'a>> {
        let top = rows.iter().map(value).max().unwrap_or(0).max(1) as u32;
        let mut chart = ChartBuilder::on(panel)
            .margin(8)
            .x_label_area_size(34)
            .y_label_area_size(70)
            .build_cartesian_2d(0..ticks, 0..top + top / 10 + 1)?;
        chart
            .configure_mesh()
            .x_desc("tick")
            .y_desc(desc)
            .axis_desc_style(font)
            .draw()?;
        chart
            .draw_series(LineSeries::new(
                rows.iter().map(|r| (r.tick, value(r) as u32)),
                colour.stroke_width(2),
            ))?
            .label(label)
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], colour.stroke_width(2)));
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(font)
            .draw()?;
        Ok(())
    };
    count(
        &panels[1],
        "fires burning (count)",
        "fires burning at the end of the tick",
        FIRES,
        &|r| r.active_fires,
    )?;
    count(
        &panels[2],
        "robots alive (count)",
        "robots active (alive, battery left)",
        ROBOTS,
        &|r| r.alive_robots,
    )?;
    Ok(())
}
