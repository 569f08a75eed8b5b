//! The SVG writer, without any plotting dependency: line charts with a band per
//! series and optionally every seed's curve ([`LineChart`]), scatters of 2-D points
//! coloured by a value ([`Scatter`], paper figure 4) and maps of values over a 2-D
//! extent ([`Heatmap`]). Titles are fitted to their canvas by an estimate of their
//! width ([`text_width`]).

use std::fmt::Write as _;

/// Colours of series, in order (colour-blind-safe palette).
pub const PALETTE: &[&str] = &[
    "#0072B2", "#D55E00", "#009E73", "#CC79A7", "#E69F00", "#56B4E9", "#F0E442", "#000000",
];

const W: f64 = 750.0;
const H: f64 = 440.0;
const ML: f64 = 70.0;
const MR: f64 = 200.0;
const MT: f64 = 40.0;
const MB: f64 = 55.0;

/// One curve: points and an optional band (lower, upper) per point.
#[derive(Debug, Clone, Default)]
pub struct Series {
    /// Legend label.
    pub label: String,
    /// (x, y) points.
    pub points: Vec<(f64, f64)>,
    /// (lower, upper) per point, same length as `points`, or empty.
    pub band: Vec<(f64, f64)>,
    /// Its colour (None: the palette's colour of its position).
    pub colour: Option<String>,
    /// The curve of each seed behind the mean, drawn thin in the series' colour (empty:
    /// none).
    pub seeds: Vec<SeedCurve>,
}

/// One seed's curve of a [`Series`].
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SeedCurve {
    /// The seed.
    pub seed: u64,
    /// (x, y) points.
    pub points: Vec<(f64, f64)>,
}

/// Free space kept at either side of a title.
const TITLE_PAD: f64 = 8.0;

/// The width of `text` set in `size`-unit type, estimated from DejaVu Sans's advance
/// widths (the font PNG copies use, and wider than most sans-serif fonts), so text
/// estimated to fit fits in those fonts too.
pub fn text_width(text: &str, size: f64) -> f64 {
    let em: f64 = text
        .chars()
        .map(|c| match c {
            'i' | 'j' | 'l' | '\'' => 0.28,
            ' ' | ',' | '.' | ':' | ';' | '!' | '|' | '/' | 'I' | 'J' => 0.34,
            '-' | '(' | ')' | '[' | ']' | 'f' | 't' | 'r' => 0.42,
            's' | 'z' | 'c' | '?' | '"' | '*' | '_' | '`' => 0.56,
            'm' | 'M' | 'W' | '%' | '@' => 1.0,
            'w' => 0.84,
            'a'..='z' | '0'..='9' | '$' | '{' | '}' | 'F' | 'L' | 'P' | 'T' | 'Y' => 0.64,
            'A'..='Z' | '#' | '&' | '+' | '<' | '=' | '>' | '^' | '~' => 0.84,
            _ => 1.0,
        })
        .sum();
    em * size
}

/// The colour of a method, the same in every figure (TD3 runs, `td3-<method>`, share
/// their method's); other labels get None (the palette by position).
pub fn method_colour(label: &str) -> Option<String> {
    let method = label.split(' ').next().unwrap_or(label);
    let method = method.strip_prefix("td3-").unwrap_or(method);
    let c = match method {
        "doie" => "#0072B2",
        "doie-shaped" => "#8C564B",
        "doie-antishaped" => "#E69F00",
        "reward-shaping" => "#CC79A7",
        "e-greedy" | "rbfdqn" => "#000000",
        "random" => "#999999",
        "opt-bias" => "#D55E00",
        "rnd" => "#009E73",
        "mpe" => "#56B4E9",
        "opiq" => "#7F3C8D",
        _ => return None,
    };
    Some(c.to_string())
}

/// Lays SVG documents (each with `width` and `height` attributes, as this module writes
/// them) out on a grid of `cols` columns under a title, as one document.
pub fn grid(docs: &[String], cols: usize, title: &str) -> String {
    let cols = cols.min(docs.len()).max(1);
    let rows = docs.len().div_ceil(cols);
    let top = 42.0;
    // Cells of the first document's size.
    let attr = |name: &str| -> Option<f64> {
        let d = docs.first()?;
        let head = &d[..d.find('>')?];
        let at = head.find(&format!(" {name}=\""))? + name.len() + 3;
        head[at..].split('"').next()?.parse().ok()
    };
    let (w, h) = (attr("width").unwrap_or(W), attr("height").unwrap_or(H));
    // A canvas wider than the cells when the title needs it, the cells centred on it.
    let cells = w * cols as f64;
    let width = cells.max((title_width(title, GRID_TITLE_SIZE) + 2.0 * TITLE_PAD).ceil());
    let left = ((width - cells) * 5.0).round() / 10.0;
    let mut out = format!(
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{width}" height="{}" font-family="sans-serif"><rect x="0" y="0" width="100%" height="100%" fill="white"/>{}"#,
        top + h * rows as f64,
        title_text(width / 2.0, width, title, GRID_TITLE_SIZE)
    );
    for (i, d) in docs.iter().enumerate() {
        let (x, y) = (left + w * (i % cols) as f64, top + h * (i / cols) as f64);
        let inner = d.trim().strip_prefix("<svg ").unwrap_or(d);
        let _ = write!(out, r#"<svg x="{x}" y="{y}" {inner}"#);
    }
    out.push_str("</svg>\n");
    out
}

/// A line chart with bands.
#[derive(Debug, Clone, Default)]
pub struct LineChart {
    /// Title.
    pub title: String,
    /// X-axis label.
    pub x_label: String,
    /// Y-axis label.
    pub y_label: String,
    /// Curves.
    pub series: Vec<Series>,
}

/// "Nice" tick positions covering `[lo, hi]`.
pub fn ticks(lo: f64, hi: f64, target: usize) -> Vec<f64> {
    if hi <= lo || !lo.is_finite() || !hi.is_finite() {
        return vec![lo];
    }
    let raw = (hi - lo) / target.max(1) as f64;
    let mag = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 5.0, 10.0]
        .iter()
        .map(|m| m * mag)
        .find(|s| *s >= raw)
        .unwrap_or(10.0 * mag);
    let start = (lo / step).ceil() * step;
    let mut t = Vec::new();
    let mut x = start;
    while x <= hi + step * 1e-9 {
        t.push(if x.abs() < step * 1e-9 { 0.0 } else { x });
        x += step;
    }
    t
}

fn fmt_tick(x: f64) -> String {
    if x == 0.0 {
        "0".into()
    } else if x.abs() >= 1e4 || x.abs() < 1e-3 {
        format!("{x:.0e}")
    } else {
        let s = format!("{x:.3}");
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    }
}

fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

struct Frame {
    x0: f64,
    x1: f64,
    y0: f64,
    y1: f64,
}

impl Frame {
    fn px(&self, x: f64) -> f64 {
        ML + (x - self.x0) / (self.x1 - self.x0) * (W - ML - MR)
    }
    fn py(&self, y: f64) -> f64 {
        H - MB - (y - self.y0) / (self.y1 - self.y0) * (H - MT - MB)
    }
}

/// Type size of a grid's title.
const GRID_TITLE_SIZE: f64 = 18.0;

/// A title's two lines: the title, and a second line (after a newline, e.g. a scaled
/// run's caption) in smaller type.
fn title_lines(title: &str, size: f64) -> [(&str, f64); 2] {
    let (main, sub) = title.split_once('\n').unwrap_or((title, ""));
    [(main, size), (sub, (size * 0.7).round())]
}

/// The estimated width of a title's wider line at type size `size`.
fn title_width(title: &str, size: f64) -> f64 {
    title_lines(title, size)
        .iter()
        .map(|(t, s)| text_width(t, *s))
        .fold(0.0, f64::max)
}

/// A title (see [`title_lines`]) centred on `x` where it fits on a canvas `width`
/// wide; moved towards the canvas's middle, then set smaller, where it does not.
fn title_text(x: f64, width: f64, title: &str, size: f64) -> String {
    let room = (width - 2.0 * TITLE_PAD).max(1.0);
    let full = title_width(title, size);
    let shrink = if full > room { room / full } else { 1.0 };
    let half = full * shrink / 2.0;
    let x = x.clamp(
        (TITLE_PAD + half).min(width / 2.0),
        (width - TITLE_PAD - half).max(width / 2.0),
    );
    let [(main, size), (sub, sub_size)] = title_lines(title, size);
    // Type sizes to a tenth of a unit, rounded down so the estimate stays within room.
    let fit = |s: f64| (s * shrink * 10.0).floor() / 10.0;
    let mut t = format!(
        r#"<text x="{x}" y="{}" font-size="{}" text-anchor="middle">{}</text>"#,
        if sub.is_empty() { 24.0 } else { 19.0 },
        fit(size),
        esc(main)
    );
    if !sub.is_empty() {
        let _ = write!(
            t,
            r##"<text x="{x}" y="35" font-size="{}" text-anchor="middle" fill="#a00">{}</text>"##,
            fit(sub_size),
            esc(sub)
        );
    }
    t
}

fn axes(svg: &mut String, f: &Frame, title: &str, xl: &str, yl: &str) {
    let _ = write!(
        svg,
        r#"<rect x="0" y="0" width="{W}" height="{H}" fill="white"/>{}"#,
        title_text((ML + W - MR) / 2.0, W, title, 16.0)
    );
    let _ = write!(
        svg,
        r##"<rect x="{ML}" y="{MT}" width="{}" height="{}" fill="none" stroke="#444"/>"##,
        W - ML - MR,
        H - MT - MB
    );
    for t in ticks(f.x0, f.x1, 6) {
        let x = f.px(t);
        let _ = write!(
            svg,
            r##"<line x1="{x}" y1="{}" x2="{x}" y2="{}" stroke="#444"/><text x="{x}" y="{}" font-size="12" text-anchor="middle">{}</text>"##,
            H - MB,
            H - MB + 5.0,
            H - MB + 19.0,
            fmt_tick(t)
        );
    }
    for t in ticks(f.y0, f.y1, 5) {
        let y = f.py(t);
        let _ = write!(
            svg,
            r##"<line x1="{}" y1="{y}" x2="{ML}" y2="{y}" stroke="#444"/><line x1="{ML}" y1="{y}" x2="{}" y2="{y}" stroke="#eee"/><text x="{}" y="{}" font-size="12" text-anchor="end">{}</text>"##,
            ML - 5.0,
            W - MR,
            ML - 8.0,
            y + 4.0,
            fmt_tick(t)
        );
    }
    // The y label runs along the plot's height: smaller type where it is longer.
    let y_size = (13.0 * ((H - MT - MB) / text_width(yl, 13.0)).min(1.0) * 10.0).floor() / 10.0;
    let _ = write!(
        svg,
        r#"<text x="{}" y="{}" font-size="13" text-anchor="middle">{}</text><text x="16" y="{}" font-size="{y_size}" text-anchor="middle" transform="rotate(-90 16 {})">{}</text>"#,
        (ML + W - MR) / 2.0,
        H - 14.0,
        esc(xl),
        (MT + H - MB) / 2.0,
        (MT + H - MB) / 2.0,
        esc(yl)
    );
}

impl LineChart {
    /// Renders the chart as an SVG document.
    pub fn to_svg(&self) -> String {
        let all = self.series.iter().flat_map(|s| {
            s.points
                .iter()
                .chain(s.seeds.iter().flat_map(|c| &c.points))
                .map(|p| (p.0, p.1, p.1))
                .chain(s.band.iter().zip(&s.points).map(|(b, p)| (p.0, b.0, b.1)))
        });
        let (mut x0, mut x1, mut y0, mut y1) = (
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
        );
        for (x, lo, hi) in all {
            if x.is_finite() && lo.is_finite() && hi.is_finite() {
                x0 = x0.min(x);
                x1 = x1.max(x);
                y0 = y0.min(lo);
                y1 = y1.max(hi);
            }
        }
        if !x0.is_finite() {
            (x0, x1, y0, y1) = (0.0, 1.0, 0.0, 1.0);
        }
        if x1 <= x0 {
            x1 = x0 + 1.0;
        }
        if y1 <= y0 {
            y1 = y0 + 1.0;
        }
        let pad = (y1 - y0) * 0.05;
        let f = Frame {
            x0,
            x1,
            y0: y0 - pad,
            y1: y1 + pad,
        };
        let mut svg = format!(
            r#"<svg xmlns="http://www.w3.org/2000/svg" width="{W}" height="{H}" font-family="sans-serif">"#
        );
        axes(&mut svg, &f, &self.title, &self.x_label, &self.y_label);
        for (i, s) in self.series.iter().enumerate() {
            let c = s.colour.as_deref().unwrap_or(PALETTE[i % PALETTE.len()]);
            if s.band.len() == s.points.len() && !s.band.is_empty() {
                let mut d = String::new();
                for (p, b) in s.points.iter().zip(&s.band) {
                    let _ = write!(d, "{:.1},{:.1} ", f.px(p.0), f.py(b.1));
                }
                for (p, b) in s.points.iter().zip(&s.band).rev() {
                    let _ = write!(d, "{:.1},{:.1} ", f.px(p.0), f.py(b.0));
                }
                let _ = write!(
                    svg,
                    r#"<polygon points="{d}" fill="{c}" fill-opacity="0.18" stroke="none"/>"#
                );
            }
            let line = |pts: &[(f64, f64)]| {
                let mut d = String::new();
                for p in pts {
                    let _ = write!(d, "{:.1},{:.1} ", f.px(p.0), f.py(p.1));
                }
                d
            };
            for sc in &s.seeds {
                let _ = write!(
                    svg,
                    r#"<polyline class="seed" data-seed="{}" points="{}" fill="none" stroke="{c}" stroke-width="0.8" stroke-opacity="0.5"/>"#,
                    sc.seed,
                    line(&sc.points)
                );
            }
            let _ = write!(
                svg,
                r#"<polyline class="mean" points="{}" fill="none" stroke="{c}" stroke-width="1.8"/>"#,
                line(&s.points)
            );
            let ly = MT + 14.0 + 20.0 * i as f64;
            let _ = write!(
                svg,
                r#"<line x1="{}" y1="{ly}" x2="{}" y2="{ly}" stroke="{c}" stroke-width="3"/><text x="{}" y="{}" font-size="12">{}</text>"#,
                W - MR + 12.0,
                W - MR + 32.0,
                W - MR + 38.0,
                ly + 4.0,
                esc(&s.label)
            );
        }
        svg.push_str("</svg>\n");
        svg
    }
}

/// A scatter of 2-D points coloured by a value (episode), with optional wall segments.
#[derive(Debug, Clone, Default)]
pub struct Scatter {
    /// Title.
    pub title: String,
    /// (x, y, colour value) points.
    pub points: Vec<(f64, f64, f64)>,
    /// Line segments drawn on top ((x0, y0), (x1, y1)).
    pub segments: Vec<Segment>,
    /// Plot extent (x0, x1, y0, y1).
    pub extent: (f64, f64, f64, f64),
    /// Label of the colour value.
    pub colour_label: String,
}

/// Viridis-like colour for `t` in [0, 1] (blue early, yellow late, as in figure 4).
pub fn colour(t: f64) -> String {
    let t = t.clamp(0.0, 1.0);
    let stops = [
        (68.0, 1.0, 84.0),
        (59.0, 82.0, 139.0),
        (33.0, 145.0, 140.0),
        (94.0, 201.0, 98.0),
        (253.0, 231.0, 37.0),
    ];
    let u = t * (stops.len() - 1) as f64;
    let i = (u.floor() as usize).min(stops.len() - 2);
    let w = u - i as f64;
    let (a, b) = (stops[i], stops[i + 1]);
    let m = |x: f64, y: f64| (x + (y - x) * w).round() as u8;
    format!("#{:02x}{:02x}{:02x}", m(a.0, b.0), m(a.1, b.1), m(a.2, b.2))
}

/// A line segment `((x0, y0), (x1, y1))`, e.g. a maze wall.
pub type Segment = ((f64, f64), (f64, f64));

/// The square plot area shared by the 2-D maps: coordinates, header, walls and the
/// colour bar.
struct MapFrame {
    extent: (f64, f64, f64, f64),
}

impl MapFrame {
    const SIZE: f64 = 480.0;
    const OX: f64 = 40.0;
    const OY: f64 = 40.0;

    fn px(&self, x: f64) -> f64 {
        let (x0, x1, _, _) = self.extent;
        Self::OX + (x - x0) / (x1 - x0) * Self::SIZE
    }

    fn py(&self, y: f64) -> f64 {
        let (_, _, y0, y1) = self.extent;
        Self::OY + Self::SIZE - (y - y0) / (y1 - y0) * Self::SIZE
    }

    /// The document's opening, background and title.
    fn open(&self, title: &str) -> String {
        let width = Self::SIZE + 160.0;
        format!(
            r#"<svg xmlns="http://www.w3.org/2000/svg" width="{width}" height="{}" font-family="sans-serif"><rect width="100%" height="100%" fill="white"/>{}"#,
            Self::SIZE + 80.0,
            title_text(Self::OX + Self::SIZE / 2.0, width, title, 15.0)
        )
    }

    fn walls(&self, svg: &mut String, segments: &[Segment], stroke: &str) {
        for ((a, b), (c, d)) in segments {
            let _ = write!(
                svg,
                r#"<line x1="{:.1}" y1="{:.1}" x2="{:.1}" y2="{:.1}" stroke="{stroke}" stroke-width="2.5"/>"#,
                self.px(*a),
                self.py(*b),
                self.px(*c),
                self.py(*d)
            );
        }
    }

    /// The colour bar with its end labels and title, and the document's close.
    fn close(&self, svg: &mut String, lo: &str, hi: &str, label: &str) {
        let (size, ox, oy) = (Self::SIZE, Self::OX, Self::OY);
        for k in 0..50 {
            let _ = write!(
                svg,
                r#"<rect x="{}" y="{:.1}" width="16" height="{:.1}" fill="{}"/>"#,
                ox + size + 30.0,
                oy + size - (k + 1) as f64 * size / 50.0,
                size / 50.0 + 0.5,
                colour(k as f64 / 49.0)
            );
        }
        let _ = write!(
            svg,
            r#"<text x="{}" y="{}" font-size="12">{}</text><text x="{}" y="{}" font-size="12">{}</text><text x="{}" y="{}" font-size="12">{}</text></svg>"#,
            ox + size + 52.0,
            oy + size,
            esc(lo),
            ox + size + 52.0,
            oy + 10.0,
            esc(hi),
            ox + size + 22.0,
            oy + size + 30.0,
            esc(label)
        );
        svg.push('\n');
    }
}

impl Scatter {
    /// Renders the map as an SVG document (square plot area).
    pub fn to_svg(&self) -> String {
        let f = MapFrame {
            extent: self.extent,
        };
        let (cmin, cmax) = self
            .points
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
                (a.min(p.2), b.max(p.2))
            });
        let span = if cmax > cmin { cmax - cmin } else { 1.0 };
        let mut svg = f.open(&self.title);
        for p in &self.points {
            let _ = write!(
                svg,
                r#"<circle cx="{:.1}" cy="{:.1}" r="1.3" fill="{}"/>"#,
                f.px(p.0),
                f.py(p.1),
                colour((p.2 - cmin) / span)
            );
        }
        f.walls(&mut svg, &self.segments, "black");
        f.close(
            &mut svg,
            &fmt_tick(cmin),
            &fmt_tick(cmax),
            &self.colour_label,
        );
        svg
    }
}

/// A map of values on a regular grid over a 2-D extent (e.g. knownness over the maze),
/// with optional wall segments drawn on top.
#[derive(Debug, Clone, Default)]
pub struct Heatmap {
    /// Title.
    pub title: String,
    /// Cells per side.
    pub n: usize,
    /// `n * n` values, row `j` (y, bottom first) times `n` plus column `i` (x).
    pub values: Vec<f64>,
    /// Extent (x0, x1, y0, y1).
    pub extent: (f64, f64, f64, f64),
    /// Wall segments.
    pub segments: Vec<Segment>,
    /// Label of the value.
    pub colour_label: String,
    /// The values at the two ends of the colour scale (None: 0 and 1); values beyond
    /// them take the end colours.
    pub range: Option<(f64, f64)>,
    /// Arrows drawn over the map, from their first point to their second (e.g. the
    /// greedy action at grid points).
    pub arrows: Vec<Segment>,
}

impl Heatmap {
    /// Renders the map as an SVG document; values are clamped to the colour range.
    pub fn to_svg(&self) -> String {
        let f = MapFrame {
            extent: self.extent,
        };
        let (lo, hi) = self.range.unwrap_or((0.0, 1.0));
        let span = if hi > lo { hi - lo } else { 1.0 };
        let cell = MapFrame::SIZE / self.n.max(1) as f64;
        let mut svg = f.open(&self.title);
        for j in 0..self.n {
            for i in 0..self.n {
                let v = self.values.get(j * self.n + i).copied().unwrap_or(lo);
                let v = ((v - lo) / span).clamp(0.0, 1.0);
                let _ = write!(
                    svg,
                    r#"<rect x="{:.2}" y="{:.2}" width="{:.2}" height="{:.2}" fill="{}"/>"#,
                    MapFrame::OX + i as f64 * cell,
                    MapFrame::OY + MapFrame::SIZE - (j + 1) as f64 * cell,
                    cell + 0.3,
                    cell + 0.3,
                    colour(v)
                );
            }
        }
        f.walls(&mut svg, &self.segments, "white");
        for ((a, b), (c, d)) in &self.arrows {
            let (x0, y0, x1, y1) = (f.px(*a), f.py(*b), f.px(*c), f.py(*d));
            let (dx, dy) = (x1 - x0, y1 - y0);
            let len = dx.hypot(dy);
            let _ = write!(
                svg,
                r#"<line x1="{x0:.1}" y1="{y0:.1}" x2="{x1:.1}" y2="{y1:.1}" stroke="black" stroke-width="1.2"/>"#
            );
            if len > 1e-9 {
                // The head: two strokes of a third of the length, 25 degrees off.
                let (ux, uy) = (dx / len, dy / len);
                let h = len / 3.0;
                for side in [-1.0f64, 1.0] {
                    let (c, s) = (25f64.to_radians().cos(), side * 25f64.to_radians().sin());
                    let (hx, hy) = (ux * c - uy * s, ux * s + uy * c);
                    let _ = write!(
                        svg,
                        r#"<line x1="{x1:.1}" y1="{y1:.1}" x2="{:.1}" y2="{:.1}" stroke="black" stroke-width="1.2"/>"#,
                        x1 - h * hx,
                        y1 - h * hy
                    );
                }
            }
        }
        f.close(&mut svg, &fmt_tick(lo), &fmt_tick(hi), &self.colour_label);
        svg
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_are_round_and_cover_the_range() {
        assert_eq!(
            ticks(0.0, 1.0, 5),
            vec![0.0, 0.2, 0.4, 0.6000000000000001, 0.8, 1.0]
        );
        let t = ticks(3.0, 1997.0, 6);
        assert_eq!(t.first(), Some(&500.0));
        assert_eq!(t.last(), Some(&1500.0));
        assert!(ticks(1.0, 1.0, 5).len() == 1);
    }

    #[test]
    fn charts_are_well_formed_svg() {
        let c = LineChart {
            title: "a <b>".into(),
            x_label: "episode".into(),
            y_label: "return".into(),
            series: vec![Series {
                label: "doie".into(),
                points: vec![(1.0, 0.0), (2.0, 1.0)],
                band: vec![(-0.5, 0.5), (0.5, 1.5)],
                colour: None,
                seeds: vec![],
            }],
        };
        let s = c.to_svg();
        assert!(s.starts_with("<svg") && s.trim_end().ends_with("</svg>"));
        assert!(s.contains("a &lt;b&gt;") && s.contains("<polygon") && s.contains("<polyline"));
        assert_eq!(colour(0.0), "#440154");
        assert_eq!(colour(1.0), "#fde725");
    }
}
