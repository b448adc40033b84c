//! The experiment's figures as PNG files: learning curves, one panel per
//! world (Figure 3 of the paper), and robot trajectories drawn over the
//! world's walls (Figure 2).
//!
//! plotters' `ab_glyph` feature embeds no font, so text needs a TrueType font
//! registered at run time. The first call looks for one (the file named by
//! `TEACHBOT_FONT`, then DejaVu Sans and a few other common system fonts) and
//! registers it as `"sans-serif"` for the rest of the process. Without a font
//! the figures are still drawn, without captions, axis labels or legends, and
//! the drawing functions return a warning instead of failing: a missing font
//! should not throw away the results of a long experiment.

use std::collections::HashMap;
use std::ops::Range;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use anyhow::{bail, Context};
use plotters::coord::ranged1d::ValueFormatter;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::register_font;

/// Environment variable naming a `.ttf` or `.otf` file to use for the text of
/// the figures, tried before the system fonts.
pub const FONT_ENV_VAR: &str = "TEACHBOT_FONT";

/// Where Debian (fonts-dejavu-core), Arch, Fedora, macOS and Windows keep a
/// sans-serif font, in the order they are tried.
const SYSTEM_FONT_PATHS: &[&str] = &[
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu-sans-fonts/DejaVuSans.ttf",
    "/usr/share/fonts/truetype/liberation/LiberationSans-Regular.ttf",
    "/usr/share/fonts/liberation-sans/LiberationSans-Regular.ttf",
    "/usr/share/fonts/truetype/freefont/FreeSans.ttf",
    "/System/Library/Fonts/Supplemental/Arial.ttf",
    "/Library/Fonts/Arial.ttf",
    "C:\\Windows\\Fonts\\arial.ttf",
];

/// The family name every text style of this module asks plotters for.
const FONT_FAMILY: &str = "sans-serif";

/// Pixel size of one panel of [`draw_curves`]; a lone panel gets the whole
/// default figure instead.
const CURVE_PANEL_PX: (u32, u32) = (600, 450);
/// Pixel size of one panel of [`draw_trajectories`]; square, because the
/// panels keep an equal aspect ratio.
const TRAJECTORY_PANEL_PX: (u32, u32) = (600, 600);
/// Pixel size of a figure with a single panel.
const SINGLE_PANEL_FIGURE_PX: (u32, u32) = (1200, 900);

/// Space between a panel's edge and its chart, in pixels.
const PANEL_MARGIN_PX: u32 = 12;
/// Height of the x label area (tick labels and axis description), in pixels.
const X_LABEL_AREA_PX: u32 = 45;
/// Width of the y label area (tick labels and axis description), in pixels.
const Y_LABEL_AREA_PX: u32 = 65;

/// Line colours, assigned to series labels in order of first appearance so a
/// mode keeps its colour in every panel (the "tab10" palette).
const SERIES_COLORS: &[RGBColor] = &[
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];

/// Fill and outline colour of the goal region.
const GOAL_COLOR: RGBColor = RGBColor(0, 150, 60);

/// One line of a learning-curve panel: `values[i]` belongs to episode `i + 1`.
#[derive(Debug, Clone, PartialEq)]
pub struct CurveSeries {
    /// Legend text, e.g. the learning mode `"rl-t-f"`.
    pub label: String,
    /// One value per episode, starting with episode 1.
    pub values: Vec<f64>,
}

/// One line of a chart with a numeric x axis (for example the teacher's
/// pace): points in the order drawn.
#[derive(Debug, Clone, PartialEq)]
pub struct XySeries {
    /// Legend text, e.g. `"delay 0.9 s"`.
    pub label: String,
    /// `(x, y)` points, drawn in this order.
    pub points: Vec<(f64, f64)>,
}

impl CurveSeries {
    /// The same line on a numeric x axis: episode `i + 1` at x = `i + 1`.
    fn to_xy(&self) -> XySeries {
        XySeries {
            label: self.label.clone(),
            points: self
                .values
                .iter()
                .enumerate()
                .map(|(episode_idx, value)| ((episode_idx + 1) as f64, *value))
                .collect(),
        }
    }
}

/// One robot path of a trajectory panel.
#[derive(Debug, Clone, PartialEq)]
pub struct TrajectoryLine {
    /// Legend text, e.g. `"continuous actions (10.9 m)"`.
    pub label: String,
    /// Robot positions `(x_m, y_m)` in the order they were visited.
    pub points: Vec<(f32, f32)>,
}

/// One world with the paths the robot took in it.
#[derive(Debug, Clone, PartialEq)]
pub struct TrajectoryPanel {
    /// Caption of the panel, e.g. the world name.
    pub title: String,
    /// Wall segments `[x0_m, y0_m, x1_m, y1_m]`.
    pub walls: Vec<[f32; 4]>,
    /// Start position `(x_m, y_m)`.
    pub start: (f32, f32),
    /// Goal region `(x_m, y_m, radius_m)`.
    pub goal: (f32, f32, f32),
    /// Paths drawn over the world, one colour each.
    pub lines: Vec<TrajectoryLine>,
}

/// Draws one learning-curve panel per world into a PNG at `path`, laid out in
/// a grid (2x2 for four worlds). The x axis is the episode number starting
/// at 1, each series is one line with a legend entry, and `title` heads the
/// figure. Returns warnings (no font found, values that could not be drawn).
pub fn draw_curves(
    path: &Path,
    title: &str,
    y_label: &str,
    panels: &[(String, Vec<CurveSeries>)],
) -> anyhow::Result<Vec<String>> {
    let font = font_setup();
    let mut warnings = font.warnings.clone();
    draw_curves_with_font(path, title, y_label, panels, font.family(), &mut warnings)?;
    Ok(warnings)
}

/// Draws one line chart per panel into a PNG at `path`, as [`draw_curves`]
/// does, with a numeric x axis described by `x_label`. Returns warnings.
pub fn draw_xy_lines(
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    panels: &[(String, Vec<XySeries>)],
) -> anyhow::Result<Vec<String>> {
    let font = font_setup();
    let mut warnings = font.warnings.clone();
    let labels = AxisLabels {
        title,
        x: x_label,
        y: y_label,
    };
    draw_line_panels(path, &labels, panels, font.family(), &mut warnings)?;
    Ok(warnings)
}

/// The title and axis descriptions of a line chart.
struct AxisLabels<'a> {
    title: &'a str,
    x: &'a str,
    y: &'a str,
}

/// Draws one trajectory panel per world into a PNG at `path`, laid out in a
/// grid: walls as black segments at an equal aspect ratio, the goal as a
/// circle of its true radius, the start as a dot and every path as a
/// coloured line with a legend entry. Returns warnings (no font found, points
/// that could not be drawn).
pub fn draw_trajectories(path: &Path, panels: &[TrajectoryPanel]) -> anyhow::Result<Vec<String>> {
    let font = font_setup();
    let mut warnings = font.warnings.clone();
    draw_trajectories_with_font(path, panels, font.family(), &mut warnings)?;
    Ok(warnings)
}

/// The outcome of the one-time font search.
#[derive(Debug, Clone, PartialEq)]
struct FontSetup {
    /// Whether a font was registered as [`FONT_FAMILY`], so text can be drawn.
    text_enabled: bool,
    /// What went wrong on the way, repeated to every caller.
    warnings: Vec<String>,
}

impl FontSetup {
    /// The family to draw text with, or `None` to draw no text at all.
    fn family(&self) -> Option<&'static str> {
        self.text_enabled.then_some(FONT_FAMILY)
    }
}

/// Searches for a font once per process and registers it with plotters.
fn font_setup() -> &'static FontSetup {
    static FONT_SETUP: OnceLock<FontSetup> = OnceLock::new();
    FONT_SETUP.get_or_init(|| {
        let env_font = std::env::var_os(FONT_ENV_VAR).map(PathBuf::from);
        register_first_font(env_font.as_deref(), SYSTEM_FONT_PATHS)
    })
}

/// Registers the first usable font among `env_font` and `system_paths` as
/// [`FONT_FAMILY`]. A missing system font is normal and silent; a font the
/// user asked for that cannot be used, or a file that is not a font, is
/// reported.
fn register_first_font(env_font: Option<&Path>, system_paths: &[&str]) -> FontSetup {
    let mut warnings = Vec::new();
    let candidates = env_font
        .map(Path::to_path_buf)
        .into_iter()
        .chain(system_paths.iter().map(PathBuf::from));
    for candidate in candidates {
        let from_env = env_font == Some(candidate.as_path());
        let bytes = match std::fs::read(&candidate) {
            Ok(bytes) => bytes,
            Err(err) => {
                if from_env {
                    warnings.push(format!(
                        "{FONT_ENV_VAR}={}: cannot read font: {err}",
                        candidate.display()
                    ));
                }
                continue;
            }
        };
        // plotters keeps a `&'static` reference to the font data, so the
        // bytes must live for the rest of the process. This runs at most once
        // per candidate file and process, behind `font_setup`'s `OnceLock`.
        let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
        match register_font(FONT_FAMILY, FontStyle::Normal, bytes) {
            Ok(()) => {
                return FontSetup {
                    text_enabled: true,
                    warnings,
                };
            }
            Err(_) => warnings.push(format!("{}: not a usable font file", candidate.display())),
        }
    }
    warnings.push(format!(
        "no font found (install fonts-dejavu-core or set {FONT_ENV_VAR} to a .ttf file); \
         figures drawn without text"
    ));
    FontSetup {
        text_enabled: false,
        warnings,
    }
}

/// [`draw_curves`] with an explicit font family; `None` draws no text.
fn draw_curves_with_font(
    path: &Path,
    title: &str,
    y_label: &str,
    panels: &[(String, Vec<CurveSeries>)],
    family: Option<&str>,
    warnings: &mut Vec<String>,
) -> anyhow::Result<()> {
    let xy_panels: Vec<(String, Vec<XySeries>)> = panels
        .iter()
        .map(|(panel_title, series)| {
            (
                panel_title.clone(),
                series.iter().map(CurveSeries::to_xy).collect(),
            )
        })
        .collect();
    let labels = AxisLabels {
        title,
        x: "episode",
        y: y_label,
    };
    draw_line_panels(path, &labels, &xy_panels, family, warnings)
}

/// Line-chart panels in a grid, with an explicit font family; `None` draws no text.
fn draw_line_panels(
    path: &Path,
    labels: &AxisLabels,
    panels: &[(String, Vec<XySeries>)],
    family: Option<&str>,
    warnings: &mut Vec<String>,
) -> anyhow::Result<()> {
    if panels.is_empty() {
        bail!("no curve panels to draw into {}", path.display());
    }
    let (n_rows, n_cols) = grid_shape(panels.len());
    let size_px = figure_size_px(n_rows, n_cols, panels.len(), CURVE_PANEL_PX);
    let root = BitMapBackend::new(path, size_px).into_drawing_area();
    root.fill(&WHITE).context("fill curve figure background")?;
    let body = match family {
        Some(family) => root
            .titled(labels.title, (family, 30))
            .context("draw curve figure title")?,
        None => root.clone(),
    };
    let series_labels = panels
        .iter()
        .flat_map(|(_, series)| series.iter().map(|one| one.label.as_str()));
    let colors = colors_by_label(series_labels);
    for ((panel_title, series), area) in panels.iter().zip(body.split_evenly((n_rows, n_cols))) {
        draw_line_panel(
            &area,
            panel_title,
            labels,
            series,
            &colors,
            family,
            warnings,
        )
        .with_context(|| format!("draw curve panel {panel_title}"))?;
    }
    root.present()
        .with_context(|| format!("write {}", path.display()))?;
    Ok(())
}

/// Draws the lines of one panel into `area`.
fn draw_line_panel(
    area: &DrawingArea<BitMapBackend<'_>, Shift>,
    panel_title: &str,
    labels: &AxisLabels,
    series: &[XySeries],
    colors: &HashMap<String, RGBColor>,
    family: Option<&str>,
    warnings: &mut Vec<String>,
) -> anyhow::Result<()> {
    // A single NaN would turn the whole y range into NaN, so non-finite
    // values are left out (with a warning) rather than drawn.
    let mut lines: Vec<(&str, Vec<(f64, f64)>)> = Vec::with_capacity(series.len());
    for one in series {
        let points: Vec<(f64, f64)> = one
            .points
            .iter()
            .copied()
            .filter(|(x, y)| x.is_finite() && y.is_finite())
            .collect();
        let n_skipped = one.points.len() - points.len();
        if n_skipped > 0 {
            warnings.push(format!(
                "{panel_title}/{}: {n_skipped} non-finite values not drawn",
                one.label
            ));
        }
        lines.push((one.label.as_str(), points));
    }
    let n_points = lines
        .iter()
        .map(|(_, points)| points.len())
        .max()
        .unwrap_or(0);
    let x_range = x_value_range(
        lines
            .iter()
            .flat_map(|(_, points)| points.iter().map(|p| p.0)),
    );
    let y_range = padded_value_range(
        lines
            .iter()
            .flat_map(|(_, points)| points.iter().map(|p| p.1)),
    );

    let mut builder = ChartBuilder::on(area);
    builder.margin(PANEL_MARGIN_PX);
    if let Some(family) = family {
        builder
            .caption(panel_title, (family, 24))
            .x_label_area_size(X_LABEL_AREA_PX)
            .y_label_area_size(Y_LABEL_AREA_PX);
    }
    let mut chart = builder
        .build_cartesian_2d(x_range, y_range)
        .context("build curve chart")?;
    draw_mesh(&mut chart, family, labels.x, labels.y)?;

    // Markers help while points are few; on long runs they blur the line.
    let marker_size_px = if n_points <= 40 { 3 } else { 0 };
    for (label, points) in lines {
        let color = colors.get(label).copied().unwrap_or(BLACK);
        let style = color.stroke_width(2);
        let drawn = chart
            .draw_series(LineSeries::new(points, style).point_size(marker_size_px))
            .context("draw curve")?;
        if family.is_some() {
            drawn
                .label(label)
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], style));
        }
    }
    if let Some(family) = family {
        if !series.is_empty() {
            draw_legend(&mut chart, family)?;
        }
    }
    Ok(())
}

/// The x range of a line chart: from the smallest x to the largest, at least
/// one unit wide so a single point (a one-episode run) still gets an axis.
fn x_value_range(values: impl Iterator<Item = f64>) -> Range<f64> {
    let (mut low, mut high) = (f64::INFINITY, f64::NEG_INFINITY);
    for value in values {
        low = low.min(value);
        high = high.max(value);
    }
    if !low.is_finite() || !high.is_finite() {
        return 1.0..2.0;
    }
    if high - low < 1.0 {
        return low..low + 1.0;
    }
    low..high
}

/// [`draw_trajectories`] with an explicit font family; `None` draws no text.
fn draw_trajectories_with_font(
    path: &Path,
    panels: &[TrajectoryPanel],
    family: Option<&str>,
    warnings: &mut Vec<String>,
) -> anyhow::Result<()> {
    if panels.is_empty() {
        bail!("no trajectory panels to draw into {}", path.display());
    }
    let (n_rows, n_cols) = grid_shape(panels.len());
    let size_px = figure_size_px(n_rows, n_cols, panels.len(), TRAJECTORY_PANEL_PX);
    let root = BitMapBackend::new(path, size_px).into_drawing_area();
    root.fill(&WHITE)
        .context("fill trajectory figure background")?;
    let labels = panels
        .iter()
        .flat_map(|panel| panel.lines.iter().map(|line| line.label.as_str()));
    let colors = colors_by_label(labels);
    for (panel, area) in panels.iter().zip(root.split_evenly((n_rows, n_cols))) {
        draw_trajectory_panel(&area, panel, &colors, family, warnings)
            .with_context(|| format!("draw trajectory panel {}", panel.title))?;
    }
    root.present()
        .with_context(|| format!("write {}", path.display()))?;
    Ok(())
}

/// Draws one world and its trajectories into `area` at an equal aspect ratio.
fn draw_trajectory_panel(
    area: &DrawingArea<BitMapBackend<'_>, Shift>,
    panel: &TrajectoryPanel,
    colors: &HashMap<String, RGBColor>,
    family: Option<&str>,
    warnings: &mut Vec<String>,
) -> anyhow::Result<()> {
    let mut lines: Vec<(&str, Vec<(f32, f32)>)> = Vec::with_capacity(panel.lines.len());
    for line in &panel.lines {
        let points: Vec<(f32, f32)> = line
            .points
            .iter()
            .copied()
            .filter(|(x, y)| x.is_finite() && y.is_finite())
            .collect();
        let n_skipped = line.points.len() - points.len();
        if n_skipped > 0 {
            warnings.push(format!(
                "{}/{}: {n_skipped} non-finite points not drawn",
                panel.title, line.label
            ));
        }
        if points.is_empty() {
            warnings.push(format!("{}/{}: no points to draw", panel.title, line.label));
        }
        lines.push((line.label.as_str(), points));
    }
    let walls: Vec<[f32; 4]> = panel
        .walls
        .iter()
        .copied()
        .filter(|wall| wall.iter().all(|c| c.is_finite()))
        .collect();
    if walls.len() < panel.walls.len() {
        warnings.push(format!(
            "{}: {} walls with non-finite ends not drawn",
            panel.title,
            panel.walls.len() - walls.len()
        ));
    }

    // The caption is drawn by hand, so the plotting area's pixel size is
    // known before the chart is built: equal aspect needs it up front.
    let (area, label_area_px) = match family {
        Some(family) => (
            area.titled(&panel.title, (family, 24))
                .context("draw trajectory panel title")?,
            (X_LABEL_AREA_PX, Y_LABEL_AREA_PX),
        ),
        None => (area.clone(), (0, 0)),
    };
    let (area_w_px, area_h_px) = area.dim_in_pixel();
    let plot_w_px = area_w_px.saturating_sub(2 * PANEL_MARGIN_PX + label_area_px.1);
    let plot_h_px = area_h_px.saturating_sub(2 * PANEL_MARGIN_PX + label_area_px.0);

    let mut bounds = Bounds::empty();
    for wall in &walls {
        bounds.include(wall[0], wall[1]);
        bounds.include(wall[2], wall[3]);
    }
    for (_, points) in &lines {
        for &(x, y) in points {
            bounds.include(x, y);
        }
    }
    bounds.include(panel.start.0, panel.start.1);
    let (goal_x, goal_y, goal_radius) = panel.goal;
    let goal_radius = if goal_radius.is_finite() {
        goal_radius.abs()
    } else {
        0.0
    };
    bounds.include(goal_x - goal_radius, goal_y - goal_radius);
    bounds.include(goal_x + goal_radius, goal_y + goal_radius);
    let (x_range, y_range) = equal_aspect_ranges(bounds.padded(), plot_w_px, plot_h_px);

    let mut chart = ChartBuilder::on(&area)
        .margin(PANEL_MARGIN_PX)
        .x_label_area_size(label_area_px.0)
        .y_label_area_size(label_area_px.1)
        .build_cartesian_2d(x_range, y_range)
        .context("build trajectory chart")?;
    draw_mesh(&mut chart, family, "x (m)", "y (m)")?;

    chart
        .draw_series(walls.iter().map(|wall| {
            PathElement::new(
                vec![(wall[0], wall[1]), (wall[2], wall[3])],
                BLACK.stroke_width(3),
            )
        }))
        .context("draw walls")?;

    let goal_outline = circle_points(goal_x, goal_y, goal_radius, 72);
    chart
        .draw_series(std::iter::once(Polygon::new(
            goal_outline.clone(),
            GOAL_COLOR.mix(0.2).filled(),
        )))
        .context("draw goal")?;
    let goal_drawn = chart
        .draw_series(std::iter::once(PathElement::new(
            goal_outline,
            GOAL_COLOR.stroke_width(2),
        )))
        .context("draw goal outline")?;
    if family.is_some() {
        goal_drawn
            .label("goal")
            .legend(|(x, y)| Circle::new((x + 12, y), 6, GOAL_COLOR.stroke_width(2)));
    }

    for (label, points) in lines {
        let color = colors.get(label).copied().unwrap_or(BLACK);
        let style = color.stroke_width(2);
        let drawn = chart
            .draw_series(std::iter::once(PathElement::new(points, style)))
            .context("draw trajectory")?;
        if family.is_some() {
            drawn
                .label(label)
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], style));
        }
    }

    // The start dot goes last so no path hides it.
    let start_drawn = chart
        .draw_series(std::iter::once(Circle::new(panel.start, 6, BLACK.filled())))
        .context("draw start")?;
    if let Some(family) = family {
        start_drawn
            .label("start")
            .legend(|(x, y)| Circle::new((x + 12, y), 5, BLACK.filled()));
        draw_legend(&mut chart, family)?;
    }
    Ok(())
}

/// Draws the grid, and with a font the axes, tick labels and axis
/// descriptions. Without a font there are no label areas, so plotters draws
/// only the grid and a black frame stands in for the axes.
fn draw_mesh<X, Y>(
    chart: &mut ChartContext<'_, BitMapBackend<'_>, Cartesian2d<X, Y>>,
    family: Option<&str>,
    x_desc: &str,
    y_desc: &str,
) -> anyhow::Result<()>
where
    X: Ranged + ValueFormatter<X::ValueType>,
    Y: Ranged + ValueFormatter<Y::ValueType>,
{
    let mut mesh = chart.configure_mesh();
    // Only the major grid: the minor lines of plotters crowd a small panel.
    mesh.light_line_style(TRANSPARENT)
        .bold_line_style(RGBColor(220, 220, 220));
    if let Some(family) = family {
        mesh.x_desc(x_desc)
            .y_desc(y_desc)
            .label_style((family, 16))
            .axis_desc_style((family, 18));
    }
    mesh.draw().context("draw chart mesh")?;
    if family.is_none() {
        // `strip_coord_spec` draws in pixels relative to the plotting area.
        let plotting_area = chart.plotting_area().strip_coord_spec();
        let (w_px, h_px) = plotting_area.dim_in_pixel();
        let corner_px = (
            i32::try_from(w_px).unwrap_or(i32::MAX) - 1,
            i32::try_from(h_px).unwrap_or(i32::MAX) - 1,
        );
        let frame = Rectangle::new([(0, 0), corner_px], BLACK.stroke_width(2));
        plotting_area.draw(&frame).context("draw chart frame")?;
    }
    Ok(())
}

/// Draws the legend of every labelled series in the upper right corner, on a
/// mostly opaque background so lines behind it stay faintly visible.
fn draw_legend<'chart, 'backend: 'chart, X: Ranged, Y: Ranged>(
    chart: &mut ChartContext<'chart, BitMapBackend<'backend>, Cartesian2d<X, Y>>,
    family: &str,
) -> anyhow::Result<()> {
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .label_font((family, 16))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        .context("draw legend")?;
    Ok(())
}

/// Rows and columns of a near-square grid holding `n_panels`, columns first:
/// 1 -> 1x1, 2 -> 1x2, 3 and 4 -> 2x2, 5 and 6 -> 2x3.
fn grid_shape(n_panels: usize) -> (usize, usize) {
    let mut n_cols = 1;
    while n_cols * n_cols < n_panels {
        n_cols += 1;
    }
    let n_rows = n_panels.div_ceil(n_cols).max(1);
    (n_rows, n_cols)
}

/// Pixel size of a figure of `n_rows` x `n_cols` panels of `panel_px` each; a
/// lone panel gets [`SINGLE_PANEL_FIGURE_PX`] so it is not tiny.
fn figure_size_px(
    n_rows: usize,
    n_cols: usize,
    n_panels: usize,
    panel_px: (u32, u32),
) -> (u32, u32) {
    if n_panels <= 1 {
        return SINGLE_PANEL_FIGURE_PX;
    }
    let n_cols = u32::try_from(n_cols).unwrap_or(u32::MAX);
    let n_rows = u32::try_from(n_rows).unwrap_or(u32::MAX);
    (
        panel_px.0.saturating_mul(n_cols),
        panel_px.1.saturating_mul(n_rows),
    )
}

/// Gives every distinct label a colour, in order of first appearance.
fn colors_by_label<'a>(labels: impl Iterator<Item = &'a str>) -> HashMap<String, RGBColor> {
    let mut colors = HashMap::new();
    for label in labels {
        if !colors.contains_key(label) {
            let color = SERIES_COLORS[colors.len() % SERIES_COLORS.len()];
            colors.insert(label.to_string(), color);
        }
    }
    colors
}

/// A y range holding every value and zero (durations are compared against
/// zero), with 5% head room, and never empty.
fn padded_value_range(values: impl Iterator<Item = f64>) -> Range<f64> {
    let (mut low, mut high) = (0.0_f64, 0.0_f64);
    for value in values {
        low = low.min(value);
        high = high.max(value);
    }
    let span = high - low;
    if span <= f64::EPSILON {
        return low..low + 1.0;
    }
    let pad = 0.05 * span;
    let low = if low < 0.0 { low - pad } else { low };
    low..high + pad
}

/// Axis-aligned bounds of what a trajectory panel shows, in metres.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Bounds {
    min_x: f32,
    min_y: f32,
    max_x: f32,
    max_y: f32,
}

impl Bounds {
    /// Bounds holding nothing yet.
    fn empty() -> Self {
        Self {
            min_x: f32::INFINITY,
            min_y: f32::INFINITY,
            max_x: f32::NEG_INFINITY,
            max_y: f32::NEG_INFINITY,
        }
    }

    /// Grows the bounds to hold `(x, y)`; non-finite points are ignored.
    fn include(&mut self, x: f32, y: f32) {
        if x.is_finite() && y.is_finite() {
            self.min_x = self.min_x.min(x);
            self.min_y = self.min_y.min(y);
            self.max_x = self.max_x.max(x);
            self.max_y = self.max_y.max(y);
        }
    }

    /// The bounds with a margin of 4% of the larger side (at least 0.1 m) so
    /// walls on the edge stay visible; a unit square if nothing was included.
    fn padded(self) -> Self {
        if self.min_x > self.max_x {
            return Self {
                min_x: 0.0,
                min_y: 0.0,
                max_x: 1.0,
                max_y: 1.0,
            };
        }
        let side_m = (self.max_x - self.min_x).max(self.max_y - self.min_y);
        let pad_m = (0.04 * side_m).max(0.1);
        Self {
            min_x: self.min_x - pad_m,
            min_y: self.min_y - pad_m,
            max_x: self.max_x + pad_m,
            max_y: self.max_y + pad_m,
        }
    }
}

/// Widens the shorter side of `bounds` around its centre so one metre spans
/// as many pixels on both axes of a `plot_w_px` x `plot_h_px` plotting area.
fn equal_aspect_ranges(bounds: Bounds, plot_w_px: u32, plot_h_px: u32) -> (Range<f32>, Range<f32>) {
    let width_m = (bounds.max_x - bounds.min_x).max(f32::EPSILON);
    let height_m = (bounds.max_y - bounds.min_y).max(f32::EPSILON);
    let plot_w_px = plot_w_px.max(1) as f32;
    let plot_h_px = plot_h_px.max(1) as f32;
    let m_per_px = (width_m / plot_w_px).max(height_m / plot_h_px);
    let half_width_m = 0.5 * m_per_px * plot_w_px;
    let half_height_m = 0.5 * m_per_px * plot_h_px;
    let centre_x = 0.5 * (bounds.min_x + bounds.max_x);
    let centre_y = 0.5 * (bounds.min_y + bounds.max_y);
    (
        centre_x - half_width_m..centre_x + half_width_m,
        centre_y - half_height_m..centre_y + half_height_m,
    )
}

/// `n_points` points on the circle of `radius` around `(x, y)`, the first
/// repeated at the end so the outline closes.
fn circle_points(x: f32, y: f32, radius: f32, n_points: usize) -> Vec<(f32, f32)> {
    (0..=n_points)
        .map(|point_idx| {
            let angle_rad = std::f32::consts::TAU * point_idx as f32 / n_points as f32;
            (x + radius * angle_rad.cos(), y + radius * angle_rad.sin())
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Counts pixels that are dark (text, walls, frame) and pixels that are
    /// clearly coloured (series lines, goal).
    fn count_dark_and_coloured_pixels(image: &image::RgbImage) -> (usize, usize) {
        let mut n_dark = 0;
        let mut n_coloured = 0;
        for pixel in image.pixels() {
            let [r, g, b] = pixel.0;
            let max = r.max(g).max(b);
            let min = r.min(g).min(b);
            if max < 80 {
                n_dark += 1;
            }
            if max - min > 100 {
                n_coloured += 1;
            }
        }
        (n_dark, n_coloured)
    }

    fn sample_curve_panels() -> Vec<(String, Vec<CurveSeries>)> {
        (1..=4)
            .map(|world_idx| {
                let series = ["rl", "rl-f", "rl-t-f"]
                    .iter()
                    .enumerate()
                    .map(|(mode_idx, mode)| CurveSeries {
                        label: mode.to_string(),
                        values: (0..12)
                            .map(|episode_idx| {
                                (20.0 + 5.0 * world_idx as f64) / (1.0 + episode_idx as f64)
                                    + mode_idx as f64
                            })
                            .collect(),
                    })
                    .collect();
                (format!("t{world_idx}"), series)
            })
            .collect()
    }

    fn sample_trajectory_panel() -> TrajectoryPanel {
        TrajectoryPanel {
            title: "t1".to_string(),
            walls: vec![
                [0.0, 0.0, 10.0, 0.0],
                [10.0, 0.0, 10.0, 6.0],
                [10.0, 6.0, 0.0, 6.0],
                [0.0, 6.0, 0.0, 0.0],
                [5.0, 0.0, 5.0, 4.0],
            ],
            start: (1.5, 1.0),
            goal: (8.5, 1.0, 0.6),
            lines: vec![
                TrajectoryLine {
                    label: "discrete actions (12.3 m)".to_string(),
                    points: vec![(1.5, 1.0), (1.5, 5.0), (8.5, 5.0), (8.5, 1.0)],
                },
                TrajectoryLine {
                    label: "continuous actions (10.9 m)".to_string(),
                    points: vec![(1.5, 1.0), (3.0, 4.8), (7.0, 4.8), (8.5, 1.0)],
                },
            ],
        }
    }

    #[test]
    fn draws_a_two_by_two_grid_of_learning_curves() -> anyhow::Result<()> {
        let dir = tempfile::tempdir()?;
        let path = dir.path().join("curves.png");
        draw_curves(
            &path,
            "Episode duration",
            "duration (min)",
            &sample_curve_panels(),
        )?;
        let image = image::open(&path)?.to_rgb8();
        assert_eq!(image.dimensions(), (1200, 900));
        let (n_dark, n_coloured) = count_dark_and_coloured_pixels(&image);
        assert!(n_dark > 100, "only {n_dark} dark pixels");
        assert!(n_coloured > 1000, "only {n_coloured} coloured pixels");
        Ok(())
    }

    #[test]
    fn draws_trajectories_over_walls() -> anyhow::Result<()> {
        let dir = tempfile::tempdir()?;
        let path = dir.path().join("trajectories.png");
        let mut second = sample_trajectory_panel();
        second.title = "t2".to_string();
        draw_trajectories(&path, &[sample_trajectory_panel(), second])?;
        let image = image::open(&path)?.to_rgb8();
        assert_eq!(image.dimensions(), (1200, 600));
        let (n_dark, n_coloured) = count_dark_and_coloured_pixels(&image);
        assert!(n_dark > 1000, "only {n_dark} dark pixels");
        assert!(n_coloured > 1000, "only {n_coloured} coloured pixels");
        Ok(())
    }

    #[test]
    fn draws_a_single_trajectory_panel_at_the_default_size() -> anyhow::Result<()> {
        let dir = tempfile::tempdir()?;
        let path = dir.path().join("one.png");
        draw_trajectories(&path, &[sample_trajectory_panel()])?;
        let image = image::open(&path)?.to_rgb8();
        assert_eq!(image.dimensions(), (1200, 900));
        Ok(())
    }

    #[test]
    fn draws_figures_without_text_when_no_font_is_available() -> anyhow::Result<()> {
        let dir = tempfile::tempdir()?;
        let curves_path = dir.path().join("curves.png");
        let mut warnings = Vec::new();
        draw_curves_with_font(
            &curves_path,
            "unused",
            "unused",
            &sample_curve_panels(),
            None,
            &mut warnings,
        )?;
        let trajectories_path = dir.path().join("trajectories.png");
        draw_trajectories_with_font(
            &trajectories_path,
            &[sample_trajectory_panel()],
            None,
            &mut warnings,
        )?;
        assert!(warnings.is_empty(), "{warnings:?}");
        for path in [curves_path, trajectories_path] {
            let image = image::open(&path)?.to_rgb8();
            let (n_dark, n_coloured) = count_dark_and_coloured_pixels(&image);
            assert!(
                n_dark > 100,
                "{}: only {n_dark} dark pixels",
                path.display()
            );
            assert!(
                n_coloured > 1000,
                "{}: only {n_coloured} coloured pixels",
                path.display()
            );
        }
        Ok(())
    }

    #[test]
    fn reports_a_missing_font_instead_of_failing() {
        let setup = register_first_font(Some(Path::new("/nonexistent/teachbot-font.ttf")), &[]);
        assert!(!setup.text_enabled);
        assert_eq!(setup.family(), None);
        assert_eq!(setup.warnings.len(), 2, "{:?}", setup.warnings);
        assert!(setup.warnings[0].starts_with("TEACHBOT_FONT=/nonexistent/teachbot-font.ttf"));
        assert!(setup.warnings[1].starts_with("no font found"));
    }

    #[test]
    fn reports_a_file_that_is_not_a_font() -> anyhow::Result<()> {
        let dir = tempfile::tempdir()?;
        let not_a_font = dir.path().join("not-a-font.ttf");
        std::fs::write(&not_a_font, b"definitely not a TrueType file")?;
        let not_a_font_str = not_a_font.to_string_lossy().into_owned();
        let setup = register_first_font(None, &[not_a_font_str.as_str()]);
        assert!(!setup.text_enabled);
        assert!(
            setup.warnings[0].contains("not a usable font file"),
            "{:?}",
            setup.warnings
        );
        Ok(())
    }

    #[test]
    fn warns_about_values_it_cannot_draw() -> anyhow::Result<()> {
        let dir = tempfile::tempdir()?;
        let path = dir.path().join("nan.png");
        let panels = vec![(
            "t1".to_string(),
            vec![CurveSeries {
                label: "rl".to_string(),
                values: vec![3.0, f64::NAN, 1.0, f64::INFINITY],
            }],
        )];
        let mut warnings = Vec::new();
        draw_curves_with_font(&path, "t", "y", &panels, None, &mut warnings)?;
        assert_eq!(
            warnings,
            vec!["t1/rl: 2 non-finite values not drawn".to_string()]
        );
        Ok(())
    }

    #[test]
    fn refuses_to_draw_no_panels() {
        let path = std::env::temp_dir().join("teachbot-never-written.png");
        assert!(draw_curves(&path, "t", "y", &[]).is_err());
        assert!(draw_trajectories(&path, &[]).is_err());
        assert!(!path.exists());
    }

    #[test]
    fn lays_panels_out_in_a_near_square_grid() {
        assert_eq!(grid_shape(1), (1, 1));
        assert_eq!(grid_shape(2), (1, 2));
        assert_eq!(grid_shape(3), (2, 2));
        assert_eq!(grid_shape(4), (2, 2));
        assert_eq!(grid_shape(5), (2, 3));
        assert_eq!(grid_shape(9), (3, 3));
    }

    #[test]
    fn widens_the_short_side_for_equal_aspect() {
        // 10 m x 5 m into 100 x 100 px: 0.1 m per px on both axes, so the
        // y range grows from 0..5 to -2.5..7.5 around its centre 2.5.
        let bounds = Bounds {
            min_x: 0.0,
            min_y: 0.0,
            max_x: 10.0,
            max_y: 5.0,
        };
        let (x_range, y_range) = equal_aspect_ranges(bounds, 100, 100);
        assert_eq!(x_range, 0.0..10.0);
        assert_eq!(y_range, -2.5..7.5);
    }

    #[test]
    fn keeps_zero_and_head_room_in_the_value_range() {
        assert_eq!(padded_value_range([2.0, 10.0].into_iter()), 0.0..10.5);
        assert_eq!(padded_value_range([-10.0, 10.0].into_iter()), -11.0..11.0);
        assert_eq!(padded_value_range(std::iter::empty()), 0.0..1.0);
    }
}
