//! The drawing of an episode as plain shapes in pixels, shared by the SVG and the GIF writers so
//! that both show the same picture: a static layer, trail segments that appear at their step,
//! one layer per frame (agents, marks, step and return), and the landmarks on top (so that their
//! numbers stay readable under an agent).
use chrono_env::params::LANDMARK_RADIUS;
use chrono_env::scenario::ARENA_HALF_WIDTH;

use crate::episode::Episode;
use crate::style::{Rgb, Style, COLLISION, VIOLATION};

/// Horizontal placement of a text relative to its point.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Anchor {
    Start,
    Middle,
    End,
}

/// An outline.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Stroke {
    pub color: Rgb,
    pub width: f64,
    pub opacity: f64,
    /// Dash and gap length, px; `None` is a solid line.
    pub dash: Option<(f64, f64)>,
}

/// One thing to draw, in pixels (y down).
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum Shape {
    Rect {
        x: f64,
        y: f64,
        w: f64,
        h: f64,
        fill: Option<Rgb>,
        stroke: Option<Stroke>,
    },
    Circle {
        cx: f64,
        cy: f64,
        r: f64,
        fill: Option<(Rgb, f64)>,
        stroke: Option<Stroke>,
    },
    Line {
        x1: f64,
        y1: f64,
        x2: f64,
        y2: f64,
        stroke: Stroke,
    },
    /// `y` is the vertical centre of the text when `centred`, else its baseline.
    Text {
        x: f64,
        y: f64,
        text: String,
        size: f64,
        color: Rgb,
        anchor: Anchor,
        bold: bool,
        centred: bool,
    },
}

/// The whole drawing.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Scene {
    pub width: u32,
    pub height: u32,
    /// Background, arena, grid, title and legend.
    pub statics: Vec<Shape>,
    /// `(k, segment)`: visible from frame `k` on.
    pub trails: Vec<(usize, Shape)>,
    /// What only frame `k` shows.
    pub frames: Vec<Vec<Shape>>,
    /// Landmarks, drawn last.
    pub overlay: Vec<Shape>,
    /// Seconds per frame and the extra hold of the last frame.
    pub step_seconds: f64,
    pub end_pause_seconds: f64,
}

const GRID: Rgb = Rgb(0xe4, 0xe4, 0xe4);
const INK: Rgb = Rgb(0x22, 0x22, 0x22);
const MUTED: Rgb = Rgb(0x66, 0x66, 0x66);
const WHITE: Rgb = Rgb(0xff, 0xff, 0xff);

/// Base sizes at a 480 px canvas, px; everything scales with `Style::size / 480`.
const BASE: f64 = 480.0;
const MARGIN: f64 = 14.0;
const HEADER: f64 = 72.0;
const FOOTER: f64 = 36.0;
/// Landmarks are `LANDMARK_RADIUS` (0.05 m) but never drawn smaller than this, px, so that
/// their number fits.
const MIN_LANDMARK_PX: f64 = 9.0;

/// Maps world metres to canvas pixels.
#[derive(Debug, Clone, Copy)]
struct View {
    /// Half-width of the world square shown, m (at least the arena's 1 m).
    half: f64,
    /// Pixels per metre.
    scale: f64,
    left: f64,
    top: f64,
}

impl View {
    fn x(&self, x: f64) -> f64 {
        self.left + (x + self.half) * self.scale
    }
    fn y(&self, y: f64) -> f64 {
        self.top + (self.half - y) * self.scale
    }
}

/// The half-width of the view: the arena and an agent radius around it (agents are reset
/// anywhere in the arena), widened in steps of 0.25 m when an agent strays further (MPE has no
/// walls), so every agent stays in the picture.
fn view_half(ep: &Episode) -> f64 {
    let snug = ARENA_HALF_WIDTH + ep.agent_radius;
    let mut far: f64 = snug;
    for f in &ep.frames {
        let s = &f.state;
        for i in 0..s.n {
            for v in [s.px[i], s.py[i]] {
                if v.is_finite() {
                    far = far.max(v.abs() + ep.agent_radius);
                }
            }
        }
    }
    if far <= snug {
        return snug;
    }
    // A few metres at most: a diverged policy should not shrink the arena to a dot.
    ((far * 4.0).ceil() / 4.0).min(4.0 * ARENA_HALF_WIDTH)
}

/// A signed number with a typographic minus.
pub(crate) fn signed(v: f64, decimals: usize) -> String {
    let s = format!("{v:.decimals$}");
    match s.strip_prefix('-') {
        Some(rest) if rest.chars().any(|c| c != '0' && c != '.') => format!("\u{2212}{rest}"),
        Some(rest) => rest.to_string(),
        None => s,
    }
}

/// Lay out `ep` in `style`. The episode must have passed [`Episode::validate`].
pub(crate) fn build(ep: &Episode, style: &Style) -> Scene {
    let u = style.size as f64 / BASE;
    let size = style.size as f64;
    let (width, height) = (size, HEADER * u + size + FOOTER * u);
    let half = view_half(ep);
    let view =
        View { half, scale: (size - 2.0 * MARGIN * u) / (2.0 * half), left: MARGIN * u, top: (HEADER + MARGIN) * u };
    let n = ep.n_agents();
    let color = |i: usize| style.palette[i % style.palette.len()];
    let text = |x: f64, y: f64, t: String, sz: f64, c: Rgb, anchor: Anchor| Shape::Text {
        x,
        y,
        text: t,
        size: sz * u,
        color: c,
        anchor,
        bold: false,
        centred: false,
    };
    let solid = |c: Rgb, w: f64| Stroke { color: c, width: w * u, opacity: 1.0, dash: None };

    // Static layer: background, the shown square, the arena, a 0.5 m grid, title, legend.
    let mut statics = vec![Shape::Rect { x: 0.0, y: 0.0, w: width, h: height, fill: Some(WHITE), stroke: None }];
    let (x0, y0) = (view.x(-half), view.y(half));
    let side = 2.0 * half * view.scale;
    if half > ARENA_HALF_WIDTH {
        statics.push(Shape::Rect { x: x0, y: y0, w: side, h: side, fill: Some(Rgb(0xee, 0xee, 0xee)), stroke: None });
    }
    let a = ARENA_HALF_WIDTH;
    statics.push(Shape::Rect {
        x: view.x(-a),
        y: view.y(a),
        w: 2.0 * a * view.scale,
        h: 2.0 * a * view.scale,
        fill: Some(Rgb(0xfb, 0xfb, 0xfb)),
        stroke: None,
    });
    // Grid lines on the multiples of 0.5 m inside the view.
    let lines = (half / 0.5).floor() as i64;
    for k in -lines..=lines {
        let g = 0.5 * k as f64;
        if g.abs() >= half {
            continue;
        }
        let grid = Stroke { color: GRID, width: 1.0 * u, opacity: 1.0, dash: None };
        statics.push(Shape::Line { x1: view.x(g), y1: y0, x2: view.x(g), y2: y0 + side, stroke: grid });
        statics.push(Shape::Line { x1: x0, y1: view.y(g), x2: x0 + side, y2: view.y(g), stroke: grid });
    }
    statics.push(Shape::Rect {
        x: view.x(-a),
        y: view.y(a),
        w: 2.0 * a * view.scale,
        h: 2.0 * a * view.scale,
        fill: None,
        stroke: Some(solid(Rgb(0x88, 0x88, 0x88), 1.5)),
    });
    if !ep.title.is_empty() {
        statics.push(text(MARGIN * u, 22.0 * u, ep.title.clone(), 14.0, INK, Anchor::Start));
    }
    let r_land = (LANDMARK_RADIUS * view.scale).max(MIN_LANDMARK_PX * u);
    let legend_y = HEADER * u + size + FOOTER * u / 2.0;
    // A word of the legend line, vertically centred on it.
    let legend_label = |x: f64, t: &str| Shape::Text {
        x,
        y: legend_y,
        text: t.into(),
        size: 12.0 * u,
        color: MUTED,
        anchor: Anchor::Start,
        bold: false,
        centred: true,
    };
    statics.push(legend_label(MARGIN * u, "order"));
    let order = ep.task.order();
    let r_key = 8.0 * u;
    // The order from first to last, each agent as the number its landmark carries.
    for (k, &agent) in order.iter().enumerate() {
        let cx = MARGIN * u + 44.0 * u + k as f64 * (2.0 * r_key + 5.0 * u);
        statics.extend(numbered_disc(cx, legend_y, r_key, color(agent), agent, 10.0 * u, u));
    }
    let key_r = 7.0 * u;
    let cx = width - 196.0 * u;
    statics.push(Shape::Circle {
        cx,
        cy: legend_y,
        r: key_r,
        fill: Some((Rgb(0xbb, 0xbb, 0xbb), 0.45)),
        stroke: Some(solid(COLLISION, 2.5)),
    });
    statics.push(legend_label(cx + 12.0 * u, "collision"));
    let cx = width - 104.0 * u;
    statics.push(Shape::Circle { cx, cy: legend_y, r: key_r, fill: Some((Rgb(0xbb, 0xbb, 0xbb), 0.45)), stroke: None });
    statics.push(Shape::Circle { cx, cy: legend_y, r: key_r + 3.0 * u, fill: None, stroke: Some(dashed(u)) });
    statics.push(legend_label(cx + 14.0 * u, "out of order"));

    // Trails: a small ring where each agent started, then the segment from frame k-1 to
    // frame k appears at frame k.
    let mut trails = Vec::new();
    if style.trails {
        if let Some(f0) = ep.frames.first() {
            for i in 0..n {
                let (cx, cy) = (view.x(f0.state.px[i]), view.y(f0.state.py[i]));
                let stroke = Stroke { color: color(i), width: 1.5 * u, opacity: 0.9, dash: None };
                statics.push(Shape::Circle { cx, cy, r: 3.0 * u, fill: Some((WHITE, 1.0)), stroke: Some(stroke) });
            }
        }
        for k in 1..ep.frames.len() {
            let (s0, s1) = (&ep.frames[k - 1].state, &ep.frames[k].state);
            for i in 0..n {
                let stroke = Stroke { color: color(i), width: 2.0 * u, opacity: 0.75, dash: None };
                let seg = Shape::Line {
                    x1: view.x(s0.px[i]),
                    y1: view.y(s0.py[i]),
                    x2: view.x(s1.px[i]),
                    y2: view.y(s1.py[i]),
                    stroke,
                };
                trails.push((k, seg));
            }
        }
    }

    // Frames: agents with their marks, step, return, and what is wrong.
    let r_agent = ep.agent_radius * view.scale;
    let last_step = ep.episode_len.max(ep.frames.last().map_or(0, |f| f.step));
    let frames = ep
        .frames
        .iter()
        .map(|f| {
            let s = &f.state;
            let hit = f.colliding(ep.agent_radius);
            let late = f.violating(&ep.task);
            let mut shapes = Vec::with_capacity(3 * n + 3);
            for i in 0..n {
                let (cx, cy) = (view.x(s.px[i]), view.y(s.py[i]));
                let stroke = if hit[i] { solid(COLLISION, 3.5) } else { solid(color(i), 1.5) };
                shapes.push(Shape::Circle { cx, cy, r: r_agent, fill: Some((color(i), 0.45)), stroke: Some(stroke) });
                if late[i] {
                    shapes.push(Shape::Circle { cx, cy, r: r_agent + 4.0 * u, fill: None, stroke: Some(dashed(u)) });
                }
            }
            shapes.push(text(MARGIN * u, 44.0 * u, format!("step {}/{}", f.step, last_step), 13.0, INK, Anchor::Start));
            shapes.push(text(
                width - MARGIN * u,
                44.0 * u,
                format!("team return {}", signed(f.team_return, 2)),
                13.0,
                INK,
                Anchor::End,
            ));
            let (nc, nv) = (hit[..n].iter().filter(|&&h| h).count(), late[..n].iter().filter(|&&v| v).count());
            // A third header line says what is marked: collisions on the left, agents out of
            // order on the right with the order terms of this step's rewards, so that a ring
            // around agents that all sit on their landmarks reads as the small penalty it is.
            if nc > 0 {
                let t = format!("{nc} agents colliding");
                shapes.push(text(MARGIN * u, 66.0 * u, t, 12.0, COLLISION, Anchor::Start));
            }
            if nv > 0 {
                let penalty: f64 = (0..n)
                    .filter(|&i| late[i])
                    .filter_map(|i| ep.task.precedent(i).map(|p| s.dist_to_landmark(p) - s.dist_to_landmark(i)))
                    .sum::<f64>()
                    * ep.beta;
                let who = if nv == 1 { "1 agent".to_string() } else { format!("{nv} agents") };
                let t = format!("{who} out of order, penalty {:.2}", penalty);
                shapes.push(text(width - MARGIN * u, 66.0 * u, t, 12.0, VIOLATION, Anchor::End));
            }
            shapes
        })
        .collect();

    // Landmarks in their agent's colour, numbered like their agent (0 to N-1): the numbers of
    // the order in the title and the legend, so a title's "2→0→1" reads off the picture.
    let s0 = ep.frames.first().map(|f| f.state);
    let mut overlay = Vec::new();
    if let Some(s) = s0 {
        for k in 0..n {
            let (cx, cy) = (view.x(s.lx[k]), view.y(s.ly[k]));
            overlay.extend(numbered_disc(cx, cy, r_land, color(k), k, 12.0 * u, u));
        }
    }

    Scene {
        width: width.round() as u32,
        height: height.round() as u32,
        statics,
        trails,
        frames,
        overlay,
        step_seconds: style.step_seconds,
        end_pause_seconds: style.end_pause_seconds,
    }
}

fn dashed(u: f64) -> Stroke {
    Stroke { color: VIOLATION, width: 1.5 * u, opacity: 1.0, dash: Some((4.0 * u, 3.0 * u)) }
}

/// A solid disc with a number in it, dark or light text by the disc's luminance.
fn numbered_disc(cx: f64, cy: f64, r: f64, c: Rgb, number: usize, text_size: f64, u: f64) -> [Shape; 2] {
    let ink = if c.luminance() > 0.6 { INK } else { WHITE };
    [
        Shape::Circle {
            cx,
            cy,
            r,
            fill: Some((c, 1.0)),
            stroke: Some(Stroke { color: WHITE, width: 1.5 * u, opacity: 1.0, dash: None }),
        },
        Shape::Text {
            x: cx,
            y: cy,
            text: number.to_string(),
            size: text_size,
            color: ink,
            anchor: Anchor::Middle,
            bold: true,
            centred: true,
        },
    ]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::episode::order_text;
    use crate::testutil::scripted;

    /// The numbers drawn in bold discs of `shapes` (the legend's and the landmarks'), in order.
    fn disc_numbers(shapes: &[Shape]) -> Vec<String> {
        shapes
            .iter()
            .filter_map(|s| match s {
                Shape::Text { text, bold: true, .. } => Some(text.clone()),
                _ => None,
            })
            .collect()
    }

    /// One numbering: the title's order (`order_text`), the legend's order and the landmarks'
    /// numbers all count the agents 0 to N-1, landmark `k` carrying `k`, so that the title read
    /// left to right names the landmarks to visit.
    #[test]
    fn title_legend_and_landmarks_number_the_agents_alike() {
        for (n, task) in [(3, 4), (4, 18), (5, 7)] {
            let ep = scripted(n, task, 1);
            let sc = build(&ep, &Style::default());
            let legend = disc_numbers(&sc.statics);
            assert_eq!(legend.join("\u{2192}"), order_text(&ep.task), "n {n} task {task}: legend = title's order");
            let landmarks: Vec<String> = (0..n).map(|k| k.to_string()).collect();
            assert_eq!(disc_numbers(&sc.overlay), landmarks, "n {n} task {task}: landmark k carries k");
        }
        assert_eq!(order_text(&chrono_env::Task::from_index(3, 4).unwrap()), "2\u{2192}0\u{2192}1");
    }
}
