//! What a figure shows, read back from the SVG this module's figures are
//! written as: its texts with their font sizes, its rectangles, lines and
//! markers. The figures mark their plotting areas with an unfilled
//! [`FRAME_STROKE`] rectangle and their legends with an unfilled
//! [`LEGEND_STROKE`] one, so a test (or a user's script) can find the tick
//! labels of each axis, the legend and the curves without knowing how the
//! figure was drawn.

/// The SVG stroke of a plotting area's frame.
pub const FRAME_STROKE: &str = "#000000";
/// The SVG stroke of a legend's box.
pub const LEGEND_STROKE: &str = "#606060";

/// An axis-aligned rectangle in SVG pixels, `x0 ≤ x1`, `y0 ≤ y1` (y down).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rect {
    pub x0: f64,
    pub y0: f64,
    pub x1: f64,
    pub y1: f64,
}

impl Rect {
    pub fn new(x0: f64, y0: f64, x1: f64, y1: f64) -> Rect {
        Rect {
            x0: x0.min(x1),
            y0: y0.min(y1),
            x1: x0.max(x1),
            y1: y0.max(y1),
        }
    }

    pub fn width(&self) -> f64 {
        self.x1 - self.x0
    }

    pub fn height(&self) -> f64 {
        self.y1 - self.y0
    }

    /// Whether the two share any point (touching edges count).
    pub fn intersects(&self, other: &Rect) -> bool {
        self.x0 <= other.x1 && other.x0 <= self.x1 && self.y0 <= other.y1 && other.y0 <= self.y1
    }

    /// Whether `(x, y)` lies inside, `slack` pixels allowed.
    pub fn contains(&self, (x, y): (f64, f64), slack: f64) -> bool {
        x >= self.x0 - slack && x <= self.x1 + slack && y >= self.y0 - slack && y <= self.y1 + slack
    }
}

/// One `<text>`.
#[derive(Debug, Clone, PartialEq)]
pub struct Text {
    /// The anchor point, px.
    pub x: f64,
    pub y: f64,
    /// `font-size`, px.
    pub font_px: f64,
    /// `text-anchor`: start, middle or end.
    pub anchor: String,
    pub rotated: bool,
    pub content: String,
}

/// Average advance of a sans-serif character, in em: the estimate the
/// figures lay out their legends with.
pub const CHAR_EM: f64 = 0.6;

impl Text {
    /// An upper estimate of the box the text covers (horizontal text).
    pub fn bbox(&self) -> Rect {
        let width = self.content.chars().count() as f64 * CHAR_EM * self.font_px;
        let x0 = match self.anchor.as_str() {
            "end" => self.x - width,
            "middle" => self.x - width / 2.0,
            _ => self.x,
        };
        Rect::new(x0, self.y - 0.6 * self.font_px, x0 + width, self.y + 0.6 * self.font_px)
    }
}

/// One `<rect>`.
#[derive(Debug, Clone, PartialEq)]
pub struct Shape {
    pub rect: Rect,
    /// `fill`, `none` for an outline.
    pub fill: String,
    pub stroke: String,
}

/// One `<polyline>`, `<polygon>` or `<line>`.
#[derive(Debug, Clone, PartialEq)]
pub struct Path {
    pub points: Vec<(f64, f64)>,
    pub stroke: String,
    pub fill: String,
    pub closed: bool,
}

/// One `<circle>`.
#[derive(Debug, Clone, PartialEq)]
pub struct Dot {
    pub centre: (f64, f64),
    pub radius: f64,
    pub fill: String,
    pub stroke: String,
}

/// A parsed figure.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Figure {
    pub width: f64,
    pub height: f64,
    pub texts: Vec<Text>,
    pub rects: Vec<Shape>,
    pub paths: Vec<Path>,
    pub dots: Vec<Dot>,
}

/// The attributes of one tag, in order.
fn attributes(tag: &str) -> Vec<(&str, &str)> {
    let mut out = Vec::new();
    let mut rest = tag;
    while let Some(eq) = rest.find("=\"") {
        let name = rest[..eq].trim().rsplit(' ').next().unwrap_or("");
        let after = &rest[eq + 2..];
        let Some(close) = after.find('"') else { break };
        out.push((name, &after[..close]));
        rest = &after[close + 1..];
    }
    out
}

fn unescape(text: &str) -> String {
    text.replace("&lt;", "<")
        .replace("&gt;", ">")
        .replace("&quot;", "\"")
        .replace("&apos;", "'")
        .replace("&amp;", "&")
}

fn points(text: &str) -> Vec<(f64, f64)> {
    text.split_whitespace()
        .filter_map(|pair| {
            let (x, y) = pair.split_once(',')?;
            Some((x.parse().ok()?, y.parse().ok()?))
        })
        .collect()
}

impl Figure {
    /// Reads the SVG `text`; an element it cannot read is an error naming it.
    pub fn parse(text: &str) -> Result<Figure, String> {
        let mut figure = Figure::default();
        let mut rest = text;
        while let Some(open) = rest.find('<') {
            rest = &rest[open + 1..];
            let close = rest.find('>').ok_or("an unclosed tag")?;
            let tag = &rest[..close];
            rest = &rest[close + 1..];
            let name = tag.split_whitespace().next().unwrap_or("");
            let attrs = attributes(tag);
            let get = |key: &str| attrs.iter().find(|(k, _)| *k == key).map(|(_, v)| *v);
            let number = |key: &str| -> Result<f64, String> {
                get(key)
                    .and_then(|v| v.parse().ok())
                    .ok_or_else(|| format!("<{name}> without a numeric {key}: <{tag}>"))
            };
            let paint = |key: &str| get(key).unwrap_or("none").to_string();
            match name {
                "svg" => {
                    figure.width = number("width")?;
                    figure.height = number("height")?;
                }
                "text" => {
                    let end = rest.find("</text>").ok_or("a <text> without </text>")?;
                    figure.texts.push(Text {
                        x: number("x")?,
                        y: number("y")?,
                        font_px: number("font-size")?,
                        anchor: get("text-anchor").unwrap_or("start").to_string(),
                        rotated: get("transform").is_some_and(|t| t.contains("rotate")),
                        content: unescape(rest[..end].trim()),
                    });
                    rest = &rest[end + "</text>".len()..];
                }
                "rect" => {
                    let (x, y) = (number("x")?, number("y")?);
                    figure.rects.push(Shape {
                        rect: Rect::new(x, y, x + number("width")?, y + number("height")?),
                        fill: paint("fill"),
                        stroke: paint("stroke"),
                    });
                }
                "polyline" | "polygon" => figure.paths.push(Path {
                    points: points(get("points").unwrap_or("")),
                    stroke: paint("stroke"),
                    fill: paint("fill"),
                    closed: name == "polygon",
                }),
                "line" => figure.paths.push(Path {
                    points: vec![(number("x1")?, number("y1")?), (number("x2")?, number("y2")?)],
                    stroke: paint("stroke"),
                    fill: "none".into(),
                    closed: false,
                }),
                "circle" => figure.dots.push(Dot {
                    centre: (number("cx")?, number("cy")?),
                    radius: number("r")?,
                    fill: paint("fill"),
                    stroke: paint("stroke"),
                }),
                _ => {}
            }
        }
        if figure.width <= 0.0 {
            return Err("no <svg> element with a width".into());
        }
        Ok(figure)
    }

    fn outlines(&self, stroke: &str) -> Vec<Rect> {
        self.rects
            .iter()
            .filter(|s| s.fill == "none" && s.stroke.eq_ignore_ascii_case(stroke))
            .map(|s| s.rect)
            .collect()
    }

    /// The plotting areas, in drawing order.
    pub fn frames(&self) -> Vec<Rect> {
        self.outlines(FRAME_STROKE)
    }

    /// The legend boxes.
    pub fn legends(&self) -> Vec<Rect> {
        self.outlines(LEGEND_STROKE)
    }

    /// The labels left of `frame`, beside its height (its y-axis ticks),
    /// with the pixel row each stands at, top to bottom.
    pub fn y_tick_labels(&self, frame: &Rect) -> Vec<(f64, String)> {
        let mut labels: Vec<(f64, String)> = self
            .texts
            .iter()
            .filter(|t| {
                !t.rotated
                    && t.anchor == "end"
                    && t.x < frame.x0
                    && t.x > frame.x0 - 40.0
                    && t.y >= frame.y0 - 1.0
                    && t.y <= frame.y1 + 1.0
            })
            .map(|t| (t.y, t.content.clone()))
            .collect();
        labels.sort_by(|a, b| a.0.total_cmp(&b.0));
        labels
    }

    /// The labels just below `frame`, across its width (its x-axis ticks),
    /// with the pixel column each stands at, left to right.
    pub fn x_tick_labels(&self, frame: &Rect) -> Vec<(f64, String)> {
        let mut labels: Vec<(f64, String)> = self
            .texts
            .iter()
            .filter(|t| {
                !t.rotated
                    && t.anchor == "middle"
                    && t.y > frame.y1
                    && t.y < frame.y1 + 30.0
                    && t.x >= frame.x0 - 1.0
                    && t.x <= frame.x1 + 1.0
            })
            .map(|t| (t.x, t.content.clone()))
            .collect();
        labels.sort_by(|a, b| a.0.total_cmp(&b.0));
        labels
    }

    /// The rotated texts (y-axis titles).
    pub fn rotated_texts(&self) -> Vec<&Text> {
        self.texts.iter().filter(|t| t.rotated).collect()
    }

    /// The text whose content is `content`, if any.
    pub fn text(&self, content: &str) -> Option<&Text> {
        self.texts.iter().find(|t| t.content == content)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const SAMPLE: &str = r##"<svg width="900" height="560" viewBox="0 0 900 560" xmlns="http://www.w3.org/2000/svg">
<rect x="0" y="0" width="900" height="560" opacity="1" fill="#FFFFFF" stroke="none"/>
<text x="90" y="426" dy="0.5ex" text-anchor="end" font-family="sans-serif" font-size="14.5" opacity="1" fill="#000000">
1e-3
</text>
<text x="16" y="271" dy="0.76em" text-anchor="middle" font-family="sans-serif" font-size="16" opacity="1" fill="#000000" transform="rotate(270, 16, 271)">
error (m) &amp; more
</text>
<rect x="100" y="42" width="783" height="457" opacity="1" fill="none" stroke="#000000"/>
<polyline fill="none" opacity="1" stroke="#1F77B4" stroke-width="2" points="757,263 777,263 "/>
<line opacity="0.2" stroke="#000000" stroke-width="1" x1="100" y1="426" x2="883" y2="426"/>
<circle cx="5" cy="6" r="3" opacity="1" fill="#FF0000" stroke="none" stroke-width="1"/>
</svg>"##;

    #[test]
    fn a_plotters_svg_reads_back_into_texts_frames_and_paths() {
        let figure = Figure::parse(SAMPLE).unwrap();
        assert_eq!((figure.width, figure.height), (900.0, 560.0));
        assert_eq!(figure.texts.len(), 2);
        assert_eq!(figure.texts[0].font_px, 14.5);
        assert_eq!(figure.texts[1].content, "error (m) & more");
        assert!(figure.texts[1].rotated);
        let frames = figure.frames();
        assert_eq!(frames, vec![Rect::new(100.0, 42.0, 883.0, 499.0)]);
        assert_eq!(figure.y_tick_labels(&frames[0]), vec![(426.0, "1e-3".to_string())]);
        assert_eq!(figure.paths.len(), 2);
        assert_eq!(figure.paths[0].points, vec![(757.0, 263.0), (777.0, 263.0)]);
        assert_eq!(figure.dots[0].radius, 3.0);
        assert!(figure.legends().is_empty());
        assert!(Figure::parse("<svg><text x=\"1\">").is_err());
    }

    #[test]
    fn rectangles_intersect_when_they_share_a_point() {
        let a = Rect::new(0.0, 0.0, 10.0, 10.0);
        assert!(a.intersects(&Rect::new(10.0, 5.0, 20.0, 6.0)));
        assert!(!a.intersects(&Rect::new(10.5, 5.0, 20.0, 6.0)));
        assert!(a.contains((10.5, 0.0), 1.0));
    }
}
