//! The figures as a user opens them: each is written to a scratch folder,
//! read back from its SVG (plot::inspect) and, when `rsvg-convert`
//! (Debian librsvg2-bin) is on PATH, rendered to PNG and checked not
//! blank. A cost axis carries at least three labelled ticks inside its
//! data, says "log scale" when it is one, a count axis has a few integer
//! ticks, the legend stands off the plotting area and no text is smaller
//! than 12 px. `robopt plot DIR` redraws a run's figures and refuses bad
//! input with exit code 2, naming the file and the key, writing nothing.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use robopt_coordinator::plot::{self, inspect::Figure, inspect::Rect, Abscissa, Series, PALETTE};
use robopt_protocol::{paper, Design};
use serde_json::Value;

fn robopt(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_robopt"))
        .args(args)
        .output()
        .expect("robopt starts")
}

fn scratch(name: &str) -> tempfile::TempDir {
    tempfile::Builder::new()
        .prefix(&format!("robopt-figures-{name}-"))
        .tempdir()
        .expect("a scratch folder")
}

fn stderr(output: &Output) -> String {
    String::from_utf8_lossy(&output.stderr).into_owned()
}

/// A run of `optimizer` with `seed`, in process, small: its folder.
fn small_run(dir: &Path, optimizer: &str, seed: u64, generations: usize) -> PathBuf {
    let out = dir.join(format!("{optimizer}-{seed}"));
    let output = robopt(&[
        "run",
        "--task",
        "paper:cubic-i",
        "--workers",
        "0",
        "--optimizer",
        optimizer,
        "--population",
        "16",
        "--generations",
        &generations.to_string(),
        "--seed",
        &seed.to_string(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(output.status.success(), "robopt run: {}", stderr(&output));
    out
}

fn result_of(dir: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("result.json")).unwrap()).unwrap()
}

/// (generation, best cost) and (generation, mean cost) of a result.json.
fn history_of(result: &Value, key: &str) -> Vec<(f64, f64)> {
    result["history"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| (r["generation"].as_f64().unwrap(), r[key].as_f64().unwrap_or(f64::NAN)))
        .collect()
}

fn read_figure(path: &Path) -> Figure {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    Figure::parse(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// No text below 12 px.
#[track_caller]
fn assert_readable(figure: &Figure, name: &str) {
    assert!(!figure.texts.is_empty(), "{name}: no text");
    for t in &figure.texts {
        assert!(t.font_px >= 12.0, "{name}: {:?} at {} px", t.content, t.font_px);
    }
}

/// One legend, inside the figure, clear of every plotting area, holding
/// each of `labels`.
#[track_caller]
fn assert_legend_beside(figure: &Figure, name: &str, labels: &[&str]) -> Rect {
    let legends = figure.legends();
    assert_eq!(legends.len(), 1, "{name}: one legend");
    let legend = legends[0];
    assert!(
        legend.x0 >= 0.0 && legend.y0 >= 0.0 && legend.x1 <= figure.width && legend.y1 <= figure.height,
        "{name}: legend {legend:?} inside the figure"
    );
    for frame in figure.frames() {
        assert!(
            !legend.intersects(&frame),
            "{name}: the legend {legend:?} overlaps the plotting area {frame:?}"
        );
    }
    for label in labels {
        let text = figure
            .text(label)
            .unwrap_or_else(|| panic!("{name}: no legend entry {label:?}"));
        let bbox = text.bbox();
        assert!(
            legend.contains((bbox.x0, text.y), 0.0) && bbox.x1 <= legend.x1 + 1.0,
            "{name}: {label:?} ({bbox:?}) not inside the legend {legend:?}"
        );
    }
    legend
}

/// The pixel positions of the labels of an axis fit one linear map of
/// their values (`coord` of the value), within 1.5 px.
#[track_caller]
fn assert_labels_where_drawn(labels: &[(f64, f64)], name: &str) {
    let (first, last) = (labels[0], labels[labels.len() - 1]);
    let slope = (last.0 - first.0) / (last.1 - first.1);
    for &(px, value) in labels {
        let expected = first.0 + slope * (value - first.1);
        assert!(
            (px - expected).abs() <= 1.5,
            "{name}: the label {value} stands at {px} px, its value at {expected} px"
        );
    }
}

/// The cost axis of the figure's (only) plotting area: at least three
/// labels, all numbers inside `[lo, hi]`, standing where their value is
/// drawn, on a log axis when (and only when) `log`, said in the axis
/// title. The generation (count) axis: 2 to 8 integer labels.
#[track_caller]
fn assert_cost_axis(figure: &Figure, name: &str, lo: f64, hi: f64, log: bool) {
    let frames = figure.frames();
    assert_eq!(frames.len(), 1, "{name}: one plotting area");
    let labels: Vec<(f64, f64)> = figure
        .y_tick_labels(&frames[0])
        .into_iter()
        .map(|(px, text)| {
            let v: f64 = text
                .parse()
                .unwrap_or_else(|_| panic!("{name}: cost label {text:?} is not a number"));
            (px, v)
        })
        .collect();
    assert!(labels.len() >= 3, "{name}: cost labels {labels:?}");
    let slack = 1e-12 * hi.abs();
    for &(_, v) in &labels {
        assert!(
            v >= lo - slack && v <= hi + slack,
            "{name}: the cost label {v} is outside the data [{lo}, {hi}]"
        );
    }
    let coord = |v: f64| if log { v.log10() } else { v };
    let in_coord: Vec<(f64, f64)> = labels.iter().map(|&(px, v)| (px, coord(v))).collect();
    assert_labels_where_drawn(&in_coord, name);
    assert!(
        labels.windows(2).all(|w| w[0].1 > w[1].1),
        "{name}: larger costs stand higher"
    );
    let title = figure
        .rotated_texts()
        .into_iter()
        .find(|t| t.content.contains("(m"))
        .unwrap_or_else(|| panic!("{name}: no cost axis title"));
    assert_eq!(
        title.content.contains("log scale"),
        log,
        "{name}: axis title {:?}",
        title.content
    );
    let counts = figure.x_tick_labels(&frames[0]);
    assert!((2..=8).contains(&counts.len()), "{name}: count labels {counts:?}");
    let counts: Vec<(f64, f64)> = counts
        .iter()
        .map(|(px, text)| {
            let n: i64 = text
                .parse()
                .unwrap_or_else(|_| panic!("{name}: count label {text:?} is not an integer"));
            (*px, n as f64)
        })
        .collect();
    assert_labels_where_drawn(&counts, name);
}

/// Every point of every curve (a polyline of 3+ points, or a filled
/// polygon) outside the legend inside one of the plotting areas; returns
/// how many.
#[track_caller]
fn assert_curves_inside(figure: &Figure, name: &str) -> usize {
    let frames = figure.frames();
    let legends = figure.legends();
    let curves: Vec<_> = figure
        .paths
        .iter()
        .filter(|p| p.points.len() >= 3)
        .filter(|p| !frames.iter().any(|f| p.points.iter().all(|q| on_edge(f, *q))))
        .filter(|p| !legends.iter().any(|l| p.points.iter().all(|q| l.contains(*q, 0.0))))
        .collect();
    for curve in &curves {
        assert!(
            frames.iter().any(|f| curve.points.iter().all(|q| f.contains(*q, 1.5))),
            "{name}: a curve ({} points, stroke {}) leaves the plotting areas",
            curve.points.len(),
            curve.stroke
        );
    }
    curves.len()
}

fn on_edge(frame: &Rect, (x, y): (f64, f64)) -> bool {
    (x - frame.x0).abs() < 1.5 || (x - frame.x1).abs() < 1.5 || (y - frame.y0).abs() < 1.5 || (y - frame.y1).abs() < 1.5
}

/// A PNG's width, height and RGBA pixels (8-bit RGB or RGBA, not
/// interlaced: what rsvg-convert writes).
mod png {
    struct Bits<'a> {
        data: &'a [u8],
        at: usize,
    }

    impl Bits<'_> {
        fn bit(&mut self) -> u32 {
            let byte = *self.data.get(self.at / 8).expect("deflate data ends early");
            let bit = (byte >> (self.at % 8)) & 1;
            self.at += 1;
            u32::from(bit)
        }

        fn bits(&mut self, n: u32) -> u32 {
            (0..n).fold(0, |v, i| v | (self.bit() << i))
        }
    }

    /// A canonical Huffman code from code lengths: how many codes of each
    /// length, and the symbols in code order.
    struct Huffman {
        counts: [u16; 16],
        symbols: Vec<u16>,
    }

    impl Huffman {
        fn new(lengths: &[u8]) -> Huffman {
            let mut counts = [0u16; 16];
            for &l in lengths {
                counts[l as usize] += 1;
            }
            counts[0] = 0;
            let mut symbols = Vec::new();
            for length in 1..16u8 {
                for (s, &l) in lengths.iter().enumerate() {
                    if l == length {
                        symbols.push(s as u16);
                    }
                }
            }
            Huffman { counts, symbols }
        }

        fn decode(&self, bits: &mut Bits) -> u16 {
            let (mut code, mut first, mut index) = (0i32, 0i32, 0i32);
            for length in 1..16 {
                code |= bits.bit() as i32;
                let count = i32::from(self.counts[length]);
                if code - first < count {
                    return self.symbols[(index + code - first) as usize];
                }
                index += count;
                first = (first + count) << 1;
                code <<= 1;
            }
            panic!("bad Huffman code");
        }
    }

    const LENGTH_BASE: [u16; 29] = [
        3, 4, 5, 6, 7, 8, 9, 10, 11, 13, 15, 17, 19, 23, 27, 31, 35, 43, 51, 59, 67, 83, 99, 115, 131, 163, 195, 227,
        258,
    ];
    const LENGTH_EXTRA: [u8; 29] = [
        0, 0, 0, 0, 0, 0, 0, 0, 1, 1, 1, 1, 2, 2, 2, 2, 3, 3, 3, 3, 4, 4, 4, 4, 5, 5, 5, 5, 0,
    ];
    const DISTANCE_BASE: [u16; 30] = [
        1, 2, 3, 4, 5, 7, 9, 13, 17, 25, 33, 49, 65, 97, 129, 193, 257, 385, 513, 769, 1025, 1537, 2049, 3073, 4097,
        6145, 8193, 12289, 16385, 24577,
    ];
    const DISTANCE_EXTRA: [u8; 30] = [
        0, 0, 0, 0, 1, 1, 2, 2, 3, 3, 4, 4, 5, 5, 6, 6, 7, 7, 8, 8, 9, 9, 10, 10, 11, 11, 12, 12, 13, 13,
    ];
    const CODE_LENGTH_ORDER: [usize; 19] = [16, 17, 18, 0, 8, 7, 9, 6, 10, 5, 11, 4, 12, 3, 13, 2, 14, 1, 15];

    /// RFC 1950/1951: a zlib stream's data.
    fn inflate(zlib: &[u8]) -> Vec<u8> {
        assert_eq!(zlib[0] & 0x0f, 8, "zlib: deflate");
        let mut bits = Bits {
            data: &zlib[2..],
            at: 0,
        };
        let mut out: Vec<u8> = Vec::new();
        loop {
            let last = bits.bit() == 1;
            match bits.bits(2) {
                0 => {
                    bits.at = bits.at.div_ceil(8) * 8;
                    let len = bits.bits(16) as usize;
                    let _ = bits.bits(16);
                    let start = bits.at / 8;
                    out.extend_from_slice(&bits.data[start..start + len]);
                    bits.at += 8 * len;
                }
                kind @ (1 | 2) => {
                    let (literal, distance) = if kind == 1 {
                        let mut lengths = [8u8; 288];
                        lengths[144..256].fill(9);
                        lengths[256..280].fill(7);
                        (Huffman::new(&lengths), Huffman::new(&[5u8; 30]))
                    } else {
                        let literals = bits.bits(5) as usize + 257;
                        let distances = bits.bits(5) as usize + 1;
                        let code_lengths = bits.bits(4) as usize + 4;
                        let mut order = [0u8; 19];
                        for &i in &CODE_LENGTH_ORDER[..code_lengths] {
                            order[i] = bits.bits(3) as u8;
                        }
                        let code = Huffman::new(&order);
                        let mut lengths = Vec::with_capacity(literals + distances);
                        while lengths.len() < literals + distances {
                            match code.decode(&mut bits) {
                                s @ 0..=15 => lengths.push(s as u8),
                                16 => {
                                    let previous = *lengths.last().expect("a repeat after a length");
                                    let n = 3 + bits.bits(2);
                                    lengths.extend((0..n).map(|_| previous));
                                }
                                17 => {
                                    let n = 3 + bits.bits(3);
                                    lengths.extend((0..n).map(|_| 0));
                                }
                                _ => {
                                    let n = 11 + bits.bits(7);
                                    lengths.extend((0..n).map(|_| 0));
                                }
                            }
                        }
                        (Huffman::new(&lengths[..literals]), Huffman::new(&lengths[literals..]))
                    };
                    loop {
                        let symbol = literal.decode(&mut bits) as usize;
                        match symbol {
                            0..=255 => out.push(symbol as u8),
                            256 => break,
                            _ => {
                                let i = symbol - 257;
                                let len = LENGTH_BASE[i] as usize + bits.bits(u32::from(LENGTH_EXTRA[i])) as usize;
                                let d = distance.decode(&mut bits) as usize;
                                let back = DISTANCE_BASE[d] as usize + bits.bits(u32::from(DISTANCE_EXTRA[d])) as usize;
                                let from = out.len() - back;
                                for k in 0..len {
                                    out.push(out[from + k]);
                                }
                            }
                        }
                    }
                }
                _ => panic!("deflate: reserved block type"),
            }
            if last {
                return out;
            }
        }
    }

    fn paeth(a: u8, b: u8, c: u8) -> u8 {
        let p = i16::from(a) + i16::from(b) - i16::from(c);
        let (pa, pb, pc) = (
            (p - i16::from(a)).abs(),
            (p - i16::from(b)).abs(),
            (p - i16::from(c)).abs(),
        );
        if pa <= pb && pa <= pc {
            a
        } else if pb <= pc {
            b
        } else {
            c
        }
    }

    pub fn decode(file: &[u8]) -> (usize, usize, Vec<[u8; 4]>) {
        assert_eq!(&file[..8], b"\x89PNG\r\n\x1a\n", "a PNG signature");
        let (mut at, mut header, mut data) = (8, None, Vec::new());
        while at + 8 <= file.len() {
            let len = u32::from_be_bytes(file[at..at + 4].try_into().unwrap()) as usize;
            let kind = &file[at + 4..at + 8];
            let body = &file[at + 8..at + 8 + len];
            match kind {
                b"IHDR" => header = Some(body.to_vec()),
                b"IDAT" => data.extend_from_slice(body),
                b"IEND" => break,
                _ => {}
            }
            at += 12 + len;
        }
        let header = header.expect("an IHDR chunk");
        let width = u32::from_be_bytes(header[0..4].try_into().unwrap()) as usize;
        let height = u32::from_be_bytes(header[4..8].try_into().unwrap()) as usize;
        let (depth, colour, interlace) = (header[8], header[9], header[12]);
        assert!(
            depth == 8 && (colour == 2 || colour == 6) && interlace == 0,
            "8-bit RGB(A), not interlaced"
        );
        let channels = if colour == 6 { 4 } else { 3 };
        let raw = inflate(&data);
        let stride = width * channels;
        assert_eq!(raw.len(), height * (stride + 1), "one filter byte and one row per line");
        let mut pixels = Vec::with_capacity(width * height);
        let mut previous = vec![0u8; stride];
        for row in raw.chunks(stride + 1) {
            let (filter, line) = (row[0], &row[1..]);
            let mut current = vec![0u8; stride];
            for i in 0..stride {
                let a = if i >= channels { current[i - channels] } else { 0 };
                let (b, c) = (previous[i], if i >= channels { previous[i - channels] } else { 0 });
                current[i] = line[i].wrapping_add(match filter {
                    0 => 0,
                    1 => a,
                    2 => b,
                    3 => ((u16::from(a) + u16::from(b)) / 2) as u8,
                    4 => paeth(a, b, c),
                    _ => panic!("PNG filter {filter}"),
                });
            }
            for px in current.chunks(channels) {
                pixels.push([px[0], px[1], px[2], if channels == 4 { px[3] } else { 255 }]);
            }
            previous = current;
        }
        (width, height, pixels)
    }
}

fn rsvg_available() -> bool {
    Command::new("rsvg-convert")
        .arg("--version")
        .output()
        .is_ok_and(|o| o.status.success())
}

/// A pixel with a channel below this is drawn on (grid lines, text, curves
/// and their anti-aliasing; not the white page).
const INK_BELOW: u8 = 245;

/// A pixel whose channels differ by more than this is coloured (curves,
/// bands, markers; text and grid lines are grey).
const COLOURED_ABOVE: u8 = 60;

/// What a rendered figure shows.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Rendered {
    width: usize,
    height: usize,
    /// Share of the pixels drawn on.
    ink: f64,
    /// Share of the pixels in colour.
    colour: f64,
}

/// The rendered `svg`, or None when rsvg-convert is absent (said on
/// stderr).
fn render(svg: &Path) -> Option<Rendered> {
    if !rsvg_available() {
        eprintln!(
            "rsvg-convert is not on PATH (Debian package librsvg2-bin): {} checked as SVG only, not rendered",
            svg.display()
        );
        return None;
    }
    let png = svg.with_extension("png");
    let output = Command::new("rsvg-convert")
        .args(["--background-color", "white", "-o"])
        .arg(&png)
        .arg(svg)
        .output()
        .expect("rsvg-convert runs");
    assert!(
        output.status.success(),
        "rsvg-convert {}: {}",
        svg.display(),
        stderr(&output)
    );
    let (width, height, pixels) = png::decode(&std::fs::read(&png).unwrap());
    let share =
        |keep: &dyn Fn(&[u8; 4]) -> bool| pixels.iter().filter(|p| keep(p)).count() as f64 / pixels.len() as f64;
    Some(Rendered {
        width,
        height,
        ink: share(&|p| p[3] > 0 && p[..3].iter().any(|&c| c < INK_BELOW)),
        colour: share(&|p| {
            let (lo, hi) = (p[..3].iter().min().unwrap(), p[..3].iter().max().unwrap());
            p[3] > 0 && hi - lo > COLOURED_ABOVE
        }),
    })
}

/// Rendered, the figure has its SVG size and is not blank: more than 2 %
/// of its pixels carry ink (the figures here have 3–25 %; an empty page
/// 0) and some are in colour (> 0.01 %: axes and text alone are grey; one
/// point and its legend swatch are 0.03 %, a curve across the plot 0.2 %).
#[track_caller]
fn assert_renders(svg: &Path, figure: &Figure) {
    if let Some(r) = render(svg) {
        eprintln!(
            "{}: {:.2} % ink, {:.2} % colour",
            svg.display(),
            r.ink * 100.0,
            r.colour * 100.0
        );
        assert_eq!(
            (r.width as f64, r.height as f64),
            (figure.width, figure.height),
            "{}",
            svg.display()
        );
        assert!(
            r.ink > 0.02,
            "{}: only {:.2} % of the pixels are drawn",
            svg.display(),
            r.ink * 100.0
        );
        assert!(
            r.colour > 0.0001,
            "{}: only {:.3} % of the pixels in colour",
            svg.display(),
            r.colour * 100.0
        );
    }
}

#[test]
fn the_png_check_tells_a_blank_page_from_a_drawn_one() {
    let dir = scratch("png");
    let blank = dir.path().join("blank.svg");
    std::fs::write(
        &blank,
        r##"<svg width="200" height="100" xmlns="http://www.w3.org/2000/svg"><rect x="0" y="0" width="200" height="100" fill="#FFFFFF"/></svg>"##,
    )
    .unwrap();
    let half = dir.path().join("half.svg");
    std::fs::write(
        &half,
        r##"<svg width="200" height="100" xmlns="http://www.w3.org/2000/svg"><rect x="0" y="0" width="50" height="100" fill="#000000"/><rect x="50" y="0" width="100" height="100" fill="#F8FFF8"/><rect x="150" y="0" width="50" height="100" fill="#1F77B4"/></svg>"##,
    )
    .unwrap();
    if let (Some(b), Some(h)) = (render(&blank), render(&half)) {
        assert_eq!(
            b,
            Rendered {
                width: 200,
                height: 100,
                ink: 0.0,
                colour: 0.0
            }
        );
        assert_eq!(
            h,
            Rendered {
                width: 200,
                height: 100,
                ink: 0.5,
                colour: 0.25
            }
        );
    }
}

#[test]
fn a_run_s_history_labels_its_cost_axis_inside_its_data_with_the_legend_beside() {
    let dir = scratch("run");
    let run = small_run(dir.path(), "de", 3, 50);
    let result = result_of(&run);
    let costs: Vec<f64> = history_of(&result, "best_cost_m")
        .into_iter()
        .chain(history_of(&result, "mean_cost_m"))
        .map(|p| p.1)
        .filter(|c| c.is_finite())
        .collect();
    let (lo, hi) = costs
        .iter()
        .fold((f64::INFINITY, 0.0f64), |(a, b), &c| (a.min(c), b.max(c)));
    let svg = run.join("history.svg");
    let figure = read_figure(&svg);
    assert_readable(&figure, "history.svg");
    assert_cost_axis(&figure, "history.svg", lo, hi, hi > 10.0 * lo);
    let generations: Vec<String> = figure
        .x_tick_labels(&figure.frames()[0])
        .into_iter()
        .map(|l| l.1)
        .collect();
    assert_eq!(generations, ["0", "10", "20", "30", "40", "50"]);
    assert_legend_beside(
        &figure,
        "history.svg",
        &["best cost so far", "population mean (feasible)"],
    );
    assert!(
        assert_curves_inside(&figure, "history.svg") >= 2,
        "the best and the mean lines"
    );
    assert_renders(&svg, &figure);
}

#[test]
fn cost_axes_carry_three_ticks_inside_any_range_and_say_when_they_are_logarithmic() {
    let dir = scratch("ranges");
    let falling = |from: f64, to: f64, n: usize| -> Vec<(f64, f64)> {
        (0..n)
            .map(|g| (g as f64, from * (to / from).powf(g as f64 / (n - 1).max(1) as f64)))
            .collect()
    };
    let constant = vec![(0.0, 4.2e-4); 51]
        .into_iter()
        .enumerate()
        .map(|(g, p)| (g as f64, p.1))
        .collect::<Vec<_>>();
    let cases: Vec<(&str, Vec<Series>, f64, f64, bool)> = vec![
        (
            "sub-decade",
            vec![Series::new("best", falling(2.37e-4, 2.31e-4, 51), PALETTE[0], false)],
            2.31e-4,
            2.37e-4,
            false,
        ),
        (
            "just-under-a-decade",
            vec![
                Series::new("best", falling(9.0e-4, 1.2e-4, 51), PALETTE[0], false),
                Series::new("mean", falling(1.05e-3, 1.3e-4, 51), PALETTE[1], true),
            ],
            1.2e-4,
            1.05e-3,
            false,
        ),
        (
            "just-over-a-decade",
            vec![
                Series::new("best", falling(9.0e-4, 1.0e-4, 51), PALETTE[0], false),
                Series::new("mean", falling(1.2e-3, 1.3e-4, 51), PALETTE[1], true),
            ],
            1.0e-4,
            1.2e-3,
            true,
        ),
        (
            "multi-decade",
            vec![Series::new("best", falling(3e-2, 1.5e-5, 51), PALETTE[0], false)],
            1.5e-5,
            3e-2,
            true,
        ),
        (
            "constant",
            vec![Series::new("best", constant, PALETTE[0], false)],
            4.2e-4 * 0.99,
            4.2e-4 * 1.01,
            false,
        ),
        (
            "single-point",
            vec![Series::new("best", vec![(0.0, 7.7e-4)], PALETTE[0], false)],
            7.7e-4 * 0.99,
            7.7e-4 * 1.01,
            false,
        ),
    ];
    for (name, series, lo, hi, log) in cases {
        let svg = dir.path().join(format!("{name}.svg"));
        plot::cost_history(&svg, name, &series).unwrap();
        let figure = read_figure(&svg);
        assert_readable(&figure, name);
        assert_cost_axis(&figure, name, lo, hi, log);
        let labels: Vec<&str> = series.iter().map(|s| s.label.as_str()).collect();
        assert_legend_beside(&figure, name, &labels);
        assert_curves_inside(&figure, name);
        assert_renders(&svg, &figure);
    }
}

#[test]
fn the_optimizer_comparison_draws_each_median_inside_its_quartile_band() {
    let dir = scratch("compare");
    let seeds = 1..=4u64;
    let optimizers: Vec<plot::OptimizerRuns> = ["de", "ga"]
        .iter()
        .map(|o| {
            let runs = seeds
                .clone()
                .map(|s| {
                    let result = result_of(&small_run(dir.path(), o, s, 20));
                    result["history"]
                        .as_array()
                        .unwrap()
                        .iter()
                        .map(|r| (r["nof"].as_f64().unwrap(), r["best_cost_m"].as_f64().unwrap()))
                        .collect()
                })
                .collect();
            (o.to_uppercase(), runs)
        })
        .collect();
    let svg = dir.path().join("compare.svg");
    plot::optimizer_comparison(&svg, "cubic-i: DE and GA", Abscissa::Evaluations, &optimizers).unwrap();
    let figure = read_figure(&svg);
    let quartiles: Vec<f64> = optimizers
        .iter()
        .flat_map(|(_, runs)| plot::seed_quartiles(runs))
        .flat_map(|(_, q)| q)
        .collect();
    let (lo, hi) = quartiles
        .iter()
        .fold((f64::INFINITY, 0.0f64), |(a, b), &c| (a.min(c), b.max(c)));
    assert_readable(&figure, "compare.svg");
    assert_cost_axis(&figure, "compare.svg", lo, hi, hi > 10.0 * lo);
    assert_legend_beside(&figure, "compare.svg", &["DE, 4 seeds", "GA, 4 seeds"]);
    assert_curves_inside(&figure, "compare.svg");
    let bands: Vec<_> = figure.paths.iter().filter(|p| p.closed).collect();
    assert_eq!(bands.len(), 2, "one band per optimizer");
    for band in bands {
        let median = figure
            .paths
            .iter()
            .find(|p| !p.closed && p.points.len() >= 3 && p.stroke == band.fill)
            .unwrap_or_else(|| panic!("a median line of the band's colour {}", band.fill));
        let n = band.points.len() / 2;
        assert_eq!(n, median.points.len(), "the band spans the median's points");
        let (upper, lower) = band.points.split_at(n);
        let mut wide = false;
        for (i, &(x, y)) in median.points.iter().enumerate() {
            let (top, bottom) = (upper[i], lower[n - 1 - i]);
            assert!(top.0 == x && bottom.0 == x, "the band at the median's x");
            assert!(
                top.1 <= y && y <= bottom.1,
                "median {y} px within 25 % {} – 75 % {} px",
                bottom.1,
                top.1
            );
            wide |= bottom.1 - top.1 > 1.0;
        }
        assert!(wide, "four seeds of an optimizer differ somewhere");
    }
    assert_renders(&svg, &figure);
}

/// The linear map pixel → value of an axis from its tick labels (first
/// and last), with its scale in px per unit.
fn axis_map(labels: &[(f64, String)]) -> (f64, f64, f64) {
    let value = |s: &str| s.parse::<f64>().unwrap_or_else(|_| panic!("position label {s:?}"));
    let (p0, v0) = (labels[0].0, value(&labels[0].1));
    let (p1, v1) = (labels[labels.len() - 1].0, value(&labels[labels.len() - 1].1));
    let scale = (p1 - p0) / (v1 - v0);
    (p0, v0, scale)
}

#[track_caller]
fn assert_arm_figure(problem: &robopt_protocol::PlanarProblem, design: Design, seed: u64, svg: &Path, name: &str) {
    let figure = read_figure(svg);
    assert_readable(&figure, name);
    let frames = figure.frames();
    assert_eq!(frames.len(), 2, "{name}: the arm and the inset");
    let (arm, inset) = (frames[0], frames[1]);
    assert!(!arm.intersects(&inset), "{name}: the inset stands beside the arm");
    assert_legend_beside(&figure, name, &["desired point", "start (0.45, 0.15) m"]);
    assert_curves_inside(&figure, name);

    // Equal scales, read from the tick labels; framed to the motion.
    let (x_px, x0, x_scale) = axis_map(&figure.x_tick_labels(&arm));
    let (y_px, y0, y_scale) = axis_map(&figure.y_tick_labels(&arm));
    assert!(
        (x_scale + y_scale).abs() < 0.01 * x_scale,
        "{name}: {x_scale} px/m across, {} px/m up",
        -y_scale
    );
    let to_px = |x: f64, y: f64| (x_px + (x - x0) * x_scale, y_px + (y - y0) * y_scale);
    let drawn: Vec<(f64, f64)> = figure
        .paths
        .iter()
        .filter(|p| p.points.len() >= 3 && p.points.iter().all(|q| arm.contains(*q, 1.5)))
        .flat_map(|p| p.points.iter().copied())
        .collect();
    let (lo, hi) = drawn.iter().fold(
        ((f64::INFINITY, f64::INFINITY), (f64::NEG_INFINITY, f64::NEG_INFINITY)),
        |(lo, hi), &(x, y)| ((lo.0.min(x), lo.1.min(y)), (hi.0.max(x), hi.1.max(y))),
    );
    let fill = ((hi.0 - lo.0) / arm.width()).max((hi.1 - lo.1) / arm.height());
    assert!(
        fill > 0.75,
        "{name}: the motion fills {:.0} % of its frame",
        fill * 100.0
    );
    let base = to_px(0.0, 0.0);
    assert!(
        drawn
            .iter()
            .any(|&(x, y)| (x - base.0).abs() < 1.5 && (y - base.1).abs() < 1.5),
        "{name}: the links start at the base"
    );
    let task = &problem.task;
    let marked = |(x, y): (f64, f64), filled: bool| {
        figure
            .dots
            .iter()
            .any(|d| (d.centre.0 - x).abs() < 1.5 && (d.centre.1 - y).abs() < 1.5 && (d.fill != "none") == filled)
    };
    assert!(
        marked(to_px(task.start[0], task.start[1]), false),
        "{name}: start marked"
    );
    assert!(
        marked(to_px(task.destination[0], task.destination[1]), true),
        "{name}: destination marked"
    );

    // The inset: mm from the desired point, the corner ends where the
    // cost's simulations ended, their spread visible.
    assert!(
        figure.text("Δx (mm)").is_some() && figure.text("Δy (mm)").is_some(),
        "{name}: inset in mm"
    );
    let (ix_px, ix0, ix_scale) = axis_map(&figure.x_tick_labels(&inset));
    let (iy_px, iy0, iy_scale) = axis_map(&figure.y_tick_labels(&inset));
    assert!(
        (ix_scale + iy_scale).abs() < 0.01 * ix_scale,
        "{name}: the inset's scales"
    );
    let spread = plot::destination_spread(problem, &design.to_array(), seed).unwrap();
    let ends: Vec<(f64, f64)> = figure
        .dots
        .iter()
        .filter(|d| d.fill != "none" && inset.contains(d.centre, 0.0))
        .map(|d| d.centre)
        .collect();
    assert_eq!(ends.len(), spread.corner_ends.len(), "{name}: one dot per corner run");
    for end in &spread.corner_ends {
        let mm = ((end[0] - spread.desired[0]) * 1e3, (end[1] - spread.desired[1]) * 1e3);
        let px = (ix_px + (mm.0 - ix0) * ix_scale, iy_px + (mm.1 - iy0) * iy_scale);
        assert!(
            ends.iter()
                .any(|d| (d.0 - px.0).abs() < 1.5 && (d.1 - px.1).abs() < 1.5),
            "{name}: no dot at the corner end {mm:?} mm ({px:?} px) among {ends:?}"
        );
    }
    let desired = (ix_px - ix0 * ix_scale, iy_px - iy0 * iy_scale);
    assert!(
        inset.contains(desired, 0.0),
        "{name}: the desired point inside the inset"
    );
    let reach = ends
        .iter()
        .map(|d| (d.0 - desired.0).hypot(d.1 - desired.1))
        .fold(0.0, f64::max);
    assert!(
        reach > 0.2 * inset.width().min(inset.height()),
        "{name}: the end points spread over {reach:.0} px of a {:.0} px inset",
        inset.width()
    );
    assert_renders(svg, &figure);
}

#[test]
fn the_arm_figure_is_framed_to_the_motion_with_the_corner_ends_in_a_mm_inset() {
    let dir = scratch("arm");
    let design = Design::new(0.45, 0.40, 2.5, 1.5);
    for (case, seed) in [("paper:cubic-i", 1), ("paper:quintic-i", 5), ("paper:det-cubic", 1)] {
        let problem = paper::planar_case(case).unwrap();
        let svg = dir.path().join(format!("{}.svg", case.trim_start_matches("paper:")));
        let whole = robopt_protocol::Problem::Planar(problem.clone());
        plot::arm_motion(&svg, &whole, &design.to_array(), seed).unwrap();
        assert_arm_figure(&problem, design, seed, &svg, case);
    }
}

#[test]
fn robopt_plot_redraws_a_run_s_history_and_arm_from_its_result() {
    let dir = scratch("plot");
    let run = small_run(dir.path(), "ga", 2, 12);
    let out = dir.path().join("figures");
    let output = robopt(&["plot", run.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert!(output.status.success(), "robopt plot: {}", stderr(&output));
    let said = String::from_utf8_lossy(&output.stdout);
    for file in ["history.svg", "arm.svg"] {
        assert!(
            said.contains(&out.join(file).display().to_string()),
            "says it wrote {file}: {said}"
        );
    }
    let result = result_of(&run);
    let history = read_figure(&out.join("history.svg"));
    let costs: Vec<f64> = history_of(&result, "best_cost_m")
        .into_iter()
        .chain(history_of(&result, "mean_cost_m"))
        .map(|p| p.1)
        .filter(|c| c.is_finite())
        .collect();
    let (lo, hi) = costs
        .iter()
        .fold((f64::INFINITY, 0.0f64), |(a, b), &c| (a.min(c), b.max(c)));
    assert_cost_axis(&history, "plot history.svg", lo, hi, hi > 10.0 * lo);
    assert!(
        history.text("cubic-i — GA, seed 2").is_some(),
        "titled by task, optimizer and seed"
    );
    assert_renders(&out.join("history.svg"), &history);
    let problem = robopt_protocol::Problem::from_json(&result["problem"])
        .unwrap()
        .planar()
        .unwrap()
        .clone();
    let design: Design = serde_json::from_value(result["best_design"].clone()).unwrap();
    assert_arm_figure(&problem, design, 2, &out.join("arm.svg"), "plot arm.svg");

    // Without --out, into the run's folder.
    std::fs::remove_file(run.join("history.svg")).unwrap();
    let output = robopt(&["plot", run.to_str().unwrap()]);
    assert!(output.status.success(), "{}", stderr(&output));
    assert!(run.join("history.svg").is_file() && run.join("arm.svg").is_file());
}

#[test]
fn robopt_plot_refuses_bad_input_naming_the_file_and_the_key_and_writes_nothing() {
    let dir = scratch("refuse");
    let run = small_run(dir.path(), "de", 1, 3);
    let good: Value = result_of(&run);
    let cases: Vec<(&str, Option<String>, &str)> = {
        let without = |key: &str| {
            let mut v = good.clone();
            v.as_object_mut().unwrap().remove(key);
            Some(v.to_string())
        };
        let with = |key: &str, value: Value| {
            let mut v = good.clone();
            v[key] = value;
            Some(v.to_string())
        };
        let mut bad_record = good.clone();
        bad_record["history"][1].as_object_mut().unwrap().remove("mean_cost_m");
        vec![
            ("no-result", None, "result.json: cannot read it"),
            ("not-json", Some("{\"best_design\": ".into()), "result.json: not JSON"),
            (
                "not-an-object",
                Some("[1, 2]".into()),
                "result.json: not a result object",
            ),
            (
                "no-design",
                without("best_design"),
                "result.json: no key \"best_design\"",
            ),
            ("no-seed", without("seed"), "result.json: no key \"seed\""),
            ("no-history", without("history"), "result.json: no key \"history\""),
            ("no-problem", without("problem"), "result.json: no key \"problem\""),
            (
                "short-design",
                with("best_design", serde_json::json!({"l1": 0.4})),
                "key \"best_design\"",
            ),
            (
                "negative-mass",
                with(
                    "best_design",
                    serde_json::json!({"l1": 0.4, "l2": 0.4, "m1": -2.0, "m2": 2.0}),
                ),
                "m1 = -2 kg",
            ),
            (
                "unreachable",
                with(
                    "best_design",
                    serde_json::json!({"l1": 0.2, "l2": 0.2, "m1": 2.0, "m2": 2.0}),
                ),
                "key \"best_design\": the start",
            ),
            ("bad-seed", with("seed", serde_json::json!("one")), "key \"seed\""),
            (
                "empty-history",
                with("history", serde_json::json!([])),
                "key \"history\": no generation",
            ),
            (
                "bad-record",
                Some(bad_record.to_string()),
                "key \"history[1].mean_cost_m\": missing",
            ),
            (
                "bad-problem",
                with("problem", serde_json::json!({"task": {"duration": -1.0}})),
                "key \"problem\"",
            ),
        ]
    };
    for (name, contents, expected) in cases {
        let folder = dir.path().join(name);
        std::fs::create_dir_all(&folder).unwrap();
        if let Some(text) = contents {
            std::fs::write(folder.join("result.json"), text).unwrap();
        }
        let out = dir.path().join(format!("{name}-out"));
        let output = robopt(&["plot", folder.to_str().unwrap(), "--out", out.to_str().unwrap()]);
        let message = stderr(&output);
        assert_eq!(output.status.code(), Some(2), "{name}: exit code; stderr: {message}");
        assert!(
            message.contains(expected),
            "{name}: {message:?} should contain {expected:?}"
        );
        assert!(
            message.contains(&folder.join("result.json").display().to_string()),
            "{name}: names the file: {message}"
        );
        assert!(!message.contains("panicked"), "{name}: {message}");
        assert!(output.stdout.is_empty(), "{name}: nothing printed");
        assert!(!out.exists(), "{name}: nothing written");
        assert!(
            !folder.join("history.svg").exists() && !folder.join("arm.svg").exists(),
            "{name}: nothing written beside result.json"
        );
    }
    let output = robopt(&["plot", dir.path().join("nowhere").to_str().unwrap()]);
    assert_eq!(output.status.code(), Some(2));
    assert!(
        stderr(&output).contains("nowhere: no such folder"),
        "{}",
        stderr(&output)
    );
}
