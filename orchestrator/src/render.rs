//! Figures of the world like the paper's figures 2 and 3: the arena, walls as blue lines,
//! fires as circles sized by intensity (extinguished ones faint), robots as dots coloured by
//! type (depleted ones hollow, lost ones crossed), optionally a thin line from each robot to
//! its target; a title (scenario, tick, prevented fraction), a legend of the robot and fire
//! types and a scale bar. `png` rasterises with resvg, with a font shipped in a crate (the
//! system's fonts are not needed), so the PNG has the same text as the SVG.

use std::fmt::Write as _;

use crate::world::{Point, RobotStatus, World};

/// Pixels of the longer arena side.
const LONG_SIDE_PX: f64 = 1000.0;
/// Margin around the arena, pixels.
const MARGIN_PX: f64 = 24.0;

const ROBOT_COLOURS: [&str; 6] = [
    "#17becf", "#7570b3", "#e7298a", "#66a61e", "#a6761d", "#555555",
];
const FIRE_COLOURS: [&str; 5] = ["#ff7f00", "#e31a1c", "#9e0142", "#fdae61", "#d95f02"];
const OBSTACLE_COLOUR: &str = "#1f3fff";

/// The colour of robot type `i` in every picture (and in the recording's scene).
pub fn robot_colour(i: usize) -> &'static str {
    ROBOT_COLOURS[i % ROBOT_COLOURS.len()]
}

/// The colour of fire type `i` in every picture (and in the recording's scene).
pub fn fire_colour(i: usize) -> &'static str {
    FIRE_COLOURS[i % FIRE_COLOURS.len()]
}

/// Why a PNG could not be made.
#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    /// The SVG did not parse.
    #[error("cannot parse the SVG: {0}")]
    Parse(String),
    /// The picture has no usable size.
    #[error("cannot allocate a {width}×{height} picture")]
    Size {
        /// Width, pixels.
        width: u32,
        /// Height, pixels.
        height: u32,
    },
    /// PNG encoding failed.
    #[error("cannot encode the PNG: {0}")]
    Encode(String),
}

/// The world as an SVG picture.
pub fn svg(world: &World, title: &str) -> String {
    svg_with_targets(world, title, &[])
}

/// The world as an SVG picture, with a thin line from each listed robot to its target point.
pub fn svg_with_targets(world: &World, title: &str, targets: &[(u32, Point)]) -> String {
    let arena = world.scenario().arena();
    let scale = LONG_SIDE_PX / arena.width.max(arena.height);
    let (w_px, h_px) = (
        arena.width * scale + 2.0 * MARGIN_PX,
        arena.height * scale + 2.0 * MARGIN_PX,
    );
    let mut s = String::with_capacity(64 * 1024);
    // Writing into a String cannot fail; results are ignored for brevity.
    let _ = writeln!(
        s,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{w_px:.0}" height="{h_px:.0}" viewBox="0 0 {w_px:.0} {h_px:.0}">"#
    );
    let _ = writeln!(s, "<title>{}</title>", escape(title));
    let _ = writeln!(
        s,
        r#"<rect x="0" y="0" width="{w_px:.0}" height="{h_px:.0}" fill="white"/>"#
    );
    // World coordinates (metres, y up) inside this group.
    let _ = writeln!(
        s,
        r#"<g transform="translate({MARGIN_PX} {:.3}) scale({scale:.6} {:.6})">"#,
        MARGIN_PX + arena.height * scale,
        -scale
    );
    let px = 1.0 / scale; // one pixel in metres
    let _ = writeln!(
        s,
        r##"<rect x="0" y="0" width="{}" height="{}" fill="#fbfbf7" stroke="#333333" stroke-width="{:.4}"/>"##,
        arena.width,
        arena.height,
        2.0 * px
    );
    draw_fires(&mut s, world, px);
    draw_obstacles(&mut s, world, px);
    draw_targets(&mut s, world, targets, px);
    draw_robots(&mut s, world, px);
    let _ = writeln!(s, "</g>");
    draw_labels(&mut s, world, title, h_px);
    let _ = writeln!(s, "</svg>");
    s
}

/// Burning fires sized by intensity; extinguished ones as faint dashed rings. `px` is one
/// pixel in metres.
fn draw_fires(s: &mut String, world: &World, px: f64) {
    for f in world.fires() {
        let ty = world.scenario().fire_types().get(f.fire_type);
        let colour = FIRE_COLOURS[f.fire_type % FIRE_COLOURS.len()];
        if f.is_burning() {
            let r = f.radius.max(3.0 * px);
            let _ = writeln!(
                s,
                r#"<circle cx="{:.3}" cy="{:.3}" r="{r:.3}" fill="{colour}" fill-opacity="{:.3}" stroke="{colour}" stroke-width="{:.4}"/>"#,
                f.position.x,
                f.position.y,
                0.25 + 0.6 * f.intensity,
                1.5 * px
            );
        } else {
            let r = ty.map_or(1.0, |t| 0.5 * t.radius).max(3.0 * px);
            let _ = writeln!(
                s,
                r##"<circle cx="{:.3}" cy="{:.3}" r="{r:.3}" fill="none" stroke="#999999" stroke-opacity="0.5" stroke-width="{:.4}" stroke-dasharray="{:.4} {:.4}"/>"##,
                f.position.x,
                f.position.y,
                1.5 * px,
                4.0 * px,
                3.0 * px
            );
        }
    }
}

/// The walls, as blue lines.
fn draw_obstacles(s: &mut String, world: &World, px: f64) {
    for o in world.scenario().obstacles() {
        let _ = writeln!(
            s,
            r#"<line x1="{:.3}" y1="{:.3}" x2="{:.3}" y2="{:.3}" stroke="{OBSTACLE_COLOUR}" stroke-width="{:.4}" stroke-linecap="round"/>"#,
            o.a.x,
            o.a.y,
            o.b.x,
            o.b.y,
            4.0 * px
        );
    }
}

/// A thin line from each listed robot to its target.
fn draw_targets(s: &mut String, world: &World, targets: &[(u32, Point)], px: f64) {
    for (id, target) in targets {
        let Some(r) = world.robot(*id) else { continue };
        if !target.is_finite() {
            continue;
        }
        let colour = ROBOT_COLOURS[r.robot_type % ROBOT_COLOURS.len()];
        let _ = writeln!(
            s,
            r#"<line x1="{:.3}" y1="{:.3}" x2="{:.3}" y2="{:.3}" stroke="{colour}" stroke-opacity="0.45" stroke-width="{:.4}"/>"#,
            r.position.x,
            r.position.y,
            target.x,
            target.y,
            1.0 * px
        );
    }
}

/// Robots as dots coloured by type: depleted ones hollow, lost ones crossed.
fn draw_robots(s: &mut String, world: &World, px: f64) {
    for r in world.robots() {
        let colour = ROBOT_COLOURS[r.robot_type % ROBOT_COLOURS.len()];
        let radius = r.radius.max(3.5 * px);
        let (x, y) = (r.position.x, r.position.y);
        match r.status {
            RobotStatus::Active => {
                let _ = writeln!(
                    s,
                    r#"<circle cx="{x:.3}" cy="{y:.3}" r="{radius:.3}" fill="{colour}"/>"#
                );
            }
            RobotStatus::Depleted => {
                let _ = writeln!(
                    s,
                    r#"<circle cx="{x:.3}" cy="{y:.3}" r="{radius:.3}" fill="white" stroke="{colour}" stroke-width="{:.4}"/>"#,
                    1.5 * px
                );
            }
            RobotStatus::Lost => {
                let d = radius * 1.3;
                let _ = writeln!(
                    s,
                    r##"<circle cx="{x:.3}" cy="{y:.3}" r="{radius:.3}" fill="{colour}" fill-opacity="0.35"/><path d="M {:.3} {:.3} L {:.3} {:.3} M {:.3} {:.3} L {:.3} {:.3}" stroke="#000000" stroke-width="{:.4}"/>"##,
                    x - d,
                    y - d,
                    x + d,
                    y + d,
                    x - d,
                    y + d,
                    x + d,
                    y - d,
                    1.5 * px
                );
            }
        }
    }
}

/// The title line above the arena, the legend below it and a scale bar in its lower right
/// corner, in pixels outside the world group. Legend marks are rectangles, so that the
/// figure's circles are its fires and robots only.
fn draw_labels(s: &mut String, world: &World, title: &str, h_px: f64) {
    let scenario = world.scenario();
    let _ = writeln!(
        s,
        r##"<text x="{MARGIN_PX}" y="{:.0}" font-family="sans-serif" font-size="14" fill="#222222">{}</text>"##,
        MARGIN_PX - 7.0,
        escape(&format!(
            "{} — {title}: tick {}, {} burning, {} active robots, prevented {:.1} %",
            scenario.name(),
            world.tick(),
            world.burning_fires(),
            world.active_robots(),
            100.0 * world.prevented_fraction()
        ))
    );
    // The legend: a mark and a name per type, then the walls; about 7 px per character.
    let y = h_px - 7.0;
    let mut x = MARGIN_PX;
    let mut entry = |s: &mut String, mark: &dyn Fn(f64) -> String, label: &str| {
        let _ = write!(s, "{}", mark(x));
        let _ = writeln!(
            s,
            r##"<text x="{:.0}" y="{y:.0}" font-family="sans-serif" font-size="12" fill="#222222">{}</text>"##,
            x + 14.0,
            escape(label)
        );
        x += 14.0 + 7.0 * label.chars().count() as f64 + 12.0;
    };
    for (i, t) in scenario.fleet().types.iter().enumerate() {
        let mark = |x: f64| {
            format!(
                r#"<rect x="{x:.0}" y="{:.0}" width="9" height="9" rx="4.5" fill="{}"/>"#,
                y - 9.0,
                robot_colour(i)
            )
        };
        entry(s, &mark, &format!("robot {}", t.name));
    }
    for (i, t) in scenario.fire_types().iter().enumerate() {
        let mark = |x: f64| {
            format!(
                r#"<rect x="{x:.0}" y="{:.0}" width="10" height="10" rx="5" fill="{}" fill-opacity="0.6"/>"#,
                y - 10.0,
                fire_colour(i)
            )
        };
        entry(s, &mark, &format!("fire {} (q {})", t.name, t.danger));
    }
    let wall = |x: f64| {
        format!(
            r#"<rect x="{x:.0}" y="{:.0}" width="10" height="4" fill="{OBSTACLE_COLOUR}"/>"#,
            y - 6.0
        )
    };
    entry(s, &wall, "wall");
    // The scale bar: a round length near a tenth of the arena's width.
    let arena = scenario.arena();
    let scale = LONG_SIDE_PX / arena.width.max(arena.height);
    let metres = scale_bar_metres(arena.width);
    let (x1, y1) = (
        MARGIN_PX + arena.width * scale - 12.0,
        h_px - MARGIN_PX - 12.0,
    );
    let x0 = x1 - metres * scale;
    let _ = writeln!(
        s,
        r##"<line x1="{x0:.1}" y1="{y1:.1}" x2="{x1:.1}" y2="{y1:.1}" stroke="#222222" stroke-width="3"/><text x="{x0:.1}" y="{:.1}" font-family="sans-serif" font-size="12" fill="#222222">{metres} m</text>"##,
        y1 - 6.0
    );
}

/// A scale bar length of 1, 2 or 5 × 10^k metres, about a tenth of `width`.
fn scale_bar_metres(width: f64) -> f64 {
    let target = (width / 10.0).max(1e-3);
    let power = 10f64.powf(target.log10().floor());
    [5.0, 2.0, 1.0]
        .into_iter()
        .map(|m| m * power)
        .find(|m| *m <= target)
        .unwrap_or(power)
}

/// Rasterises an SVG (as made by `svg`) to PNG bytes.
pub fn png(svg: &str) -> Result<Vec<u8>, RenderError> {
    let tree = resvg::usvg::Tree::from_str(svg, font_options())
        .map_err(|e| RenderError::Parse(e.to_string()))?;
    let size = tree.size().to_int_size();
    let (width, height) = (size.width(), size.height());
    let mut pixmap =
        resvg::tiny_skia::Pixmap::new(width, height).ok_or(RenderError::Size { width, height })?;
    resvg::render(
        &tree,
        resvg::tiny_skia::Transform::default(),
        &mut pixmap.as_mut(),
    );
    pixmap
        .encode_png()
        .map_err(|e| RenderError::Encode(e.to_string()))
}

/// Parsing options with one font, shipped in a crate, for every family the figures name.
fn font_options() -> &'static resvg::usvg::Options<'static> {
    static OPTIONS: std::sync::OnceLock<resvg::usvg::Options<'static>> = std::sync::OnceLock::new();
    OPTIONS.get_or_init(|| {
        let mut options = resvg::usvg::Options::default();
        let fonts = options.fontdb_mut();
        fonts.load_font_data(epaint_default_fonts::UBUNTU_LIGHT.to_vec());
        fonts.set_sans_serif_family("Ubuntu");
        options.font_family = "Ubuntu".into();
        options
    })
}

fn escape(text: &str) -> String {
    text.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::Scenario;
    use crate::world::RobotCommand;

    fn paper_world() -> World {
        World::new(&Scenario::paper().unwrap())
    }

    #[test]
    fn svg_shows_the_arena_walls_fires_and_robots() {
        let mut w = paper_world();
        w.mark_lost(3);
        let svg = svg_with_targets(&w, "paper <initial>", &[(0, Point::new(80.0, 68.0))]);
        assert!(svg.starts_with("<svg "));
        assert!(svg.trim_end().ends_with("</svg>"));
        assert!(svg.contains("<title>paper &lt;initial&gt;</title>"));
        // One blue line per wall, a circle per fire and per robot, a cross for the lost one,
        // one target line.
        assert_eq!(
            svg.matches(&format!("stroke=\"{OBSTACLE_COLOUR}\""))
                .count(),
            1
        );
        let circles = svg.matches("<circle").count();
        assert_eq!(circles, 5 + 100);
        assert_eq!(svg.matches("<path").count(), 1);
        assert_eq!(svg.matches("stroke-opacity=\"0.45\"").count(), 1);
    }

    #[test]
    fn extinguished_fires_are_drawn_faint() {
        // The unit world: one robot next to one fire it puts out in 4 ticks.
        let scenario = Scenario::from_toml(crate::world::tests::UNIT, "unit.toml").unwrap();
        let mut w = World::new(&scenario);
        assert_eq!(svg(&w, "t").matches("stroke-dasharray").count(), 0);
        for _ in 0..4 {
            w.step(&[RobotCommand {
                robot: 0,
                velocity: Point::default(),
                suppress: Some(0),
            }]);
        }
        assert!(!w.fires()[0].is_burning());
        assert_eq!(svg(&w, "t").matches("stroke-dasharray").count(), 1);
    }

    #[test]
    fn png_renders_at_the_svg_size() {
        let w = paper_world();
        let png = png(&svg(&w, "paper")).unwrap();
        assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
        // IHDR: width and height, big-endian, at bytes 16..24.
        let width = u32::from_be_bytes([png[16], png[17], png[18], png[19]]);
        let height = u32::from_be_bytes([png[20], png[21], png[22], png[23]]);
        assert_eq!((width, height), (1048, 848));
        assert!(matches!(png_err("<svg"), RenderError::Parse(_)));
    }

    #[test]
    fn the_png_has_text_and_the_scale_bar_is_round() {
        // The same figure with and without its text differs: the font is found.
        let w = paper_world();
        let with_text = svg(&w, "paper");
        let without: String = with_text
            .lines()
            .filter(|l| !l.contains("<text"))
            .collect::<Vec<_>>()
            .join("\n");
        assert_ne!(png(&with_text).unwrap(), png(&without).unwrap());
        assert!(with_text.contains("robot "), "legend");
        assert!(with_text.contains(" m</text>"), "scale bar");
        assert_eq!(scale_bar_metres(100.0), 10.0);
        assert_eq!(scale_bar_metres(160.0), 10.0);
        assert_eq!(scale_bar_metres(300.0), 20.0);
        assert_eq!(scale_bar_metres(7.0), 0.5);
    }

    fn png_err(s: &str) -> RenderError {
        png(s).unwrap_err()
    }
}
